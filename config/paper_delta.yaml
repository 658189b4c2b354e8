# The example Delta robot of Geng, Arakelian & Chablat, "Shaking force balancing of the
# Delta robot", ASME IDETC 2020 (see doc/method.md): a, b, masses and leg angles from the paper;
# R and r are not given there (only lambda = R - r = 0.4 m), we take R = 0.5 m, r = 0.1 m.
# Units: metres, kilograms, radians, seconds, newton-metres.
name: paper_delta

geometry:
  base_radius: 0.5          # R: base centre O to each actuated joint A_i
  platform_radius: 0.1      # r: platform centre P to each platform joint C_i
  upper_arm_length: 0.75    # a: |A_i B_i|
  forearm_length: 0.95      # b: |B_i C_i|
  leg_angles_deg: [-30.0, 210.0, 90.0]   # theta_i about z; this order reproduces the paper
  forearm_width: 0.1        # spacing of the two parallelogram rods (3-D model only)

joints:
  names: [joint_1, joint_2, joint_3]
  # Elevation of the upper arm from the horizontal, negative below the base.  The paper's
  # move uses -1.34 .. -0.67 rad; the stops keep the arm from folding up into the base
  # (upper) and the forearm from stretching into its singularity (lower).
  position_min: -1.50
  position_max: 0.50
  # A servo at 3,000 rpm through a 1:30 reducer gives about 10 rad/s at the arm; the
  # paper's move needs 6.7 rad/s.
  velocity_max: 10.0
  # The momentary peak torque of a size-50 strain-wave gearbox (about 2,000 N m), the class
  # that a 0.75 m arm with 7.5 kg of links needs at the paper's accelerations (about 9 g):
  # the paper's move peaks at 990 N m (com_bangbang) and 1,380 N m (platform_quintic)
  # empty, 1,230 and 1,720 N m with 4 kg.
  torque_max: 2000.0

home: [0.0, 0.0, -1.0]      # platform centre at rest, m

masses:
  upper_arm: 2.3            # m1, each
  forearm: 5.2              # m2, each (both parallelogram rods together)
  platform: 3.0             # platform without payload
  payload_max: 10.0         # rated payload, kg

# Point-mass substitution (doc/method.md, "Mass model"): the share of each link's mass that
# sits at its distal end.  upper arm: share at the elbow B (the rest stays at A);
# forearm: share at the elbow B (the rest at the platform joint C).
mass_split:
  upper_arm_at_elbow: 1.0
  forearm_at_elbow: 0.5

# Optional: the frame the robot hangs from, as damped modes (delta_balance/model/frame.py).
# Without this section the frame is rigid.  The paper gives no frame; this one is an
# ASSUMPTION, typical of a welded steel portal frame for a robot of this size: two sway
# modes of the portal (x, y) and a stiffer vertical one, steel-like 2 % damping.  Frequency
# and modal mass are those of the frame as installed, robot on it: the modal mass includes
# everything that rides on the frame.  Mode k: x'' + 2 zeta w x' + w^2 x = (f . d_k) / m_k,
# f the force the robot puts on the frame, weight excluded (the shaking force).
frame:
  frequency_uncertainty: 0.10   # +- fraction around each mode's frequency that planning must cover
  residual_tolerance: 5.0e-5    # m: the residual amplitude a move may leave on any mode
  settle_tolerance: 5.0e-5      # m: "settled" means every mode's envelope is below this
  modes:                        # up to three, mutually orthogonal directions (base frame)
    - {direction: [1, 0, 0], frequency: 20.0, damping: 0.02, modal_mass: 400.0}
    - {direction: [0, 1, 0], frequency: 24.0, damping: 0.02, modal_mass: 400.0}
    - {direction: [0, 0, 1], frequency: 60.0, damping: 0.02, modal_mass: 400.0}
