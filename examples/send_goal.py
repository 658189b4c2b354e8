"""
A cell controller's first goal: wait until the whole chain hears it, then send it.

Publishes a 4 kg payload (latched), waits until the planner listens to the goal and the payload,
the monitor is measuring and the payload is delivered, sends the paper's goal until it is not
refused as transient, and prints the planner's answer and the monitor's metrics of the move.
test/test_two_cells.py runs it started at the same moment as the nodes.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import Float64

rclpy.init()
node = rclpy.create_node('cell_controller')
latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
payload = node.create_publisher(Float64, '/delta/payload_mass', latched)
goal = node.create_publisher(PointStamped, '/delta/goal', 10)
planner, metrics, monitor = [], [], []
node.create_subscription(DiagnosticArray, '/delta/planner/status',
                         lambda message: planner.extend(message.status), 10)
node.create_subscription(DiagnosticArray, '/delta/monitor/metrics',
                         lambda message: metrics.extend(message.status), 10)
node.create_subscription(DiagnosticArray, '/delta/monitor/status',  # latched
                         lambda message: monitor.extend(message.status), latched)


def spin_until(condition, seconds):
    deadline = time.monotonic() + seconds
    while not condition() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return condition()


def planner_listens(topic):  # the monitor listens to the same topics: ask for the planner
    return any(info.node_name == 'planner_node'
               for info in node.get_subscriptions_info_by_topic(topic))


def monitor_measures():  # it hears the sim and the planner: no move goes unmeasured
    return any(pair.key == 'measuring' and pair.value == 'true'
               for status in monitor[-1:] for pair in status.values)


def payload_delivered():  # every node that listens to the payload has it
    return payload.get_subscription_count() >= node.count_subscribers('/delta/payload_mass') \
        and payload.wait_for_all_acked(Duration(seconds=1))


payload.publish(Float64(data=4.0))                   # kg, from now on (latched)
spin_until(lambda: planner_listens('/delta/goal') and planner_listens('/delta/payload_mass')
           and monitor_measures() and payload_delivered(), 30)
target = PointStamped()
target.header.frame_id = 'delta_base'
target.point.x, target.point.y, target.point.z = 0.3, 0.2, -0.9
while True:          # 'transient' refusals (no joint state yet, busy) pass when sent again
    goal.publish(target)
    spin_until(lambda: planner, 2.0)
    answer = planner.pop(0) if planner else None
    values = {} if answer is None else {pair.key: pair.value for pair in answer.values}
    if answer is not None and values.get('transient') != 'true':
        break
    time.sleep(0.5)
print(answer.message, values['payload'], 'kg')       # 'planned', or 'refused: <reason>'
if answer.message == 'planned' and spin_until(lambda: metrics, 10.0):
    print({pair.key: pair.value for pair in metrics[0].values})
