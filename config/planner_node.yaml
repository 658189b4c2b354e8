# Parameters of planner_node (delta_balance/nodes/planner_node.py), which plans each goal
# and each pick and place (cycle request):
#   planner_node --ros-args --params-file config/planner_node.yaml
# All but robot_config can be changed while it runs (ros2 param set, or a cell
# controller's SetParameters call); a wrong value is refused with its reason, the old one
# kept.  The payload is not a parameter: the planner plans with what /delta/payload_mass says.
/**/planner_node:
  ros__parameters:
    robot_config: ''                 # robot YAML; '' = the built-in paper_delta.yaml
    # profiles: com_bangbang (the paper's), com_quintic, com_shaped (against the frame),
    # platform_bangbang, platform_quintic, platform_shaped; com_arch: cycle requests only
    profile: com_bangbang
    baseline_profile: platform_quintic  # its predicted peaks go on every status, to compare
    move_duration: 0.1264            # s, every goal's move (the paper's), without a budget
    max_shaking_force: 0.0           # N: > 0 plans goals and cycles to it (0: no budget, and
                                     # cycle requests are refused)
    dwell: 0.05                      # s: the gripper closes at a pick, opens at a place
    sample_rate: 1000.0              # Hz: trajectory points per second
    frame_id: delta_base             # goals must be in this frame (an empty frame means it)
    state_timeout: 1.0               # s: an older joint state is stale, goals are refused
