"""
monitor_node: record every topic of the suite to a bag, and measure the shaking per move.

Each topic of the contract is subscribed raw: the CDR bytes go to the bag as they came, with
their receive time, and the few the metrics need (wrench, joint states, statuses) are
decoded by :mod:`delta_balance.bags`, the code ``delta-balance analyze`` reads the bag with.
A move runs from the sim's ``executing`` to its ``done`` (see :mod:`delta_balance.metrics`);
once the wrench and joint states have reached its end, its tared peak and RMS shaking
force and moment go to /delta/monitor/metrics, level WARN if it was interrupted.  As the
samples come, the tared shaking wrench itself goes to /delta/monitor/shaking_wrench (frame
delta_base, about O, stamped as the base wrench it comes from, to 0.2 us: stamps are
handled in float seconds): the base wrench less the static wrench of the configuration
and the tare (:mod:`delta_balance.analysis.shaking_stream`), with the payload of
/delta/payload_mass.  It is recorded too, and so are the sim's /delta/markers.  The bag is
closed, and readable, when the node stops (SIGINT or SIGTERM included), with every message
DDS had delivered by then.

An existing bag path is never overwritten: a numbered free name is taken.  A bag that
cannot be created or written (read-only or full disk) is an ERROR log and an ERROR
``not recording`` status on monitor/status; the node keeps measuring moves and publishing
their metrics, and tries a new bag (a free name again) every RETRY_PERIOD s until one
works, then says ``recording`` with the count of messages that went unrecorded.

The 1 kHz streams (wrench, joint states, clock) are not one executor wake-up per message,
which costs rclpy about 0.4 ms each: a timer takes them in batches every 20 ms, and so
does each status before it is handled, so that the samples received before it come first.
The node's own metrics and shaking wrench are taken with them, into the bag.
The shaking wrench of each batch is computed at once, vectorised, in the same timer, after
the statuses waiting have been handled.
"""

import json
from pathlib import Path
import time

from delta_balance import bags
from delta_balance.analysis.shaking_stream import ShakingStream
from delta_balance.metrics import (evaluate_move, JointSeries, MoveSegmenter, SampleBuffer,
                                   WrenchSeries)
from delta_balance.nodes import interface
from delta_balance.robot import check_payload, load_robot, RobotDescriptionError
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3, Wrench, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

STATUS_NAME = 'delta_balance/monitor'
# DiagnosticArray, latched: recording, or not and why.  Not recorded: a bag holds the topics
# of interface's contract.
# Best effort like the sensor-data publishers, but deep: a 1 kHz stream must wait in the
# reader, not be dropped, while the executor is busy with another callback.
STREAM = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Reliable, and deep enough for five 20 ms batches of 1 kHz samples.
BATCHES = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
RECORDED_TOPICS = (
    (interface.GOAL, PointStamped, interface.RELIABLE),
    (interface.PAYLOAD_MASS, Float64, interface.LATCHED),
    (interface.JOINT_TRAJECTORY, JointTrajectory, interface.RELIABLE),
    (interface.PLANNER_STATUS, DiagnosticArray, interface.RELIABLE),
    (interface.JOINT_STATES, JointState, STREAM),
    (interface.BASE_WRENCH, WrenchStamped, STREAM),
    (interface.SIM_STATUS, DiagnosticArray, interface.RELIABLE),
    (interface.MONITOR_METRICS, DiagnosticArray, interface.RELIABLE),
    (interface.CLOCK, Clock, STREAM),
    (interface.MARKERS, MarkerArray, interface.RELIABLE),
    (interface.SHAKING_WRENCH, WrenchStamped, STREAM),
)
OWN_TOPICS = (interface.MONITOR_METRICS, interface.SHAKING_WRENCH)  # recorded, not handled
BUFFER_CAPACITY = 2 ** 17  # samples kept for cutting moves: 131 s at 1 kHz
CHECK_PERIOD = 0.02  # s between takes of the streams and checks for moves ready to measure
DATA_GRACE = 1.0  # s to wait, after a move ended, for samples up to its end
RETRY_PERIOD = 10.0  # s between attempts to open a bag after one could not be written
PARAMETERS = (
    ('robot_description', '', "robot description YAML file ('' = the built-in paper robot)"),
    ('bag_path', '', "where to record ('' = delta_bag_<date>_<time> in the working "
     'directory); an existing path is never overwritten: a free name is taken'),
    ('storage', 'mcap', 'bag storage: ' + ', '.join(bags.STORAGE_PLUGINS)),
    ('record', True, 'record the topics to a bag (false: metrics only)'),
)


class MonitorNode(Node):
    """Bag recorder and shaking meter; the measuring is :mod:`delta_balance.metrics`'s."""

    EXECUTABLE = 'monitor_node'

    def __init__(self, *, context=None, namespace='delta', parameter_overrides=None):
        super().__init__('monitor_node', namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides)
        self.add_on_set_parameters_callback(self._check_parameters)
        for name, default, description in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(
                description=description + '; fixed at start', read_only=True))
        self.robot = load_robot(self.get_parameter('robot_description').value)
        self._status = self.create_publisher(DiagnosticArray, interface.MONITOR_STATUS,
                                             interface.LATCHED)
        self._bag_path = Path(self.get_parameter('bag_path').value or bags.default_bag_path())
        self._recorder = None
        self._retry_at = None  # monotonic time of the next attempt to record, if failed
        self.unrecorded = 0  # messages received while the bag could not be written
        if self.get_parameter('record').value:
            self._open_bag()
        self.received = {}
        self._wrench = SampleBuffer(WrenchSeries.WIDTH, BUFFER_CAPACITY)
        self._joints = SampleBuffer(JointSeries.WIDTH, BUFFER_CAPACITY)
        self._segmenter = MoveSegmenter()
        self._ended = []  # (move, receive time it ended), waiting for its last samples
        self._metrics = self.create_publisher(DiagnosticArray, interface.MONITOR_METRICS,
                                              interface.RELIABLE)
        self._shaking = ShakingStream(self.robot)
        self._shaking_wrench = self.create_publisher(WrenchStamped, interface.SHAKING_WRENCH,
                                                     BATCHES)
        decoders = {interface.BASE_WRENCH: self._on_wrench,
                    interface.PAYLOAD_MASS: self._on_payload,
                    interface.JOINT_STATES: self._on_joint_state,
                    interface.PLANNER_STATUS: self._on_statuses,
                    interface.SIM_STATUS: self._on_statuses}
        self._streams = []  # taken in batches by the timer, not one wake-up per message
        self._raw_subscriptions = [
            self._subscribe(name, message_type, qos, decoders.get(name))
            for name, message_type, qos in RECORDED_TOPICS]
        statuses = (interface.PLANNER_STATUS, interface.SIM_STATUS)
        self._statuses = [entry for entry, topic in zip(self._raw_subscriptions, RECORDED_TOPICS)
                          if topic[0] in statuses]
        self.create_timer(CHECK_PERIOD, self._check)

    def _check_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name == 'robot_description':
                try:
                    load_robot(parameter.value)
                except RobotDescriptionError as error:
                    return SetParametersResult(successful=False, reason=str(error))
            if parameter.name == 'storage' and parameter.value not in bags.STORAGE_PLUGINS:
                return SetParametersResult(
                    successful=False, reason=f'storage {parameter.value!r} is not one of '
                                             f'{", ".join(bags.STORAGE_PLUGINS)}')
        return SetParametersResult(successful=True)

    def _open_bag(self):
        try:
            recorder = bags.BagRecorder(self._bag_path, self.get_parameter('storage').value)
        except bags.BagError as error:
            self._not_recording(str(error))
            return
        if recorder.path != recorder.requested_path:
            self.get_logger().warning(f'{recorder.requested_path} exists: recording to '
                                      f'{recorder.path} instead')
        self.get_logger().info(f'recording to {recorder.path} ({recorder.storage})')
        self._recorder, self._retry_at = recorder, None
        self._publish_status(DiagnosticStatus.OK, 'recording', bag_path=recorder.path,
                             unrecorded=self.unrecorded)

    def _stop_recording(self, error):
        """Close the failed bag (readable if the disk takes its index), then wait to retry."""
        recorder, self._recorder = self._recorder, None
        try:
            recorder.close()
            self._not_recording(f'{error}; what it holds is closed and readable')
        except bags.BagError as close_error:
            self._not_recording(f'{error}; {close_error}')

    def _not_recording(self, reason):
        self._retry_at = time.monotonic() + RETRY_PERIOD
        self.get_logger().error(f'not recording: {reason}; next attempt in {RETRY_PERIOD:g} s')
        self._publish_status(DiagnosticStatus.ERROR, 'not recording', bag_path=self._bag_path,
                             error=reason, unrecorded=self.unrecorded)

    def _publish_status(self, level, message, **values):
        if not self.context.ok():  # a bag failing as the node stops on a signal: logged only
            return
        self._status.publish(interface.status_array(self.get_clock().now().to_msg(),
                                                    STATUS_NAME, level, message, values))

    def destroy_node(self):
        """
        Close the bag: from then on it has its index and metadata and reads back.

        The closing line is logged once the node is gone, so that after a signal (the
        context already shut down) rclpy does not try to publish it on /rosout.
        """
        if self._recorder is not None:  # what DDS delivered and no callback took yet
            for subscription, handle_message in self._raw_subscriptions:
                for data, info in interface.take_all(subscription):
                    handle_message(data, info, decode=False)
        recorder, self._recorder = self._recorder, None
        failure = None
        if recorder is not None:
            try:
                recorder.close()
            except bags.BagError as error:
                failure = error
        super().destroy_node()
        if failure is not None:
            self.get_logger().error(str(failure))
        elif recorder is not None:
            received = {topic: count for topic, count in self.received.items() if count}
            self.get_logger().info(f'closed bag {recorder.path}: '
                                   f'{json.dumps(recorder.counts, sort_keys=True)} of the '
                                   f'{json.dumps(received, sort_keys=True)} received')

    def _subscribe(self, name, message_type, qos, decoder):
        """Subscribe raw; return the subscription and what handles each of its messages."""
        topic = self.resolve_topic_name(name)
        msgtype = f'{message_type.__module__.split(".")[0]}/msg/{message_type.__name__}'
        self.received[topic] = 0

        def handle_message(data, info, decode=True):
            receive_ns = info['received_timestamp'] or time.time_ns()
            self.received[topic] += 1
            if self._recorder is not None:
                try:
                    self._recorder.write(topic, msgtype, data, receive_ns)
                except bags.BagError as error:
                    self._stop_recording(error)
            if self._retry_at is not None:
                self.unrecorded += 1
            if decode and decoder is not None:
                decoder(data, bags.receive_seconds(receive_ns))

        if qos is STREAM or name in OWN_TOPICS:
            # Nothing is incompatible with a best-effort volatile reader, nor with this node's
            # own publisher: no QoS event handlers, and the timer takes the waiting samples
            # in batches.  Its own messages wait in DDS until taken, so that a signal between
            # an executor's take and its callback cannot lose one from the bag.
            subscription = self.create_subscription(
                message_type, name, handle_message, qos, raw=True,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
                callback_group=interface.ReadOnDemand())
            self._streams.append((subscription, handle_message))
        else:
            subscription = self.create_subscription(message_type, name, handle_message, qos,
                                                    raw=True)
        return subscription, handle_message

    def _take_streams(self):
        for subscription, handle_message in self._streams:
            for data, info in interface.take_all(subscription):
                handle_message(data, info)

    def _on_wrench(self, data, receive_time):
        row = bags.wrench_row(data)
        self._wrench.append((receive_time, *row))
        self._shaking.add_wrench(receive_time, row)
        self._ended_now(self._segmenter.on_sample(receive_time, row[0]), receive_time)

    def _on_joint_state(self, data, receive_time):
        try:
            row = bags.joint_row(data, self.robot.joint_names)
        except bags.BagError as error:
            self.get_logger().error(str(error), throttle_duration_sec=5.0)
            return
        self._joints.append((receive_time, *row))
        self._shaking.add_joints(row)

    def _on_payload(self, data, receive_time):
        payload = deserialize_message(bytes(data), Float64).data
        try:
            check_payload(self.robot, payload)
        except RobotDescriptionError as error:  # the sim ignores it too
            self.get_logger().error(f'{interface.PAYLOAD_MASS} ignored: {error}')
            return
        self._take_statuses()
        self._publish_shaking(*self._shaking.carry(payload))

    def _on_statuses(self, data, receive_time):
        self._take_streams()  # the samples received before the status come first
        for status in bags.decode_statuses(data, receive_time):
            self._ended_now(self._segmenter.on_status(status), receive_time)
            if self._segmenter.active is not None:
                self._shaking.moving(self._segmenter.active)

    def _ended_now(self, moves, receive_time):
        for move in moves:
            self._shaking.moved(move)
        self._ended += [(move, receive_time) for move in moves]

    def _check(self):
        """Take the streams, notice a silent sim, measure the moves whose samples came."""
        if self._retry_at is not None and time.monotonic() >= self._retry_at:
            self._open_bag()
        self._take_streams()
        self._take_statuses()
        now = time.time()
        self._ended_now(self._segmenter.check_silence(now), now)
        self._publish_shaking(*self._shaking.take(now))
        waiting = []
        for move, ended_at in self._ended:
            arrived = min(self._wrench.latest[1], self._joints.latest[1]) >= move.end
            if arrived or now - ended_at > DATA_GRACE:
                self._publish_metrics(move)
            else:
                waiting.append((move, ended_at))
        self._ended = waiting

    def _take_statuses(self):
        """Handle the statuses waiting, before the shaking wrench: where moves start."""
        for subscription, handle_message in self._statuses:
            for data, info in interface.take_all(subscription):
                handle_message(data, info)

    def _publish_shaking(self, stamps, forces, moments):
        """Publish a tared shaking wrench per sample (see ShakingStream)."""
        for stamp, (fx, fy, fz), (mx, my, mz) in zip(stamps.tolist(), forces.tolist(),
                                                     moments.tolist()):
            self._shaking_wrench.publish(WrenchStamped(
                header=Header(stamp=interface.stamp_of(round(stamp * 1e9)),
                              frame_id=interface.BASE_FRAME),
                wrench=Wrench(force=Vector3(x=fx, y=fy, z=fz),
                              torque=Vector3(x=mx, y=my, z=mz))))

    def _publish_metrics(self, move):
        if self._wrench.oldest[1] > move.start:
            self.get_logger().warning(f'move {move.trajectory_id} began before the oldest '
                                      f'sample kept ({BUFFER_CAPACITY}): measured in part')
        try:
            metrics = evaluate_move(self.robot, move, WrenchSeries.from_rows(self._wrench.rows()),
                                    JointSeries.from_rows(self._joints.rows()))
        except ValueError as error:  # joint states the robot cannot assemble
            self.get_logger().error(f'move {move.trajectory_id} not measured: {error}')
            return
        level = DiagnosticStatus.WARN if move.interrupted else DiagnosticStatus.OK
        self._metrics.publish(interface.status_array(
            self.get_clock().now().to_msg(), STATUS_NAME, level, 'move', metrics.figures()))
        self.get_logger().info(
            f'move {move.trajectory_id} ({move.profile}, {move.payload:g} kg'
            f'{", interrupted" if move.interrupted else ""}): peak force '
            f'{metrics.peak_force:.1f} N (predicted {move.predicted_peak_force:.1f}), peak '
            f'moment {metrics.peak_moment:.1f} N m (predicted {move.predicted_peak_moment:.1f})')


def main(argv=None):
    interface.run_node(MonitorNode, __doc__.strip().splitlines()[0], argv)


if __name__ == '__main__':
    main()
