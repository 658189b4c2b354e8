"""
Bags the monitor recorded: nothing the planner published is missing, and two readers read them.

The three nodes run as processes.  A client started with them sends its first goal as soon
as the planner takes goals, and stops the nodes once the monitor says it is measuring: the
monitor's readers may match the planner's writers after the first trajectories went out,
and get them from the history the planner keeps.  During a demo
(homing, the paper's move out and back, one pick and place) rosbags' standard loop decodes
every message of every topic, the planner's messages equal what rclpy delivered here, and the
MCAP project's own ROS 2 decoder reads the same messages.
"""

import importlib
import os
import time

from delta_balance import protocol
from delta_balance.analysis.bags import TYPESTORE
from delta_balance.demo.processes import NodeProcesses, NODES
from delta_balance.demo.scenario import paper_scenario
from delta_balance.model.description import load_robot
from delta_balance.nodes import support
from delta_balance.nodes.cell_controller import CellController
from delta_balance.planning.paper import PAPER_MOVE
from delta_balance.planning.pick_place import BUDGET, LIFT, OBJECT_MASS, standard_cycle
from delta_balance.protocol import Event, Key, TRUE
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.integration

# Runs of the start-up race: DELTA_BALANCE_BAG_RUNS=20 for the 20 (about 10 s each);
# one in make test.
STARTUP_RUNS = int(os.environ.get('DELTA_BALANCE_BAG_RUNS', '1'))
CLIENT_TIMEOUT = 60.0  # s for the nodes to start and both goals to be planned
RETRY_PERIOD = 0.5  # s between two sends of a goal refused as transient, as examples/send_goal.py
PLANNER_TOPICS = {protocol.JOINT_TRAJECTORY: JointTrajectory,
                  protocol.OBJECT_SCHEDULE: JointTrajectory,
                  protocol.PLANNER_STATUS: DiagnosticArray}


def message_class(msgtype):
    """Return the rclpy class of ``pkg/msg/Type``."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def record_a_demo(ros_env, folder):
    """Play the demo's first moves and a cycle; return the bag and what the planner sent."""
    published = {name: [] for name in PLANNER_TOPICS}
    nodes = NodeProcesses(ros_env, folder)
    try:
        for name in NODES:
            nodes.start(name, [f'bag_path:={folder / "bag"}'] if name == 'monitor_node'
                        else [])
        context = rclpy.Context()
        rclpy.init(context=context, args=support.with_default_namespace([]))
        controller = CellController(context=context, watch=nodes.check_running)
        for name, message_type in PLANNER_TOPICS.items():
            controller.create_subscription(message_type, name, published[name].append,
                                           support.HISTORY)
        try:
            controller.play(paper_scenario()[:3])
            pick, place = standard_cycle(load_robot())
            controller.play_cycles([(pick, place)], LIFT, OBJECT_MASS, 'com_bangbang', BUDGET)
        finally:
            controller.destroy_node()
            context.try_shutdown()
        assert nodes.stop('monitor_node') == 0
    finally:
        nodes.stop_all()
    return folder / 'bag', {
        f'{protocol.NAMESPACE}/{name}': [serialize_message(message) for message in messages]
        for name, messages in published.items()}


def test_every_message_of_a_demo_bag_reads_with_rosbags_and_mcap_alike(ros_env, tmp_path):
    bag, published = record_a_demo(ros_env, tmp_path)
    recorded, decoded = {}, {}
    with Reader(bag) as reader:
        for connection, _, rawdata in reader.messages():
            message = TYPESTORE.deserialize_cdr(rawdata, connection.msgtype)  # rosbags' loop
            rclpy_class = message_class(connection.msgtype)
            # field for field what rclpy reads of the same bytes
            assert deserialize_message(bytes(TYPESTORE.serialize_cdr(
                message, connection.msgtype)), rclpy_class) == deserialize_message(
                    bytes(rawdata), rclpy_class), connection.topic
            recorded.setdefault(connection.topic, []).append(bytes(rawdata))
            decoded.setdefault(connection.topic, []).append(message)
    # the client's requests too: each goal in turn (sent again while the planner refused it
    # as not ready yet) and the cycle request
    goals = [(message.point.x, message.point.y, message.point.z)
             for message in decoded[f'{protocol.NAMESPACE}/{protocol.GOAL}']]
    turns = [goal for index, goal in enumerate(goals) if goals[index - 1:index] != [goal]]
    np.testing.assert_allclose(turns, [move.goal for move in paper_scenario()[:3]], atol=1e-12)
    assert decoded[f'{protocol.NAMESPACE}/{protocol.CYCLE}']
    for topic, messages in published.items():
        message_type = PLANNER_TOPICS[topic.removeprefix(f'{protocol.NAMESPACE}/')]
        assert messages, topic
        assert [deserialize_message(data, message_type) for data in recorded[topic]] \
            == [deserialize_message(data, message_type) for data in messages], topic
    second = {}
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, message in reader.iter_decoded_messages():
            second.setdefault(channel.topic, []).append(message)
    assert {topic: len(messages) for topic, messages in second.items()} \
        == {topic: len(messages) for topic, messages in decoded.items()}
    for topic in published:
        if topic.endswith(protocol.PLANNER_STATUS):
            continue
        assert [[list(point.positions) for point in message.points]
                for message in second[topic]] \
            == [[point.positions.tolist() for point in message.points]
                for message in decoded[topic]], topic
    print({topic: len(messages) for topic, messages in sorted(decoded.items())})


def spin_until(executor, condition, what, deadline):
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        executor.spin_once(timeout_sec=0.02)


def planned_goals(executor, client, goals, statuses, targets, deadline, heard=()):
    """
    Send each target until it is planned (a transient refusal is sent again).

    The first as soon as the planner's goal reader has matched the client's writer and each
    of the client's readers ``heard`` has matched a writer (a volatile reader hears only
    what is published after it matched).
    """
    spin_until(executor, lambda: any(
        info.node_name == 'planner_node'
        for info in client.get_subscriptions_info_by_topic(goals.topic_name))
        and goals.get_subscription_count() >= client.count_subscribers(goals.topic_name)
        and all(reader.get_publisher_count() > 0 for reader in heard),
        'the planner to take goals', deadline)
    for target in targets:
        while True:
            message = PointStamped()
            message.header.frame_id = protocol.BASE_FRAME
            message.point.x, message.point.y, message.point.z = map(float, target)
            answered = len(statuses)
            goals.publish(message)
            retry_at = time.monotonic() + RETRY_PERIOD
            spin_until(executor, lambda: len(statuses) > answered
                       and time.monotonic() >= retry_at, 'an answer', deadline)
            (answer,) = statuses[-1].status
            if answer.message == Event.PLANNED:
                break
            values = protocol.status_values(answer)
            assert values.get(Key.TRANSIENT) == TRUE, answer


@pytest.mark.parametrize('run', range(STARTUP_RUNS))
def test_a_bag_holds_every_trajectory_and_status_of_a_client_that_starts_with_the_nodes(
        run, ros_env, tmp_path):
    statuses, trajectories, monitor, sim = [], [], [], []
    nodes = NodeProcesses(ros_env, tmp_path)
    context = rclpy.Context()
    rclpy.init(context=context, args=support.with_default_namespace([]))
    client = rclpy.create_node('client', context=context)
    try:
        goals = client.create_publisher(PointStamped, protocol.GOAL, support.RELIABLE)
        # with the history the planner keeps: its answers to goals sent before this matched
        client.create_subscription(DiagnosticArray, protocol.PLANNER_STATUS, statuses.append,
                                   support.HISTORY)
        client.create_subscription(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                   trajectories.append, support.HISTORY)
        client.create_subscription(DiagnosticArray, protocol.MONITOR_STATUS, monitor.append,
                                   support.LATCHED)
        # volatile, as the sim writes it: the moves are done once it matched
        sim_status = client.create_subscription(DiagnosticArray, protocol.SIM_STATUS,
                                                sim.append, support.RELIABLE)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(client)
        for name in NODES:
            nodes.start(name, [f'bag_path:={tmp_path / "bag"}'] if name == 'monitor_node'
                        else [])
        deadline = time.monotonic() + CLIENT_TIMEOUT
        planned_goals(executor, client, goals, statuses, (PAPER_MOVE.goal, PAPER_MOVE.start),
                      deadline, heard=(sim_status,))
        # then the nodes are stopped once the second move is done (the planner's last
        # messages had that long to reach the monitor) and the monitor hears the planner
        spin_until(executor, lambda: any(
            status.message == Event.DONE
            and protocol.status_values(status).get(Key.TRAJECTORY_ID) == '2'
            for array in sim for status in array.status), 'the second move done', deadline)
        spin_until(executor, lambda: any(
            protocol.status_values(array.status[0]).get(Key.MEASURING) == TRUE
            for array in monitor[-1:]),
            'the monitor to measure', deadline)
        assert len(trajectories) == 2
    finally:
        nodes.stop_all()  # SIGINT, the monitor first
        client.destroy_node()
        context.try_shutdown()
    recorded = {}
    with Reader(tmp_path / 'bag') as reader:
        for connection, _, rawdata in reader.messages():
            recorded.setdefault(connection.topic, []).append(bytes(rawdata))
    for name, received in ((protocol.PLANNER_STATUS, statuses),
                           (protocol.JOINT_TRAJECTORY, trajectories)):
        message_type = PLANNER_TOPICS[name]
        assert [deserialize_message(data, message_type) for data in recorded.get(
            f'{protocol.NAMESPACE}/{name}', [])] == received, name
