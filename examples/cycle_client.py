"""
Three pick and places back to back over /delta/cycle, at a 1,000 N budget.

Sets the planner's max_shaking_force, then sends the standard cycle's request three times, each
again while it is refused as transient, and prints each answer: 'queued' with its cycle_id,
start_time and duration, or 'refused: <reason>'.  test/test_two_cells.py runs it started at the
same moment as the nodes.
"""

import time

from delta_balance.nodes.cycle_request import cycle_message
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.parameter import Parameter
from sensor_msgs.msg import MultiDOFJointState

rclpy.init()
node = rclpy.create_node('cycle_client')
cycle = node.create_publisher(MultiDOFJointState, '/delta/cycle', 10)
answers = []  # the planner's answers to cycle requests: queued, or refused
node.create_subscription(DiagnosticArray, '/delta/planner/status', lambda message: answers.extend(
    status for status in message.status if status.message != 'planned'
    and any(pair.key == 'cycle_id' for pair in status.values)), 10)
budget = node.create_client(SetParameters, '/delta/planner_node/set_parameters')
budget.wait_for_service()
rclpy.spin_until_future_complete(node, budget.call_async(SetParameters.Request(parameters=[
    Parameter('max_shaking_force', value=1000.0).to_parameter_msg()])))
while cycle.get_subscription_count() == 0:
    rclpy.spin_once(node, timeout_sec=0.05)


def ask(request):  # a transient refusal (no joint state yet) passes when sent again
    while True:
        count = len(answers)
        cycle.publish(request)
        while len(answers) == count:
            rclpy.spin_once(node, timeout_sec=0.05)
        values = {pair.key: pair.value for pair in answers[-1].values}
        if values.get('transient') != 'true':
            return answers[-1].message, values
        time.sleep(0.5)


request = cycle_message(pick=(-0.1525, 0.0, -1.0), place=(0.1525, 0.0, -1.0), lift=0.025,
                        object_mass=2.0)
for _ in range(3):   # three pick and places, back to back: 'queued', or 'refused: <reason>'
    message, values = ask(request)
    print(message, values['cycle_id'], values.get('start_time'), values.get('duration'))
