"""
The library from Python: plan the paper's move carrying 4 kg, then run it in PyBullet.

Prints the plan's samples and the peak shaking force predicted by the point-mass model and
measured on the simulator's force plate.  test/test_examples.py runs it.
"""

import delta_balance

robot = delta_balance.load_robot()                      # or load_robot('my_delta.yaml')
plan = delta_balance.plan_move(robot, (0, 0, -1), (0.3, 0.2, -0.9), 0.1264, payload=4.0)
# plan.joint_positions, plan.shaking_force, plan.peak_shaking_force, plan.joint_torques
print(plan.profile, len(plan.t), 'samples, joint positions', plan.joint_positions.shape)
print(f'peak shaking force, model: {plan.peak_shaking_force:.1f} N')
result = delta_balance.simulate(robot, plan)            # PyBullet, force-plate wrench
print(f'peak shaking force, PyBullet: {result.peak_shaking_force:.1f} N')
