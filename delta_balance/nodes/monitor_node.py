"""
monitor_node: record every topic of the suite to a bag, and measure the shaking per move.

Each topic of the contract is subscribed raw: the CDR bytes go to the bag as they came (a
trajectory's cut where its last field ends, :func:`bags.cdr_trimmed`), with their receive
time, and the few the metrics need (wrench, joint states, statuses) are decoded by
:mod:`delta_balance.analysis.bags`, as ``delta-balance analyze`` decodes the bag.
Moves are cut by :mod:`delta_balance.analysis.segmenter`; once the wrench and joint states
have reached a move's end, its tared figures go to /delta/monitor/metrics, level WARN if
it was interrupted.  The bag is closed, and readable, when the node stops (SIGINT or
SIGTERM included), with every message DDS had delivered by then.

As the samples come, the tared shaking wrench itself goes to monitor/shaking_wrench
(:mod:`delta_balance.analysis.shaking_stream`), recorded too, as are the sim's markers.
An existing bag path is never overwritten; a bag that cannot be written is reported on
monitor/status and retried (doc/interfaces.md, "What the monitor refuses").  The 1 kHz streams are
taken in batches by a timer, not one executor wake-up per message.
"""

import json
import math
from pathlib import Path
import time

from delta_balance import protocol
from delta_balance.analysis import bags
from delta_balance.analysis.buffer import SampleBuffer
from delta_balance.analysis.records import JointSeries, WrenchSeries
from delta_balance.analysis.segmenter import MoveSegmenter
from delta_balance.analysis.shaking import evaluate_move
from delta_balance.analysis.shaking_stream import ShakingStream
from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import check_payload, load_robot, RobotDescriptionError
from delta_balance.nodes import parameters, support
from delta_balance.protocol import Event, Key, Source
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3, Wrench, WrenchStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, MultiDOFJointState
from std_msgs.msg import Float64, Header, String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

# Best effort, but deep: a 1 kHz stream must wait in the reader, not be dropped, while the
# executor is busy with another callback.
STREAM_READER = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE,
                           history=HistoryPolicy.KEEP_LAST)
RECORDED_TOPICS = (
    (protocol.GOAL, PointStamped, support.RELIABLE),
    (protocol.CYCLE, MultiDOFJointState, support.RELIABLE),
    (protocol.PAYLOAD_MASS, Float64, support.LATCHED),
    # The planner's, with the history it keeps: what went out before they matched too.
    (protocol.JOINT_TRAJECTORY, JointTrajectory, support.HISTORY),
    (protocol.OBJECT_SCHEDULE, JointTrajectory, support.HISTORY),
    (protocol.PLANNER_STATUS, DiagnosticArray, support.HISTORY),
    (protocol.JOINT_STATES, JointState, STREAM_READER),
    (protocol.BASE_WRENCH, WrenchStamped, STREAM_READER),
    (protocol.SIM_STATUS, DiagnosticArray, support.RELIABLE),
    (protocol.MONITOR_METRICS, DiagnosticArray, support.RELIABLE),
    (protocol.CLOCK, Clock, STREAM_READER),
    (protocol.MARKERS, MarkerArray, support.RELIABLE),
    (protocol.ROBOT_DESCRIPTION, String, support.LATCHED),
    (protocol.SHAKING_WRENCH, WrenchStamped, STREAM_READER),
)
OWN_TOPICS = (protocol.MONITOR_METRICS, protocol.SHAKING_WRENCH)  # recorded, not handled
BUFFER_CAPACITY = 2 ** 17  # samples kept for cutting moves: 131 s at 1 kHz
CHECK_PERIOD = 0.02  # s between takes of the streams and checks for moves ready to measure
DATA_GRACE = 1.0  # s to wait, after a move ended, for samples up to its end
RETRY_PERIOD = 10.0  # s between attempts to open a bag after one could not be written
PARAMETERS = (
    parameters.ROBOT_CONFIG,
    parameters.Spec('bag_path', '', "where to record ('' = delta_bag_<date>_<time> in the "
                    'working directory); an existing path is never overwritten: a free name '
                    'is taken', read_only=True),
    parameters.Spec('storage', 'mcap', 'bag storage', read_only=True,
                    choices=tuple(bags.STORAGE_PLUGINS)),
    parameters.Spec('record', True, 'record the topics to a bag (false: metrics only)',
                    read_only=True),
)
# Each matched to a writer before the monitor says it is measuring: the planner's and the
# sim's topics (the sim's /clock only when it is not real time, so not among them).
HEARD_BEFORE_MEASURING = (protocol.JOINT_TRAJECTORY, protocol.OBJECT_SCHEDULE,
                          protocol.PLANNER_STATUS, protocol.JOINT_STATES, protocol.BASE_WRENCH,
                          protocol.SIM_STATUS, protocol.ROBOT_DESCRIPTION, protocol.MARKERS)


class MonitorNode(Node):
    """Bag recorder and shaking meter; the measuring is :mod:`delta_balance.analysis.shaking`'s."""

    EXECUTABLE = 'monitor_node'
    # s it keeps reading after a stop: the messages in flight go into the bag
    STOP_DRAIN = 0.3
    # s after its readers matched the planner's and the sim's writers during which the
    # history the planner keeps may still be on its way (one writer can match a reader a
    # while after the reader matched it): a stop within it keeps reading to its end.
    HISTORY_GRACE = 2.0

    def __init__(self, **node_options):
        super().__init__('monitor_node', **node_options)
        values = parameters.declare(self, PARAMETERS)
        self.robot = load_robot(values['robot_config'] or None)
        self._status = self.create_publisher(DiagnosticArray, protocol.MONITOR_STATUS,
                                             support.LATCHED)
        self._bag_path = Path(values['bag_path'] or bags.default_bag_path())
        self._storage = values['storage']
        self._recorder = None
        self._retry_at = None  # monotonic time of the next attempt to record, if failed
        self.unrecorded = 0  # messages received while the bag could not be written
        self.measuring = False  # every stream and status of a move is heard
        self._measuring_since = None  # monotonic s
        self._latest_status = (DiagnosticStatus.OK, Event.NOT_RECORDING,
                               {Key.REASON: 'record is false'})
        if values['record']:
            self._open_bag()
        else:
            self._publish_status(*self._latest_status[:2], **self._latest_status[2])
        self.received = {}
        self._wrench = SampleBuffer(WrenchSeries.WIDTH, BUFFER_CAPACITY)
        self._joints = SampleBuffer(JointSeries.WIDTH, BUFFER_CAPACITY)
        self._segmenter = MoveSegmenter()
        self._ended = []  # (move, receive time it ended), waiting for its last samples
        self._metrics = self.create_publisher(DiagnosticArray, protocol.MONITOR_METRICS,
                                              support.RELIABLE)
        self._shaking = ShakingStream(self.robot)
        self._shaking_wrench = self.create_publisher(WrenchStamped, protocol.SHAKING_WRENCH,
                                                     support.STREAM)
        decoders = {protocol.BASE_WRENCH: self._on_wrench,
                    protocol.PAYLOAD_MASS: self._on_payload,
                    protocol.JOINT_STATES: self._on_joint_state,
                    protocol.PLANNER_STATUS: self._on_statuses,
                    protocol.SIM_STATUS: self._on_statuses}
        self._streams = []  # taken in batches by the timer, not one wake-up per message
        self._raw_subscriptions = [
            self._subscribe(name, message_type, qos, decoders.get(name))
            for name, message_type, qos in RECORDED_TOPICS]
        entries = {name: entry for entry, (name, _, _) in zip(self._raw_subscriptions,
                                                              RECORDED_TOPICS)}
        self._heard_before_measuring = [entries[name][0] for name in HEARD_BEFORE_MEASURING]
        self._statuses = [entries[name] for name in (protocol.PLANNER_STATUS, protocol.SIM_STATUS)]
        self.create_timer(CHECK_PERIOD, self._check)

    def _open_bag(self):
        try:
            recorder = bags.BagRecorder(self._bag_path, self._storage)
        except bags.BagError as error:
            self._not_recording(str(error))
            return
        if recorder.path != recorder.requested_path:
            self.get_logger().warning(f'{recorder.requested_path} exists: recording to '
                                      f'{recorder.path} instead')
        self.get_logger().info(f'recording to {recorder.path} ({recorder.storage})')
        self._recorder, self._retry_at = recorder, None
        self._publish_status(DiagnosticStatus.OK, Event.RECORDING, bag_path=recorder.path,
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
        self._publish_status(DiagnosticStatus.ERROR, Event.NOT_RECORDING, bag_path=self._bag_path,
                             error=reason, unrecorded=self.unrecorded)

    def _publish_status(self, level, message, **values):
        """Say whether it records (latched), and whether it is measuring yet."""
        self._latest_status = (level, message, values)
        if not self.context.ok():  # a bag failing as the node stops on a signal: logged only
            return
        self._status.publish(support.status_array(
            self.get_clock().now().to_msg(), Source.MONITOR, level, message,
            dict(values, **{Key.MEASURING: self.measuring})))

    def _check_measuring(self):
        """
        Measuring once samples of both streams came and each reader of the planner and sim matched.

        Readers matched to a writer, not writers in the graph: a writer discovered is not
        yet one whose messages reach this node.
        """
        heard = not (math.isnan(self._wrench.latest[0]) or math.isnan(self._joints.latest[0]))
        if heard and all(subscription.get_publisher_count() > 0
                         for subscription in self._heard_before_measuring):
            self.measuring = True
            self._measuring_since = time.monotonic()
            self.get_logger().info('measuring: every topic of the planner and the sim is heard')
            self._publish_status(self._latest_status[0], self._latest_status[1],
                                 **self._latest_status[2])

    def drain_deadline(self):
        """Return until when (monotonic s) a stop keeps reading: see HISTORY_GRACE."""
        deadline = time.monotonic() + self.STOP_DRAIN
        if self._measuring_since is None:
            return deadline
        return max(deadline, self._measuring_since + self.HISTORY_GRACE)

    def destroy_node(self):
        """
        Close the bag: from then on it has its index and metadata and reads back.

        The closing line is logged once the node is gone, so that after a signal (the
        context already shut down) rclpy does not try to publish it on /rosout.
        """
        if self._recorder is not None:  # what DDS delivered and no callback took yet
            for subscription, handle_message in self._raw_subscriptions:
                for data, info in support.take_all(subscription):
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

        if qos is STREAM_READER or name in OWN_TOPICS:
            # Nothing is incompatible with a best-effort volatile reader, nor with this node's
            # own publisher: no QoS event handlers, and the timer takes the waiting samples
            # in batches.  Its own messages wait in DDS until taken, so that a signal between
            # an executor's take and its callback cannot lose one from the bag.
            subscription = self.create_subscription(
                message_type, name, handle_message, qos, raw=True,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
                callback_group=support.ReadOnDemand())
            self._streams.append((subscription, handle_message))
        else:
            subscription = self.create_subscription(message_type, name, handle_message, qos,
                                                    raw=True)
        return subscription, handle_message

    def _take_streams(self):
        for subscription, handle_message in self._streams:
            for data, info in support.take_all(subscription):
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
            self.get_logger().error(f'{protocol.PAYLOAD_MASS} ignored: {error}')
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
        if not self.measuring:
            self._check_measuring()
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
            for data, info in support.take_all(subscription):
                handle_message(data, info)

    def _publish_shaking(self, stamps, forces, moments):
        """Publish a tared shaking wrench per sample (see ShakingStream)."""
        for stamp, (fx, fy, fz), (mx, my, mz) in zip(stamps.tolist(), forces.tolist(),
                                                     moments.tolist()):
            self._shaking_wrench.publish(WrenchStamped(
                header=Header(stamp=support.time_message(round(stamp * 1e9)),
                              frame_id=protocol.BASE_FRAME),
                wrench=Wrench(force=Vector3(x=fx, y=fy, z=fz),
                              torque=Vector3(x=mx, y=my, z=mz))))

    def _publish_metrics(self, move):
        if self._wrench.oldest[1] > move.start:
            self.get_logger().warning(f'move {move.trajectory_id} began before the oldest '
                                      f'sample kept ({BUFFER_CAPACITY}): measured in part')
        try:
            metrics = evaluate_move(self.robot, move, WrenchSeries.from_rows(self._wrench.rows()),
                                    JointSeries.from_rows(self._joints.rows()))
        except DeltaBalanceError as error:  # joint states the robot cannot assemble
            self.get_logger().error(f'move {move.trajectory_id} not measured: {error}')
            return
        level = DiagnosticStatus.WARN if move.interrupted or move.missed else DiagnosticStatus.OK
        figures = metrics.figures()
        self._metrics.publish(support.status_array(
            self.get_clock().now().to_msg(), Source.MONITOR, level, Event.MOVE, figures))
        picked = '' if math.isnan(move.pick_position_error) else (
            f'; {"missed" if move.missed else "picked"} its object off the belt '
            f'{1e3 * move.pick_position_error:.2f} mm and '
            f'{1e3 * move.pick_velocity_error:.2f} mm/s from it')
        if figures.get(Key.FRAME_RESIDUAL_AT_PICK) is not None:
            picked += (f', the frame ringing '
                       f'{1e6 * figures[Key.FRAME_RESIDUAL_AT_PICK]:.1f} um as it met it')
        text = (f'move {move.trajectory_id} ({move.profile}, {move.payload:g} kg'
                f'{", interrupted" if move.interrupted else ""}): peak force '
                f'{metrics.peak_force:.1f} N (predicted {move.predicted_peak_force:.1f}), peak '
                f'moment {metrics.peak_moment:.1f} N m (predicted '
                f'{move.predicted_peak_moment:.1f}){picked}')
        if move.missed:  # rclpy keeps one severity per call site
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)


def main(argv=None):
    support.run_node(MonitorNode, __doc__.strip().splitlines()[0], argv)


if __name__ == '__main__':
    main()
