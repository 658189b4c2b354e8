# A light, industrial-size Delta robot (the class of the pick-and-place Deltas of packaging
# lines): the second description of the cycle comparison (doc/cycles.md).  The lengths and
# link masses are the issue's; the rest are assumptions stated where they are set.
# Units: metres, kilograms, radians, seconds, newton-metres.  Format: see paper_delta.yaml.
name: light_delta

geometry:
  base_radius: 0.2          # R
  platform_radius: 0.05     # r
  upper_arm_length: 0.35    # a: carbon-fibre upper arm
  forearm_length: 0.8       # b: carbon-fibre parallelogram rods
  leg_angles_deg: [-30.0, 210.0, 90.0]   # as the paper robot's
  forearm_width: 0.05       # spacing of the two rods (3-D model only), assumed

joints:
  names: [joint_1, joint_2, joint_3]
  # Assumed stops: the upper arm may rise 1.0 rad above the horizontal before it meets the
  # base, and drop to -1.4 rad, where the forearm is nearly in line with it (singular).  The
  # standard cycle at home height uses -0.49 .. 0.02 rad.
  position_min: -1.40
  position_max: 1.00
  # Assumed drive: a 400 W servo (1.27 N m rated, 3.8 N m peak, 3,000 rpm) through a 1:20
  # planetary gearbox of 90 % efficiency: 3.8 x 20 x 0.9 = 68 N m and 314 / 20 = 15.7 rad/s
  # at the arm, rounded down.  The issue's check move (0.18 m in 0.1 s) needs 51 N m and
  # 6 rad/s (platform_quintic).
  velocity_max: 15.0
  torque_max: 65.0

home: [0.0, 0.0, -0.7]      # platform centre at rest, m: mid-height of the workspace

masses:
  upper_arm: 0.6            # m1, each
  forearm: 0.3              # m2, each (both rods and their joints)
  platform: 0.5             # platform and gripper without payload
  payload_max: 3.0          # assumed rated payload, kg

# The same split as the paper robot (upper arm's mass at the elbow, forearm halved): with
# it the issue's check move gives its figures (137.7 N platform_quintic, 103.5 N
# platform_bangbang, 91.9 N com_bangbang).
mass_split:
  upper_arm_at_elbow: 1.0
  forearm_at_elbow: 0.5
