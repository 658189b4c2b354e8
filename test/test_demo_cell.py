"""
End to end: planner_node, sim_node and monitor_node as processes, one goal over DDS.

The three nodes are started through their executables with the parameter files of config/,
as ``delta-balance demo`` starts them; the cell controller of the demo sends the homing goal
and the paper's move from this process.  The sim runs in real time, as in the demo and on
a real cell: the figures are stamped with simulated time, so a loaded machine only delays
them.  The bag that the monitor closes on SIGINT is read back with rosbags.
"""

import os

from delta_balance import protocol
from delta_balance.demo.processes import NodeProcesses, NODES
from delta_balance.demo.scenario import CellMove, paper_scenario
from delta_balance.nodes.cell_controller import CellController
from delta_balance.nodes.support import with_default_namespace
from delta_balance.planning.paper import BALANCED, PAPER_MOVE
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

pytestmark = pytest.mark.integration

NANOSECONDS = 1_000_000_000
RATE = 1000  # Hz, sim_node's rate in config/sim_node.yaml
TOPICS = {f'/delta/{name}' for name in (
    'goal', 'payload_mass', 'joint_trajectory', 'planner/status', 'joint_states',
    'base_wrench', 'sim/status', 'monitor/metrics', 'markers', 'robot_description',
    'monitor/shaking_wrench')}  # no /clock: the sim runs in real time
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def cell_run(tmp_path_factory):
    """Start the nodes, home, play one balanced move, stop the monitor; what came of it."""
    folder = tmp_path_factory.mktemp('cell')
    bag = folder / 'bag'
    nodes = NodeProcesses(dict(os.environ), folder)
    try:
        for name in NODES:
            nodes.start(name, [f'bag_path:={bag}'] if name == 'monitor_node' else [])
        context = rclpy.Context()
        rclpy.init(context=context, args=with_default_namespace([]))
        controller = CellController(context=context, watch=nodes.check_running)
        try:
            home = paper_scenario()[0]
            move = CellMove(BALANCED, 0.0, PAPER_MOVE.goal, PAPER_MOVE.duration, 'out')
            results = controller.play([home, move])
            statuses = controller.statuses
        finally:
            controller.destroy_node()
            context.try_shutdown()
        monitor_status = nodes.stop('monitor_node')
    finally:
        nodes.stop_all()
    return {'bag': bag, 'result': results[-1], 'statuses': statuses,
            'monitor_status': monitor_status}


def bag_messages(bag):
    """{topic: [(receive time ns, CDR bytes)]} and {topic: message count} of the bag."""
    with Reader(bag) as reader:
        counts = {connection.topic: connection.msgcount for connection in reader.connections}
        messages = {topic: [] for topic in counts}
        for connection, timestamp, data in reader.messages():
            messages[connection.topic].append((timestamp, bytes(data)))
    return messages, counts


def statuses_of(messages, topic):
    """Return the key/values of the statuses recorded on ``topic``, with their stamp (ns)."""
    found = []
    for _, data in messages[topic]:
        array = TYPESTORE.deserialize_cdr(data, 'diagnostic_msgs/msg/DiagnosticArray')
        for status in array.status:
            values = protocol.status_dict(status)
            values.update(stamp=array.header.stamp.sec * NANOSECONDS + array.header.stamp.nanosec)
            found.append(values)
    return found


def stamps_of(messages, topic, msgtype):
    headers = (TYPESTORE.deserialize_cdr(data, msgtype).header.stamp
               for _, data in messages[topic])
    return np.array([stamp.sec * NANOSECONDS + stamp.nanosec for stamp in headers])


def test_the_move_is_planned_executed_and_measured(cell_run):
    result = cell_run['result']
    assert result.move.kind == 'out' and not result.interrupted and not result.saturated
    # What the monitor measured is the move the planner planned, with the right payload.
    assert result.peak_force == pytest.approx(result.predicted_peak_force, rel=0.05)
    assert result.peak_moment == pytest.approx(result.predicted_peak_moment, rel=0.15)
    assert cell_run['monitor_status'] == 0, 'the monitor did not stop cleanly on SIGINT'


def test_the_bag_holds_every_topic_and_every_step_of_the_move(cell_run):
    messages, counts = bag_messages(cell_run['bag'])
    assert set(counts) == TOPICS
    trajectory_id = str(cell_run['result'].trajectory_id)
    sim = [status for status in statuses_of(messages, '/delta/sim/status')
           if status.get('trajectory_id') == trajectory_id]
    assert [status['message'] for status in sim] == ['accepted', 'executing', 'done']
    start, end = sim[1]['stamp'], sim[2]['stamp']
    steps = round((end - start) * RATE / NANOSECONDS) + 1
    for topic, msgtype in (('/delta/base_wrench', 'geometry_msgs/msg/WrenchStamped'),
                           ('/delta/joint_states', 'sensor_msgs/msg/JointState')):
        stamps = stamps_of(messages, topic, msgtype)
        during = stamps[(stamps >= start) & (stamps <= end)]
        assert len(np.unique(during)) == len(during) == steps, topic
    assert counts['/delta/payload_mass'] == 1  # latched, 0 kg, published once


def test_the_bag_has_the_metrics_that_were_received_live(cell_run):
    messages, counts = bag_messages(cell_run['bag'])
    live = [protocol.status_dict(status)
            for array in cell_run['statuses'][protocol.MONITOR_METRICS]
            for status in array.status]
    recorded = [protocol.status_dict(status)
                for _, data in messages['/delta/monitor/metrics']
                for status in deserialize_message(data, DiagnosticArray).status]
    assert recorded == live and len(live) >= 2  # the homing move, then the paper's move
    # Every goal, the retried homing goals too, was recorded and answered by the planner.
    assert counts['/delta/goal'] == len(cell_run['statuses'][protocol.PLANNER_STATUS])
