# Parameters of sim_node (delta_balance/nodes/sim_node.py), the simulated Delta robot:
#   sim_node --ros-args --params-file config/sim_node.yaml
# Everything but start_tolerance and pick_tolerance is read once at start.  The payload is not a parameter:
# the sim carries what /delta/payload_mass says, as the planner plans with it.
/**/sim_node:
  ros__parameters:
    robot_config: ''          # robot description YAML; '' = the built-in config/paper_delta.yaml
    rate: 1000.0              # Hz: physics steps, /delta/joint_states and /delta/base_wrench
    real_time: true           # false: step as fast as possible and publish /clock
    gui: false                # true: open the PyBullet window
    start_tolerance: 0.05     # rad: a first trajectory point farther from the joints is a jump
    pick_tolerance: 0.002     # m: the gripper closing farther from a belt's object misses it
    compliant_frame: false    # true: the robot hangs from the description's frame modes (false:
                              # pinned to the force plate, what the force figures are measured on)
