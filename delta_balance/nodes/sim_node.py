"""
sim_node: the simulated Delta robot, stepped at ``rate`` Hz in its own physics thread.

Publishes joint_states and base_wrench every step (reliable, KEEP_LAST), the URDF it builds
on robot_description (latched), and executes each trajectory on joint_trajectory that it
accepts, with statuses on sim/status; a trajectory stamped at or after the end of the one
running is queued (:mod:`delta_balance.sim.trajectory_queue`).  It carries the latched
payload plus the object of the object schedule.  Trajectory semantics, timing and refusals are
in doc/interfaces.md.
"""

import bisect
import threading
import time

from delta_balance import protocol
from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import (check_payload, GRAVITY, load_robot,
                                             RobotDescriptionError)
from delta_balance.model.kinematics import inverse_kinematics
from delta_balance.model.mass_model import PointMasses
from delta_balance.nodes import parameters, support
from delta_balance.nodes.markers import marker_array
from delta_balance.planning.trajectory import make_trajectory, TrajectoryError
from delta_balance.protocol import Event, Key, Source, stamp_seconds
from delta_balance.sim import DeltaSim
from delta_balance.sim.scene import objects_part, planned_com_path, robot_scene
from delta_balance.sim.trajectory_queue import TrajectoryQueue, TrajectoryRejected
from delta_balance.sim.urdf import robot_urdf
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

# rclpy's and rclcpp's /clock subscriptions are best effort, depth 1.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
MARKER_PERIOD = 1.0 / 30.0  # s: a viewer's frame rate, not the physics rate


class PhysicsError(RuntimeError):
    """The physics thread stopped on an error: the node cannot go on."""


PARAMETERS = (
    parameters.ROBOT_CONFIG,
    parameters.Spec('rate', 1000.0, 'physics steps and published states per second, Hz',
                    read_only=True, limits=(1.0, 10000.0)),
    parameters.Spec('real_time', True, 'pace the physics to the wall clock (false: as fast as '
                    'possible, with /clock)', read_only=True),
    parameters.Spec('gui', False, 'open the PyBullet window', read_only=True),
    parameters.Spec('compliant_frame', False, "hang the robot from the frame section's modes "
                    'of the robot description (false: the pinned force plate)', read_only=True),
    parameters.Spec('start_tolerance', 0.05, 'largest gap, rad, between the first point of a '
                    'trajectory and the joints (a larger one is a jump and is refused)',
                    limits=(0.0, 1.0)),
    parameters.Spec('pick_tolerance', 0.002, 'largest distance, m, from the tool to an object '
                    'on a belt at which the gripper takes it as it closes (farther: missed, '
                    'the object stays on the belt)', limits=(0.0, 1.0)),
)


class SimNode(Node):
    """The simulated robot: physics thread, trajectory checks, state and status topics."""

    EXECUTABLE = 'sim_node'

    def __init__(self, **node_options):
        super().__init__('sim_node', **node_options)
        values = parameters.declare(self, PARAMETERS)
        self.robot = load_robot(values['robot_config'] or None)
        self.rate, self.real_time = values['rate'], values['real_time']
        if values['compliant_frame'] and self.robot.frame is None:
            raise InvalidParameterValueException(
                'compliant_frame', True, f'{self.robot.source} has no frame section')
        try:
            self._sim = DeltaSim(self.robot, rate=self.rate, gui=values['gui'],
                                 frame=self.robot.frame if values['compliant_frame'] else None)
        except DeltaBalanceError as error:  # a frame this rate cannot simulate, say
            raise InvalidParameterValueException('rate', self.rate, str(error)) from None

        self._description = self.create_publisher(String, protocol.ROBOT_DESCRIPTION,
                                                  support.LATCHED)
        self._description.publish(String(data=robot_urdf(self.robot)))
        self._joint_states = self.create_publisher(JointState, protocol.JOINT_STATES,
                                                   support.STREAM)
        self._wrench = self.create_publisher(WrenchStamped, protocol.BASE_WRENCH,
                                             support.STREAM)
        self._status = self.create_publisher(DiagnosticArray, protocol.SIM_STATUS,
                                             support.RELIABLE)
        self._clock_publisher = None if self.real_time else self.create_publisher(
            Clock, protocol.CLOCK, CLOCK_QOS)
        self._markers = self.create_publisher(MarkerArray, protocol.MARKERS, support.RELIABLE)
        # The payload first: an executor takes ready subscriptions in creation order, so a
        # payload that came with a trajectory is applied before the trajectory is checked.
        self.create_subscription(Float64, protocol.PAYLOAD_MASS, self._on_payload,
                                 support.LATCHED)
        self.create_subscription(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                 self._on_trajectory, support.RELIABLE)
        self.create_subscription(JointTrajectory, protocol.OBJECT_SCHEDULE,
                                 self._on_object_schedule, support.RELIABLE)

        self._lock = threading.Lock()
        self._queue = TrajectoryQueue(round(support.NANOSECONDS / self.rate))
        self._payload = 0.0  # kg, latched on payload_mass
        self._object_mass = 0.0  # kg, from the object schedule
        # (simulated ns, kg, None or the belt's object (position m, velocity m/s) then) of the
        # schedule, in time order
        self._object_changes = []
        # (simulated ns of its closing, its position m and velocity m/s then) of each belt's
        # object scheduled, not yet put in the world; the handles of those put, by closing
        self._arriving, self._belt_objects = [], {}
        self._held, self._left = None, []  # the object the gripper holds; those let go, missed
        self._payload_changed = False
        self._hold = inverse_kinematics(self.robot, self.robot.home)
        self._positions = self._hold
        self._velocities = np.zeros(3)  # rad/s, of the joints at the latest step
        self._picked = {}  # the errors of the belt's object just taken, for its status
        # (SimStep, stamp of its joint state ns, its belts' objects (N, 3) m) of the latest step
        self._latest = None
        self._com_path = None  # planned CoM path of the latest accepted trajectory
        self._base_ns = self.get_clock().now().nanoseconds
        self._steps = 0
        self._failure = None
        self._physics_failed = self.create_guard_condition(self._raise_failure)
        self._stop = threading.Event()
        self.context.on_shutdown(self._stop.set)
        self._thread = threading.Thread(target=self._run, name='physics', daemon=True)
        self._thread.start()
        self.create_timer(MARKER_PERIOD, self._publish_markers)
        self.get_logger().info(
            f'{self.robot.name} at {self.rate:g} Hz, '
            f'{"real time" if self.real_time else "as fast as possible, with /clock"}')

    def destroy_node(self):
        """Stop the physics thread before the publishers it uses go away."""
        self._stop.set()
        self._thread.join()
        self._sim.close()
        super().destroy_node()

    def now_ns(self):
        """Return the simulated time of the latest state, ns."""
        return self._base_ns + round(self._steps * support.NANOSECONDS / self.rate)

    def _on_payload(self, message):
        try:
            check_payload(self.robot, message.data)
        except RobotDescriptionError as error:
            self.get_logger().error(f'{protocol.PAYLOAD_MASS} ignored: {error}')
            return
        with self._lock:
            self._payload, self._payload_changed = message.data, True
        self.get_logger().info(f'payload {message.data:g} kg')

    def _on_object_schedule(self, message):
        """Take the object's mass changes (kg from a stamp on); refuse a bad schedule whole."""
        start_ns = support.stamp_nanoseconds(message.header.stamp)
        try:
            names = list(message.joint_names)
            belt = names == [protocol.OBJECT_JOINT, *protocol.OBJECT_POSITION_JOINTS]
            if names != [protocol.OBJECT_JOINT] and not belt:
                raise TrajectoryError(f'an object schedule has the joint name '
                                      f'{protocol.OBJECT_JOINT!r}, or it and '
                                      f'{list(protocol.OBJECT_POSITION_JOINTS)}, not {names}')
            changes = []
            for point in message.points:
                mass = point.positions[0] if len(point.positions) == len(names) else None
                check_payload(self.robot, mass)
                check_payload(self.robot, self._payload + mass)
                found = None
                if belt:
                    if len(point.velocities) != len(names) or not np.all(np.isfinite(
                            np.r_[point.positions, point.velocities])):
                        raise TrajectoryError(f'an object on a belt has {len(names)} finite '
                                              'positions and velocities a point')
                    found = (np.array(point.positions[1:]), np.array(point.velocities[1:]))
                changes.append((start_ns + support.stamp_nanoseconds(point.time_from_start), mass,
                                found))
        except (TrajectoryError, RobotDescriptionError) as error:
            self.get_logger().error(f'{protocol.OBJECT_SCHEDULE} refused: {error}')
            self._publish_status(DiagnosticStatus.ERROR, Event.REJECTED,
                                 reason=f'object schedule: {error}')
            return
        with self._lock:
            for change in changes:
                bisect.insort(self._object_changes, change, key=lambda change: change[0])
            self._arriving += [(change_ns, found) for change_ns, _, found in changes
                               if found is not None]

    def _on_trajectory(self, message):
        start_ns = support.stamp_nanoseconds(message.header.stamp)
        with self._lock:
            payload = self._payload + self._object_mass
        try:
            execution, queued = self._queue.accept(
                start_ns, self.now_ns(), self._positions, payload,
                lambda positions: make_trajectory(
                    self.robot, message.joint_names, *trajectory_arrays(message),
                    current_positions=positions,
                    start_tolerance=self.get_parameter('start_tolerance').value),
                protocol.trajectory_digest(message))
        except TrajectoryRejected as error:
            self.get_logger().warning(f'trajectory {error.trajectory_id} rejected: {error}')
            self._publish_status(DiagnosticStatus.ERROR, Event.REJECTED,
                                 trajectory_id=error.trajectory_id, reason=str(error))
            return
        self._publish_status(DiagnosticStatus.OK, Event.ACCEPTED, **self._move_values(execution),
                             queued=queued, **{Key.START_TIME: start_ns / support.NANOSECONDS})

    def _run(self):
        """
        Step at absolute due times; a late step runs at once (catch-up), never skipped.

        Not in real time, it steps back to back, letting the executor's thread in between.
        """
        period = 1.0 / self.rate
        first_due = time.perf_counter()
        try:
            while not self._stop.is_set():
                if not self.real_time:
                    self._step(late=False)
                    time.sleep(0.0)
                    continue
                lateness = time.perf_counter() - (first_due + self._steps * period)
                if lateness < 0.0:
                    self._stop.wait(-lateness)
                    continue
                self._step(late=lateness > period)
        except Exception as error:  # the node must not outlive its physics
            if self.context.ok():
                self._failure = error
                self._physics_failed.trigger()

    def _raise_failure(self):
        """Raise the physics thread's error in the executor's thread, out of spin."""
        raise PhysicsError('the physics thread failed') from self._failure

    def _step(self, late):
        """One physics step: payload, command, state topics, and the move's bookkeeping."""
        step_start_ns = self.now_ns()
        gripping, opening = None, False
        with self._lock:
            arriving, self._arriving = self._arriving, []
            while self._object_changes and self._object_changes[0][0] <= step_start_ns:
                change_ns, mass, found = self._object_changes.pop(0)
                if found is not None and mass > 0.0:  # taken or not once this step has run
                    gripping = change_ns, mass
                    continue
                opening |= mass == 0.0
                self._object_mass = mass
                self._payload_changed = True
            payload = self._payload + self._object_mass if self._payload_changed else None
            self._payload_changed = False
        for closing_ns, (position, velocity) in arriving:  # on its belt, where it is now
            self._belt_objects[closing_ns] = self._sim.objects.put(
                position + (step_start_ns - closing_ns) / support.NANOSECONDS * velocity,
                velocity)
        if opening and self._held is not None:
            self._let_go()
        if payload is not None:
            self._sim.set_payload(payload)
            self._publish_status(DiagnosticStatus.OK, Event.CARRYING, payload=payload,
                                 object_mass=self._object_mass, **self._picked)
            self._picked = {}
        command = (self._hold, np.zeros(3))
        step = self._queue.step(step_start_ns)
        if step is not None:
            (desired, following), _ = step.execution.trajectory.sample(
                [step.elapsed, step.elapsed + 1.0 / self.rate])
            command = (desired, (following - desired) * self.rate)
            self._track(step, desired, late)
        state = self._sim.step(*command)
        self._steps += 1
        self._positions, self._velocities = state.joint_positions, state.joint_velocities
        with self._lock:
            self._latest = (state, self.now_ns(), self._sim.objects.positions())
        if step is not None:
            step.execution.saturated |= bool(state.saturated.any())
        if gripping is not None:
            self._grip(*gripping, state.platform_position)
        self._publish_state(state, step_start_ns)

    def _grip(self, change_ns, mass, tool):
        """
        Close the gripper on a belt's object: take it if the tool is within pick_tolerance.

        Measured as the step that starts at the closing has run: the tool (the platform, at
        ``tool`` in the world) where the servo has taken it for that instant, and the
        object's body where the belt has.  The object rides from the next step on; one
        missed stays on its belt.
        """
        handle = self._belt_objects.pop(change_ns)
        position, velocity = self._sim.objects.state(handle)
        position_error = float(np.linalg.norm(tool - position))
        velocity_error = float(np.linalg.norm(self._sim.platform_velocity() - velocity))
        errors = {Key.PICK_POSITION_ERROR: position_error, Key.PICK_VELOCITY_ERROR: velocity_error}
        tolerance = self.get_parameter('pick_tolerance').value
        if position_error > tolerance:
            self.get_logger().warning(f'missed: the gripper closed {1e3 * position_error:.2f} mm '
                                      f'from its object (pick_tolerance {1e3 * tolerance:g} mm)')
            self._publish_status(DiagnosticStatus.WARN, Event.MISSED, **errors)
            self._left.append(handle)
            return
        self._sim.objects.take(handle)
        self._held = handle
        with self._lock:
            self._object_mass, self._payload_changed, self._picked = mass, True, errors

    def _let_go(self):
        """Open the gripper on its belt's object: it stays; those left before go."""
        for handle in self._left:
            self._sim.objects.remove(handle)
        self._sim.objects.let_go(self._held)
        self._left, self._held = [self._held], None

    def _track(self, step, desired, late):
        """Tracking error of the state just measured; executing and done statuses."""
        execution = step.execution
        execution.late_steps += late
        if step.first:
            execution.payload = self._sim.payload
            com_path = planned_com_path(self.robot, execution.trajectory,
                                        PointMasses.of(self.robot, execution.payload))
            with self._lock:
                self._com_path = com_path
            self._publish_status(DiagnosticStatus.OK, Event.EXECUTING,
                                 **self._move_values(execution))
        error = float(np.abs(desired - self._positions).max())
        execution.max_tracking_error = max(execution.max_tracking_error, error)
        if step.last:
            self._hold = execution.trajectory.final_positions
            self._publish_status(
                DiagnosticStatus.OK, Event.DONE, **self._move_values(execution),
                max_tracking_error=execution.max_tracking_error,
                saturated=execution.saturated, late_steps=execution.late_steps)
            self.get_logger().info(
                f'trajectory {execution.trajectory_id} done: max tracking error '
                f'{execution.max_tracking_error:.3g} rad, saturated {execution.saturated}, '
                f'{execution.late_steps} steps caught up late')

    def _move_values(self, execution):
        return {Key.TRAJECTORY_ID: execution.trajectory_id,
                Key.TRAJECTORY_DIGEST: execution.digest,
                Key.DURATION: execution.trajectory.duration, Key.PAYLOAD: execution.payload}

    def _publish_state(self, state, step_start_ns):
        """Joints at the end of the step; the wrench at its start (see :mod:`sim.run`)."""
        stamp = support.time_message(self.now_ns())
        joints = JointState(name=list(self.robot.joint_names),
                            position=state.joint_positions.tolist(),
                            velocity=state.joint_velocities.tolist(),
                            effort=state.joint_torques.tolist())
        joints.header.stamp = stamp
        wrench = WrenchStamped()
        wrench.header.stamp = support.time_message(step_start_ns)
        wrench.header.frame_id = protocol.BASE_FRAME
        force, moment = wrench.wrench.force, wrench.wrench.torque
        force.x, force.y, force.z = state.base_force.tolist()
        moment.x, moment.y, moment.z = state.base_moment.tolist()
        self._joint_states.publish(joints)
        self._wrench.publish(wrench)
        if self._clock_publisher is not None:
            self._clock_publisher.publish(Clock(clock=stamp))

    def _publish_markers(self):
        """
        Draw the robot at its latest state, its planned CoM path, the force, the objects.

        The objects are those of the belts.  Stamped as the joint state it draws; its arrow
        is the wrench of that step.
        """
        with self._lock:
            latest, com_path = self._latest, self._com_path
            payload = self._payload + self._object_mass
        if latest is None:
            return
        state, stamp_ns, objects = latest
        masses = PointMasses.of(self.robot, payload)
        parts = robot_scene(self.robot, state.joint_positions, masses, com_path,
                            state.base_force - masses.weight * GRAVITY) + [objects_part(objects)]
        self._markers.publish(marker_array(parts, support.time_message(stamp_ns)))

    def _publish_status(self, level, message, **values):
        self._status.publish(support.status_array(support.time_message(self.now_ns()),
                                                  Source.SIM, level, message, values))


def trajectory_arrays(message):
    """
    Return (times, positions, velocities, accelerations) of a JointTrajectory message.

    Velocities and accelerations are None when no point has any, as in
    joint_trajectory_controller; a point with a wrong number of values is refused here.
    """
    joints = len(message.joint_names)
    times = [stamp_seconds(point.time_from_start) for point in message.points]
    columns = []
    for field in ('positions', 'velocities', 'accelerations'):
        rows = [getattr(point, field) for point in message.points]
        if field != 'positions' and not any(len(row) for row in rows):
            columns.append(None)
            continue
        for index, row in enumerate(rows):
            if len(row) != joints:
                raise TrajectoryError(f'point {index} has {len(row)} {field} for '
                                      f'{joints} joint names')
        columns.append(np.array(rows, dtype=float).reshape(len(rows), joints))
    return (times, *columns)


def main(argv=None):
    support.run_node(SimNode, __doc__.strip().splitlines()[0], argv)
