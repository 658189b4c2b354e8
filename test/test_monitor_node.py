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

from delta_balance import load_robot
from delta_balance.analysis.bags import read_bag
from delta_balance.analysis.records import WrenchSeries
from delta_balance.analysis.shaking import frame_residual_at, measure_moves
from delta_balance.nodes.monitor_node import MonitorNode
from delta_balance.planning.paper import summary
from delta_balance.protocol import status_text
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from helpers import force_plate, START
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from ros_helpers import metrics_of, PREDICTED, TIMEOUT
from rosbags.rosbag2 import Reader
from std_msgs.msg import Float64

pytestmark = pytest.mark.integration


def shifted(wrench, seconds):
    """Stamp the same wrench samples ``seconds`` later."""
    return WrenchSeries(wrench.receive_time, wrench.stamp + seconds, wrench.force,
                        wrench.moment)


def start_monitor(rclpy_context, rig, tmp_path):
    """Start a monitor in this process, bagging under ``tmp_path``, heard with 0 kg."""
    monitor = MonitorNode(context=rclpy_context, parameter_overrides=[
        Parameter('bag_path', value=str(tmp_path / 'b'))])
    rig.spinner.add_node(monitor)
    rig.wait_for_monitor()
    rig.payload.publish(Float64(data=0.0))
    rig.count(rig.payload)
    return monitor


def test_the_metrics_of_a_known_shaking_and_the_bag_that_holds_it(
        rclpy_context, rig, tmp_path, robot, paper_plan):
    monitor = start_monitor(rclpy_context, rig, tmp_path)
    wrench, joints = force_plate(paper_plan)
    rig.play_move(paper_plan, 1, wrench, joints)
    rig.spin_until(lambda: rig.metrics, 'the metrics of the move')
    first = metrics_of(rig.metrics[0])
    assert (first['level'], first['message']) == (DiagnosticStatus.OK, 'move')
    assert set(first) - {'level', 'message'} == {
        'trajectory_id', 'profile', 'payload', 'duration', 'peak_force', 'rms_force',
        'peak_moment', 'rms_moment', 'predicted_peak_force', 'predicted_peak_moment',
        'samples', 'interrupted', 'frame_residual_amplitude', 'frame_worst_residual_amplitude',
        'frame_settling_time', 'frame_mode_residual_amplitudes'}
    # The frame's figures of the measured wrench: those the plan predicts for its force.
    predicted = summary(paper_plan, load_robot())
    assert float(first['frame_worst_residual_amplitude']) == pytest.approx(
        predicted['frame_worst_residual_amplitude'], rel=1e-6)
    assert (first['trajectory_id'], first['profile'], first['payload']) == \
        ('1', 'com_bangbang', '0.0')
    assert first['samples'] == str(len(paper_plan.t)) and first['interrupted'] == 'false'
    assert float(first['duration']) == pytest.approx(paper_plan.duration, abs=1e-9)
    assert float(first['peak_force']) == pytest.approx(paper_plan.peak_shaking_force, rel=1e-9)
    assert float(first['peak_moment']) == pytest.approx(paper_plan.peak_shaking_moment, rel=1e-9)
    rms = np.sqrt(np.mean(np.sum(paper_plan.shaking_force ** 2, axis=1)))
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
    recomputed = [metrics.figures() for metrics in measure_moves(
        robot, contents.statuses, contents.wrench, contents.joints)]
    assert [{key: status_text(value) for key, value in values.items()
             if value is not None} for values in recomputed] == [
        {key: value for key, value in metrics_of(array).items()
         if key not in ('level', 'message')} for array in rig.metrics]


def test_a_move_whose_gripper_missed_its_belt_s_object_is_measured_at_warn(
        rclpy_context, rig, tmp_path, robot, paper_plan):
    """
    The sim's missed status during a move: the move's metrics carry it, at WARN.

    And the frame's residual when the plan met the object, from the shaking until then.
    """
    start_monitor(rclpy_context, rig, tmp_path)
    wrench, joints = force_plate(paper_plan)
    pick_time = 0.4 * paper_plan.duration
    rig.play_move(paper_plan, 1, wrench, joints, halfway=(
        'missed', DiagnosticStatus.WARN, {'pick_position_error': 0.0041,
                                          'pick_velocity_error': 0.0002}),
                  planned={'pick_time': pick_time})
    rig.spin_until(lambda: rig.metrics, 'the metrics of the move')
    metrics = metrics_of(rig.metrics[0])
    assert metrics['level'] == DiagnosticStatus.WARN and metrics['missed'] == 'true'
    assert (float(metrics['pick_position_error']), float(metrics['pick_velocity_error'])) \
        == (0.0041, 0.0002)
    assert metrics['interrupted'] == 'false'
    assert float(metrics['frame_residual_at_pick']) == pytest.approx(frame_residual_at(
        robot.frame, paper_plan.t, paper_plan.shaking_force, pick_time), rel=1e-6)
    assert float(metrics['frame_residual_at_pick']) != pytest.approx(
        float(metrics['frame_residual_amplitude']), rel=1e-3)


@pytest.mark.parametrize('signal_number', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_mid_stream_leaves_a_readable_bag_with_all_it_received(
        rig, ros_env, tmp_path, robot, paper_plan, signal_number):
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
        wrench, joints = force_plate(paper_plan)
        rig.play_move(paper_plan, 1, wrench, joints)
        rig.spin_until(lambda: rig.metrics, 'the metrics of the move')
        assert metrics_of(rig.metrics[0])['samples'] == str(len(paper_plan.t))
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
