"""
monitor_node when things go wrong: an existing bag, a disk it cannot write, a sim killed.

Each bag fault is sent over the topics to a monitor in this process; the test then checks
the refusal (a new name, or an ERROR on monitor/status and in the log) and that a move is
still measured afterwards.  The killed sim is the real executables, as processes.
"""

import errno
import math
import os
from pathlib import Path
import signal
import time

from delta_balance import protocol
from delta_balance.analysis.bags import BagRecorder, read_bag
from delta_balance.demo.processes import NodeProcesses
from delta_balance.nodes import monitor_node, support
from delta_balance.nodes.monitor_node import MonitorNode
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, WrenchStamped
from helpers import force_plate
import pytest
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from ros_helpers import hold_message, metrics_of, TIMEOUT
import rosbags.rosbag2
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.integration

RESEND = 3.0  # s between two sends of what a new sim may have missed
HOLD = 0.5  # s, the moves measured before and after the sim is killed
SAMPLED_BEFORE_KILL = 0.2  # s of the long hold's wrench heard before the sim is killed
BIG = 200_000  # positions in one trajectory message: 1.6 MB, more than an mcap chunk


class Ear:
    """The monitor's own status, as a cell controller would hear it (latched)."""

    def __init__(self, rig):
        self.rig = rig
        self.statuses = []
        rig.create_subscription(DiagnosticArray, protocol.MONITOR_STATUS,
                                lambda array: self.statuses.append(metrics_of(array)),
                                support.LATCHED)

    def wait_for(self, message):
        self.rig.spin_until(lambda: any(s['message'] == message for s in self.statuses),
                            f'monitor/status {message!r}')
        return next(s for s in self.statuses if s['message'] == message)


def start_monitor(rig, context, bag):
    monitor = MonitorNode(context=context, parameter_overrides=[
        Parameter('bag_path', value=str(bag))])
    rig.spinner.add_node(monitor)
    rig.wait_for_monitor()
    return monitor


def measure_a_move(rig, paper_plan):
    """Play the paper's move; return its metrics, which must be a normal move's."""
    count = len(rig.metrics)
    rig.play_move(paper_plan, 1, *force_plate(paper_plan))
    rig.spin_until(lambda: len(rig.metrics) > count, 'the metrics of the move')
    metrics = metrics_of(rig.metrics[-1])
    assert (metrics['level'], metrics['interrupted']) == (DiagnosticStatus.OK, 'false')
    assert metrics['samples'] == str(len(paper_plan.t))
    return metrics


def stop_monitor(rig, monitor):
    rig.spinner.remove_node(monitor)
    monitor.destroy_node()


def test_an_existing_bag_is_left_as_it_was_and_a_new_name_taken(
        rclpy_context, rig, tmp_path, robot, paper_plan):
    bag = tmp_path / 'bag'
    with BagRecorder(bag) as old:
        old.write('/delta/goal', 'geometry_msgs/msg/PointStamped',
                  serialize_message(PointStamped()), 1)
    before = {path: path.read_bytes() for path in bag.rglob('*')}
    ear = Ear(rig)
    monitor = start_monitor(rig, rclpy_context, bag)
    recording = ear.wait_for('recording')
    assert (recording['level'], recording['bag_path']) == (DiagnosticStatus.OK, f'{bag}_1')
    measure_a_move(rig, paper_plan)
    stop_monitor(rig, monitor)
    assert {path: path.read_bytes() for path in bag.rglob('*')} == before
    assert read_bag(f'{bag}_1', robot.joint_names).counts['/delta/base_wrench'] > 0


def test_a_read_only_destination_is_an_error_and_moves_are_still_measured(
        rclpy_context, rig, paper_plan, capfd):
    # sysfs refuses a new folder to root too (EPERM), where chmod 0555 would not.
    bag = Path('/sys/delta_balance_test_bag')
    ear = Ear(rig)
    monitor = start_monitor(rig, rclpy_context, bag)
    refused = ear.wait_for('not recording')
    assert refused['level'] == DiagnosticStatus.ERROR and str(bag) in refused['error']
    assert f'not recording: cannot create the bag {bag}' in capfd.readouterr().err
    measure_a_move(rig, paper_plan)
    assert not bag.exists()
    stop_monitor(rig, monitor)


class FullDisk:
    """
    A bag file on a disk that is full while :attr:`FullDiskWriter.full`: writes fail then.

    Mounting a tiny tmpfs needs privileges CI may not have.  Every write raises ENOSPC
    while the disk is full, as the kernel's does, through the same rosbags code paths;
    once space is freed, writes go to the real file.  A bag opened on it and not yet
    written to works after the space is freed, as on a real disk.
    """

    def __init__(self, file):
        self._file = file

    def write(self, data):
        if FullDiskWriter.full:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self._file.write(data)

    def __getattr__(self, name):
        return getattr(self._file, name)


class FullDiskWriter(rosbags.rosbag2.Writer):
    """A rosbags Writer whose bag file is on a :class:`FullDisk`."""

    full = True

    def open(self):  # noqa: A003 (rosbags' name)
        super().open()
        self.storage.bio = FullDisk(self.storage.bio)


@pytest.fixture
def full_disk(monkeypatch):
    """Record on a full disk, and retry soon after a failure."""
    monkeypatch.setattr('delta_balance.analysis.bags.Writer', FullDiskWriter)
    monkeypatch.setattr(FullDiskWriter, 'full', True)
    monkeypatch.setattr(monitor_node, 'RETRY_PERIOD', 0.5)


def test_a_full_disk_is_an_error_then_recording_resumes_in_a_new_bag(
        rclpy_context, rig, tmp_path, robot, paper_plan, full_disk, capfd):
    bag = tmp_path / 'bag'
    ear = Ear(rig)
    trajectories = rig.create_publisher(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                        support.HISTORY)
    monitor = start_monitor(rig, rclpy_context, bag)
    rig.spin_until(lambda: trajectories.get_subscription_count(), 'the monitor')
    trajectories.publish(JointTrajectory(points=[JointTrajectoryPoint(
        positions=[0.0] * BIG)]))
    refused = ear.wait_for('not recording')
    assert refused['level'] == DiagnosticStatus.ERROR, refused
    assert f'cannot write to the bag {bag}: No space left on device' in refused['error']
    assert 'left without its index' in refused['error']  # no room to close it either
    assert 'not recording' in capfd.readouterr().err
    measure_a_move(rig, paper_plan)  # measured while nothing can be recorded

    FullDiskWriter.full = False  # space freed
    # Each attempt while the disk was full took a new name (bag_1, bag_2, ...): the monitor
    # records to the one its latest status names, now that it can.
    rig.spin_until(lambda: ear.statuses[-1]['message'] == 'recording', 'recording again')
    for _ in range(3):
        rig.goals.publish(PointStamped())
    assert rig.goals.wait_for_all_acked(Duration(seconds=TIMEOUT))
    rig.spin_until(lambda: monitor.received['/delta/goal'] == 3, 'the goals')
    stop_monitor(rig, monitor)
    resumed = next(status for status in reversed(ear.statuses)
                   if status['message'] == 'recording')
    assert resumed['bag_path'].startswith(f'{bag}_'), resumed
    assert int(resumed['unrecorded']) > 0  # the move measured while nothing was recorded
    assert read_bag(resumed['bag_path'], robot.joint_names).counts['/delta/goal'] == 3


def seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def until(rig, attempt, answered, what):
    """
    Call ``attempt()`` every RESEND s until ``answered()``.

    A killed sim's endpoints stay in the graph until its lease ends, and a new one's are
    matched a moment after it publishes: what is sent meanwhile can miss the new sim, or
    the monitor can miss what the sim does.  Sending again is harmless (a hold sent twice
    is refused as busy, or held twice).
    """
    deadline = time.monotonic() + TIMEOUT
    while not answered():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        attempt()
        resend = time.monotonic() + RESEND
        rig.spin_until(lambda: time.monotonic() > resend or answered(), what)


class CellProbe:
    """Sends holds to the sim processes and hears the sim's and the monitor's statuses."""

    def __init__(self, rig):
        self.rig = rig
        self.statuses = []
        self.joint_state = None
        self.wrench_stamp = -math.inf  # of the latest base wrench heard
        self.trajectories = rig.create_publisher(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                                 support.HISTORY)
        rig.create_subscription(DiagnosticArray, protocol.SIM_STATUS, self._on_status,
                                support.RELIABLE)
        rig.create_subscription(JointState, protocol.JOINT_STATES, self._on_joint_state,
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        rig.create_subscription(WrenchStamped, protocol.BASE_WRENCH, self._on_wrench,
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))

    def _on_status(self, array):
        self.statuses.append(dict(metrics_of(array), stamp=seconds(array.header.stamp)))

    def _on_joint_state(self, message):
        self.joint_state = message

    def _on_wrench(self, message):
        self.wrench_stamp = seconds(message.header.stamp)

    def hold(self, duration):
        """Have the sim hold for ``duration`` s; return its executing status once it comes."""
        self.joint_state, count = None, len(self.statuses)
        self.rig.spin_until(lambda: self.joint_state is not None, 'a sim')
        until(self.rig, lambda: self.trajectories.publish(hold_message(
            self.rig.robot, self.joint_state.position, duration=duration)),
            lambda: self._since(count, 'accepted'), 'a sim to accept the hold')
        self.rig.spin_until(lambda: self._since(count, 'executing'), 'the hold to start')
        return next(status for status in self.statuses[count:]
                    if status['message'] == 'executing')

    def measured_hold(self):
        """Hold until the monitor measures a normal move (it may not hear a new sim yet)."""
        count = len(self.rig.metrics)

        def measured():
            return next((metrics for metrics in map(metrics_of, self.rig.metrics[count:])
                         if metrics['interrupted'] == 'false'), None)

        until(self.rig, lambda: self.hold(HOLD), measured, 'the metrics of a hold')
        return measured()

    def _since(self, count, message):
        return any(status['message'] == message for status in self.statuses[count:])


def test_a_sim_killed_mid_move_is_an_interrupted_move_then_moves_are_normal(
        rig, ros_env, tmp_path):
    probe = CellProbe(rig)
    nodes = NodeProcesses(ros_env, tmp_path)
    try:
        nodes.start('monitor_node', [f'bag_path:={tmp_path / "bag"}'])
        nodes.start('sim_node')
        rig.wait_for_monitor()
        probe.measured_hold()  # the monitor hears this sim
        executing = probe.hold(duration=30.0)
        long_hold = executing['trajectory_id']
        # Killed once its samples of the move flow: the monitor, subscribed like the probe,
        # has them too.  (A sim dead before its first sample: test_metrics' silent sim.)
        rig.spin_until(lambda: probe.wrench_stamp >= executing['stamp'] + SAMPLED_BEFORE_KILL,
                       'wrench samples of the long hold')
        os.kill(nodes.processes.pop('sim_node').pid, signal.SIGKILL)

        def metrics_of_long_hold():
            return next((metrics for metrics in map(metrics_of, rig.metrics)
                         if metrics['trajectory_id'] == long_hold), None)

        rig.spin_until(metrics_of_long_hold, 'the metrics of the interrupted move')
        interrupted = metrics_of_long_hold()
        assert (interrupted['level'], interrupted['interrupted']) == \
            (DiagnosticStatus.WARN, 'true'), interrupted
        assert 0.0 <= float(interrupted['duration']) < 30.0 and int(interrupted['samples']) > 0

        nodes.start('sim_node')
        after = probe.measured_hold()
        assert after['level'] == DiagnosticStatus.OK, after
        assert float(after['duration']) == pytest.approx(HOLD)
        assert nodes.stop('monitor_node') == 0
    finally:
        nodes.stop_all()
