"""
Shared test helpers over DDS: the rig that plays the sim and the planner, message builders.

rclpy is imported here, so only the node tests load it.
"""

import math
import time

from builtin_interfaces.msg import Duration, Time
from delta_balance import protocol
from delta_balance.nodes import support
from delta_balance.nodes.cycle_request import cycle_message
from delta_balance.planning.pick_place import LIFT, OBJECT_MASS, standard_cycle
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, WrenchStamped
from helpers import START
import numpy as np
import pytest
from rclpy.duration import Duration as RclpyDuration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

TIMEOUT = 60.0  # s for any one answer, on a loaded machine
RATE = 1000.0  # Hz, samples published per second, as by the sim
CHUNK = 25  # samples between two calls of publish_samples' progress()
PREDICTED = {'predicted_peak_force': 1513.5, 'predicted_peak_moment': 1717.25}
NANOSECONDS = 1_000_000_000


def stamp_of(seconds):
    nanoseconds = round(seconds * 1e9)
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class Rig(Node):
    """The sim and the planner as the monitor sees them, and an ear for its metrics."""

    def __init__(self, context, robot):
        super().__init__('rig', namespace='delta', context=context)
        self.robot = robot
        self.wrench = self.create_publisher(WrenchStamped, protocol.BASE_WRENCH,
                                            support.SENSOR_DATA)
        self.joints = self.create_publisher(JointState, protocol.JOINT_STATES,
                                            support.SENSOR_DATA)
        self.sim_status = self.create_publisher(DiagnosticArray, protocol.SIM_STATUS,
                                                support.RELIABLE)
        self.planner_status = self.create_publisher(DiagnosticArray, protocol.PLANNER_STATUS,
                                                    support.HISTORY)  # as the planner
        self.goals = self.create_publisher(PointStamped, protocol.GOAL, support.RELIABLE)
        self.payload = self.create_publisher(Float64, protocol.PAYLOAD_MASS,
                                             support.LATCHED)
        self.metrics = []
        self.metrics_in = self.create_subscription(DiagnosticArray, protocol.MONITOR_METRICS,
                                                   self.metrics.append, support.RELIABLE)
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
            message.header.frame_id = protocol.BASE_FRAME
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
        publisher.publish(support.status_array(stamp_of(stamp), name, level, message, values))
        self.count(publisher)

    def play_move(self, plan, trajectory_id, wrench, joints, halfway=None, planned=()):
        """
        Play a move as the sim and the planner: accepted, executing, samples, done.

        The planner's status of its trajectory comes after the sim's ``accepted``, as it
        may, since the planner publishes it after the trajectory; ``planned`` adds values to
        it.  ``halfway`` (message, level, values) is a sim status halfway through the move's
        samples.
        """
        digest = f'{trajectory_id:016x}'  # its trajectory, as protocol.trajectory_digest names it
        self.publish_status(self.sim_status, START - 0.5, 'delta_balance/sim', 'accepted',
                            trajectory_id=trajectory_id, trajectory_digest=digest)
        self.publish_status(self.planner_status, START - 0.5, 'delta_balance/planner',
                            'planned', profile=plan.profile, payload=plan.payload,
                            trajectory_digest=digest, **PREDICTED, **dict(planned))
        # Acknowledged: the monitor has discovered this node's endpoints, the best-effort
        # streams' too, so that their samples are not lost to a reader still matching.
        for publisher in (self.sim_status, self.planner_status):
            assert publisher.wait_for_all_acked(RclpyDuration(seconds=TIMEOUT))
        rest = int(np.sum(wrench.stamp < START))
        self.publish_samples(wrench, joints, range(rest))
        self.publish_status(self.sim_status, START, 'delta_balance/sim', 'executing',
                            trajectory_id=trajectory_id, trajectory_digest=digest)
        middle = (rest + len(wrench.stamp)) // 2
        self.publish_samples(wrench, joints, range(rest, middle))
        if halfway is not None:
            message, level, values = halfway
            self.publish_status(self.sim_status, float(wrench.stamp[middle]),
                                'delta_balance/sim', message, level, **values)
        self.publish_samples(wrench, joints, range(middle, len(wrench.stamp)))
        self.publish_status(self.sim_status, START + plan.duration, 'delta_balance/sim',
                            'done', trajectory_id=trajectory_id, trajectory_digest=digest)


def metrics_of(array):
    (status,) = array.status
    return protocol.status_dict(status)


def trajectory_message(joint_names, times, positions, velocities=None, accelerations=None,
                       stamp_ns=0):
    """Build a JointTrajectory message, one point per time."""
    message = JointTrajectory(joint_names=list(joint_names))
    message.header.stamp = Time(sec=stamp_ns // NANOSECONDS, nanosec=stamp_ns % NANOSECONDS)
    for index, seconds in enumerate(times):
        nanoseconds = round(seconds * NANOSECONDS)
        point = JointTrajectoryPoint(
            positions=[float(value) for value in positions[index]],
            time_from_start=Duration(sec=nanoseconds // NANOSECONDS,
                                     nanosec=nanoseconds % NANOSECONDS))
        if velocities is not None:
            point.velocities = [float(value) for value in velocities[index]]
        if accelerations is not None:
            point.accelerations = [float(value) for value in accelerations[index]]
        message.points.append(point)
    return message


def hold_message(robot, positions, duration=0.05, stamp_ns=0):
    """Stay at ``positions`` for ``duration`` s: a valid trajectory from where the robot is."""
    return trajectory_message(robot.joint_names, [duration], [positions], stamp_ns=stamp_ns)


def plan_message(plan, stamp_ns=0):
    return trajectory_message(plan.joint_names, plan.t, plan.joint_positions,
                              plan.joint_velocities, plan.joint_accelerations, stamp_ns)


class Probe:
    """A test node on the sim's topics, and one executor for both."""

    def __init__(self, context, sim):
        self.sim = sim
        self.node = Node('probe', namespace='delta', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(sim)
        self.executor.add_node(self.node)
        self.statuses = []
        self.joint_state = None
        self.trajectories = self.node.create_publisher(
            JointTrajectory, protocol.JOINT_TRAJECTORY, support.RELIABLE)
        self.payload = self.node.create_publisher(Float64, protocol.PAYLOAD_MASS,
                                                  support.LATCHED)
        self.status_subscription = self.node.create_subscription(
            DiagnosticArray, protocol.SIM_STATUS, self._on_status, support.RELIABLE)
        self.node.create_subscription(JointState, protocol.JOINT_STATES,
                                      self._on_joint_state, QoSProfile(
                                          depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.spin_until(lambda: self.trajectories.get_subscription_count()
                        and self.status_subscription.get_publisher_count()
                        and self.joint_state is not None, 'the sim node to be connected')

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.sim.destroy_node()

    def spin_until(self, condition, what, timeout=TIMEOUT):
        """Spin until ``condition()`` is truthy and return it; fail naming ``what``."""
        clock = self.node.get_clock()
        deadline = clock.now().nanoseconds + timeout * NANOSECONDS
        while clock.now().nanoseconds < deadline:
            result = condition()
            if result:
                return result
            self.executor.spin_once(timeout_sec=0.05)
        pytest.fail(f'timed out after {timeout} s waiting for {what}')

    def record(self, message_type, topic):
        """
        Subscribe to a stream of the sim and return the list its messages go to.

        Best effort like the sim's publishers, but deep enough for catch-up bursts.  Only
        the tests that need a stream record it: every message costs the executor time.
        """
        messages = []
        self.node.create_subscription(message_type, topic, messages.append, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
        return messages

    def send(self, message):
        """Publish a trajectory; return the sim's answer, accepted or rejected."""
        known = max((status['trajectory_id'] for status in self.statuses), default=0)
        self.trajectories.publish(message)
        return self.spin_until(lambda: next(
            (status for status in self.statuses if status['trajectory_id'] > known), None),
            'the sim/status of a new trajectory')

    def status(self, trajectory_id, message):
        """Wait for the status ``message`` of ``trajectory_id``."""
        return self.spin_until(lambda: next(
            (status for status in self.statuses if status['trajectory_id'] == trajectory_id
             and status['message'] == message), None),
            f'sim/status {message} of trajectory {trajectory_id}')

    def _on_status(self, array):
        for status in array.status:
            values = protocol.status_dict(status)
            values.update(name=status.name,
                          trajectory_id=int(values.get('trajectory_id', -1)),
                          stamp=array.header.stamp.sec * NANOSECONDS
                          + array.header.stamp.nanosec)
            self.statuses.append(values)

    def _on_joint_state(self, message):
        self.joint_state = message


def bad_cycle_requests(robot):
    """Return (what is wrong, request, a word of its refusal) for each input refused."""
    pick, place = standard_cycle(robot)
    far = pick + np.array([2.0, 0.0, 0.0])
    edge = np.array([0.5, 0.0, -0.8])  # reachable, but not 0.3 m above it
    turned = cycle_message(pick, place, LIFT, OBJECT_MASS)
    turned.transforms[0].rotation.z, turned.transforms[0].rotation.w = math.sin(0.1), \
        math.cos(0.1)
    nan_place = cycle_message(pick, (place[0], math.nan, place[2]), LIFT, OBJECT_MASS)
    place_moving = cycle_message(pick, place, LIFT, OBJECT_MASS, belt_velocity=(0.0, 0.3, 0.0))
    place_moving.twist[1].linear.y = 0.3
    return [
        ('pick out of reach', cycle_message(far, place, LIFT, OBJECT_MASS), 'workspace'),
        ('place out of reach', cycle_message(pick, far, LIFT, OBJECT_MASS), 'workspace'),
        ('arch leaves the workspace', cycle_message(edge, -edge * [1, 1, -1], 0.3,
                                                    OBJECT_MASS), 'arch from'),
        ('lift 0', cycle_message(pick, place, 0.0, OBJECT_MASS), 'lift'),
        ('lift < 0', cycle_message(pick, place, -0.01, OBJECT_MASS), 'lift'),
        ('lift beyond reach', cycle_message(pick, place, 5.0, OBJECT_MASS), 'workspace'),
        ('NaN', nan_place, 'not finite'),
        ('inf lift', cycle_message(pick, place, math.inf, OBJECT_MASS), 'not finite'),
        ('negative mass', cycle_message(pick, place, LIFT, -1.0), 'object_mass'),
        ('mass above payload_max', cycle_message(pick, place, LIFT, robot.payload_max + 1.0),
         'object_mass'),
        ('another frame', cycle_message(pick, place, LIFT, OBJECT_MASS, frame_id='world'),
         'frame'),
        ('a turned tool', turned, 'cannot turn'),
        ('a vertical belt velocity', cycle_message(pick, place, LIFT, OBJECT_MASS,
                                                   belt_velocity=(0.3, 0.0, 0.01)),
         'not horizontal'),
        ('a belt velocity not finite', cycle_message(pick, place, LIFT, OBJECT_MASS,
                                                     belt_velocity=(math.nan, 0.0, 0.0)),
         'not finite'),
        ('a place on a belt', place_moving, 'a place on a belt'),
        ('a belt too fast to ride', cycle_message(pick, place, LIFT, OBJECT_MASS,
                                                  belt_velocity=(0.0, 20.0, 0.0)), 'too fast'),
    ]
