"""
monitor_node over DDS: metrics of a known shaking, its bag, and its end on a signal.

A test node plays the sim and the planner: it publishes joint states, a wrench made of the
static wrench of each configuration plus the planner's predicted shaking wrench (so the
peaks to expect are known exactly), and the statuses of a move.  In this process the
monitor shares the test's private context and executor; the signal tests run it as a
process.  Every wait is on a condition with a generous timeout, never a sleep.
"""

import json
import re
import signal
import subprocess
import sys
import time

from builtin_interfaces.msg import Time
from delta_balance import load_robot, plan_move
from delta_balance.bags import read_bag
from delta_balance.metrics import evaluate_move, segment_moves, WrenchSeries
from delta_balance.nodes import interface
from delta_balance.nodes.monitor_node import MonitorNode
from delta_balance.paper import PAPER_MOVE
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, WrenchStamped
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from test_metrics import force_plate, START

TIMEOUT = 60.0  # s for any one answer, on a loaded machine
RATE = 1000.0  # Hz, samples published per second, as by the sim
CHUNK = 25  # samples between two calls of publish_samples' progress()
PREDICTED = {'predicted_peak_force': 1513.5, 'predicted_peak_moment': 1717.25}


def stamp_of(seconds):
    nanoseconds = round(seconds * 1e9)
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class Rig(Node):
    """The sim and the planner as the monitor sees them, and an ear for its metrics."""

    def __init__(self, context, robot):
        super().__init__('rig', namespace='delta', context=context)
        self.robot = robot
        self.wrench = self.create_publisher(WrenchStamped, interface.BASE_WRENCH,
                                            interface.SENSOR_DATA)
        self.joints = self.create_publisher(JointState, interface.JOINT_STATES,
                                            interface.SENSOR_DATA)
        self.sim_status = self.create_publisher(DiagnosticArray, interface.SIM_STATUS,
                                                interface.RELIABLE)
        self.planner_status = self.create_publisher(DiagnosticArray, interface.PLANNER_STATUS,
                                                    interface.RELIABLE)
        self.goals = self.create_publisher(PointStamped, interface.GOAL, interface.RELIABLE)
        self.payload = self.create_publisher(Float64, interface.PAYLOAD_MASS,
                                             interface.LATCHED)
        self.metrics = []
        self.metrics_in = self.create_subscription(DiagnosticArray, interface.MONITOR_METRICS,
                                                   self.metrics.append, interface.RELIABLE)
        self.spinner = SingleThreadedExecutor(context=context)
        self.spinner.add_node(self)
        self.sent = {}

    def spin_until(self, condition, what):
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.spinner.spin_once(timeout_sec=0.02)

    def wait_for_monitor(self):
        publishers = (self.wrench, self.joints, self.sim_status, self.planner_status,
                      self.goals, self.payload)
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in publishers)
                        and self.metrics_in.get_publisher_count() > 0, 'the monitor')

    def count(self, publisher):
        self.sent[publisher.topic_name] = self.sent.get(publisher.topic_name, 0) + 1

    def publish_samples(self, wrench, joints, rows, progress=lambda: None):
        """Publish the samples of ``rows`` at the sim's pace (best effort drops bursts)."""
        names = list(self.robot.joint_names)
        started = time.monotonic()
        for count, index in enumerate(rows):
            while time.monotonic() < started + count / RATE:
                self.spinner.spin_once(timeout_sec=max(0.0, started + count / RATE
                                                       - time.monotonic()))
            message = WrenchStamped()
            message.header.stamp = stamp_of(wrench.stamp[index])
            message.header.frame_id = interface.BASE_FRAME
            force, moment = message.wrench.force, message.wrench.torque
            force.x, force.y, force.z = wrench.force[index].tolist()
            moment.x, moment.y, moment.z = wrench.moment[index].tolist()
            state = JointState(name=names, position=joints.positions[index].tolist())
            state.header.stamp = message.header.stamp
            self.wrench.publish(message)
            self.joints.publish(state)
            self.count(self.wrench)
            self.count(self.joints)
            if count % CHUNK == CHUNK - 1:
                progress()

    def publish_status(self, publisher, stamp, name, message, level=DiagnosticStatus.OK,
                       **values):
        publisher.publish(interface.status_array(stamp_of(stamp), name, level, message, values))
        self.count(publisher)

    def play_move(self, plan, trajectory_id, wrench, joints):
        """Play the planner's status, then the sim's: accepted, executing, samples, done."""
        self.publish_status(self.planner_status, START - 1.0, 'delta_balance/planner',
                            'planned', profile=plan.profile, payload=plan.payload,
                            **PREDICTED)
        # Acknowledged: the monitor has discovered this node's endpoints, the best-effort
        # streams' too, so that their samples are not lost to a reader still matching.
        assert self.planner_status.wait_for_all_acked(Duration(seconds=TIMEOUT))
        self.publish_status(self.sim_status, START - 0.5, 'delta_balance/sim', 'accepted',
                            trajectory_id=trajectory_id)
        rest = int(np.sum(wrench.stamp < START))
        self.publish_samples(wrench, joints, range(rest))
        self.publish_status(self.sim_status, START, 'delta_balance/sim', 'executing',
                            trajectory_id=trajectory_id)
        self.publish_samples(wrench, joints, range(rest, len(wrench.stamp)))
        self.publish_status(self.sim_status, START + plan.duration, 'delta_balance/sim',
                            'done', trajectory_id=trajectory_id)


def shifted(wrench, seconds):
    """Stamp the same wrench samples ``seconds`` later."""
    return WrenchSeries(wrench.receive_time, wrench.stamp + seconds, wrench.force,
                        wrench.moment)


def metrics_of(array):
    (status,) = array.status
    return dict({pair.key: pair.value for pair in status.values}, level=status.level,
                message=status.message)


@pytest.fixture(scope='module')
def robot():
    return load_robot()


@pytest.fixture
def rig(rclpy_context, robot):
    """Make the test's node; destroy it after, so that no latched sample outlives the test."""
    node = Rig(rclpy_context, robot)
    yield node
    for other in node.spinner.get_nodes():
        other.destroy_node()
    node.spinner.shutdown()


@pytest.fixture(scope='module')
def plan(robot):
    return plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration)


def test_the_metrics_of_a_known_shaking_and_the_bag_that_holds_it(
        rclpy_context, rig, tmp_path, robot, plan):
    monitor = MonitorNode(context=rclpy_context, parameter_overrides=[
        Parameter('bag_path', value=str(tmp_path / 'b'))])
    rig.spinner.add_node(monitor)
    rig.wait_for_monitor()
    rig.payload.publish(Float64(data=0.0))
    rig.count(rig.payload)
    wrench, joints = force_plate(plan)
    rig.play_move(plan, 1, wrench, joints)
    rig.spin_until(lambda: rig.metrics, 'the metrics of the move')
    first = metrics_of(rig.metrics[0])
    assert (first['level'], first['message']) == (DiagnosticStatus.OK, 'move')
    assert set(first) - {'level', 'message'} == {
        'trajectory_id', 'profile', 'payload', 'duration', 'peak_force', 'rms_force',
        'peak_moment', 'rms_moment', 'predicted_peak_force', 'predicted_peak_moment',
        'samples', 'interrupted'}
    assert (first['trajectory_id'], first['profile'], first['payload']) == \
        ('1', 'com_bangbang', '0.0')
    assert first['samples'] == str(len(plan.t)) and first['interrupted'] == 'false'
    assert float(first['duration']) == pytest.approx(plan.duration, abs=1e-9)
    assert float(first['peak_force']) == pytest.approx(plan.peak_shaking_force, rel=1e-9)
    assert float(first['peak_moment']) == pytest.approx(plan.peak_shaking_moment, rel=1e-9)
    rms = np.sqrt(np.mean(np.sum(plan.shaking_force ** 2, axis=1)))
    assert float(first['rms_force']) == pytest.approx(rms, rel=1e-9)
    assert float(first['predicted_peak_force']) == PREDICTED['predicted_peak_force']

    # A second move that the sim never finishes: it restarts (its clock starts again).
    later = shifted(wrench, 10.0)
    rig.publish_status(rig.sim_status, START + 10.0, 'delta_balance/sim', 'accepted',
                       trajectory_id=2)
    rig.publish_status(rig.sim_status, START + 10.0, 'delta_balance/sim', 'executing',
                       trajectory_id=2)
    resting = np.flatnonzero((later.stamp >= START + 10.0) & (later.stamp < START + 10.02))
    rig.publish_samples(later, joints, resting)
    # A restart comes long after the move began; here, once the monitor has its status.
    rig.spin_until(lambda: monitor.received['/delta/sim/status'] == 5, 'executing of 2')
    rig.publish_samples(shifted(wrench, -START), joints, range(5))
    rig.spin_until(lambda: len(rig.metrics) > 1, 'the metrics of the interrupted move')
    second = metrics_of(rig.metrics[1])
    assert (second['level'], second['interrupted']) == (DiagnosticStatus.WARN, 'true')
    assert second['trajectory_id'] == '2' and second['samples'] == str(len(resting))
    rig.spin_until(lambda: monitor.received['/delta/monitor/metrics'] == 2, 'own metrics')
    rig.spinner.remove_node(monitor)
    monitor.destroy_node()  # closes the bag
    received = dict(monitor.received)  # with what the closing took

    contents = read_bag(tmp_path / 'b', robot.joint_names)
    assert contents.counts == {topic: count for topic, count in received.items() if count}
    # Its own tared shaking wrench too (test_visual_nodes checks it).
    expected = dict(rig.sent, **{'/delta/monitor/metrics': 2, '/delta/monitor/shaking_wrench':
                                 received['/delta/monitor/shaking_wrench']})
    assert contents.counts == expected
    # delta-balance analyze recomputes the live figures from the bag, to the last digit.
    recomputed = [evaluate_move(robot, move, contents.wrench, contents.joints).figures()
                  for move in segment_moves(contents.statuses, contents.wrench)]
    assert [{key: interface.status_text(value) for key, value in values.items()}
            for values in recomputed] == [
        {key: value for key, value in metrics_of(array).items()
         if key not in ('level', 'message')} for array in rig.metrics]


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_mid_stream_leaves_a_readable_bag_with_all_it_received(
        rig, ros_env, tmp_path, robot, plan, signal_number):
    """
    Count what was published against what the bag holds: every message received is in it.

    Reliable topics, published and acknowledged before the signal: tolerance zero.  Best
    effort streams are not acknowledged: what the monitor received is what it logs at the
    end (bag == log == received, none lost in the monitor), including every sample of the
    move it measured before the signal, and no more than was published.
    """
    bag = tmp_path / 'bag'
    process = subprocess.Popen(
        [sys.executable, '-m', 'delta_balance.nodes.monitor_node', '--ros-args',
         '-p', f'bag_path:={bag}'], env=ros_env, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    try:
        rig.wait_for_monitor()
        wrench, joints = force_plate(plan)
        rig.play_move(plan, 1, wrench, joints)
        rig.spin_until(lambda: rig.metrics, 'the metrics of the move')
        assert metrics_of(rig.metrics[0])['samples'] == str(len(plan.t))
        later = shifted(wrench, 10.0)
        rig.publish_samples(later, joints, range(100))
        for number in range(5):  # reliable: once acknowledged, the monitor has them
            rig.goals.publish(PointStamped())
            rig.count(rig.goals)
        rig.payload.publish(Float64(data=4.0))
        rig.count(rig.payload)
        for publisher in (rig.goals, rig.payload):
            assert publisher.wait_for_all_acked(Duration(seconds=TIMEOUT))
        signalled = []
        rig.publish_samples(later, joints, range(100, len(later.stamp)), progress=lambda: (
            signalled or (process.send_signal(signal_number), signalled.append(True))))
        output, _ = process.communicate(timeout=TIMEOUT)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, output
    closing = re.search(r'closed bag (\S+): (\{.*?\}) of the (\{.*?\}) received', output)
    assert closing and closing.group(1) == str(bag), output
    logged, received = json.loads(closing.group(2)), json.loads(closing.group(3))
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
    assert counts == logged == received
    for topic in ('/delta/goal', '/delta/payload_mass', '/delta/planner/status',
                  '/delta/sim/status'):
        assert counts[topic] == rig.sent[topic], topic
    assert counts['/delta/monitor/metrics'] == 1
    recorded = read_bag(bag, robot.joint_names).wrench.stamp
    measured = wrench.stamp[wrench.stamp >= START]  # what the metrics were computed on
    assert np.abs(recorded[:, None] - measured).min(axis=0).max() < 1e-9
    assert len(measured) < counts['/delta/base_wrench'] <= rig.sent['/delta/base_wrench']
