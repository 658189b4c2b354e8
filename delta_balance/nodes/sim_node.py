"""
sim_node: the simulated Delta robot on its force plate, stepped at ``rate`` Hz.

Every physics step publishes /delta/joint_states and /delta/base_wrench (frame delta_base,
about O, the robot's weight included), and /clock when ``real_time`` is false.  The robot
holds its position when idle and executes each trajectory on /delta/joint_trajectory that
it accepts: a zero ``header.stamp`` starts it at the next step, a later one at that time
(an earlier one at the next step).  The simulated robot carries what /delta/payload_mass
says.  Moves are rest to rest, so a trajectory that arrives while another one is accepted
and not done is refused with the reason ``busy``: nothing is blended or queued.  Every
trajectory gets a ``trajectory_id`` and statuses on sim/status: ``accepted``, then
``executing`` and ``done``, or ``rejected`` with its ``reason``.  Its subscription is the
contract's RELIABLE, KEEP_LAST 10: of a flood faster than the sim answers, DDS keeps the
latest 10 waiting and drops the older unread ones, unanswered; nothing of a refused
trajectory is kept but the count, so a flood takes no more memory than that.

About 30 times a second (an executor timer, not the physics thread) /delta/markers draws the
robot at its latest joint positions (:mod:`delta_balance.sim.scene`): the planned CoM path
of the latest accepted trajectory and the measured shaking force, the base wrench less the
robot's weight, as an arrow at O.

The physics runs in its own thread, paced by ``time.perf_counter`` against absolute due
times: an rclpy timer held only about 900 Hz on 2 cores even without physics, and skips
the periods it misses.  A late step is caught up at once, so the simulated time does not
drift from the wall clock; the steps of a move that started more than one period late are
counted (``late_steps`` on done).  Stamps are the simulated time, the ROS time at start
plus steps / rate, so that a trajectory stamped with another node's clock means the same in
both modes.  As in :func:`delta_balance.sim.simulate`, at t_k the servo is given q(t_k) and
(q(t_k+1) - q(t_k)) * rate; a joint state is stamped with the end of its step, the wrench
with its start (a step's impulse is the acceleration centred on t_k).
"""

from dataclasses import dataclass
import threading
import time

from delta_balance.kinematics import inverse_kinematics
from delta_balance.mass_model import PointMasses
from delta_balance.nodes import interface
from delta_balance.nodes.markers import marker_array
from delta_balance.robot import check_payload, GRAVITY, load_robot, RobotDescriptionError
from delta_balance.sim import DeltaSim
from delta_balance.sim.scene import planned_com_path, robot_scene
from delta_balance.trajectory import (JointTrajectory as SampledTrajectory, make_trajectory,
                                      TrajectoryError)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

STATUS_NAME = 'delta_balance/sim'
# rclpy's and rclcpp's /clock subscriptions are best effort, depth 1.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
NANOSECONDS = 1_000_000_000
MARKER_PERIOD = 1.0 / 30.0  # s: a viewer's frame rate, not the physics rate


class PhysicsError(RuntimeError):
    """The physics thread stopped on an error: the node cannot go on."""


@dataclass
class Execution:
    """A trajectory accepted by the sim, and what was measured while it ran."""

    trajectory_id: int
    trajectory: SampledTrajectory
    start_ns: int  # simulated time, ns; None until the first step that sees it
    payload: float
    started: bool = False
    max_tracking_error: float = 0.0
    saturated: bool = False
    late_steps: int = 0


class SimNode(Node):
    """The simulated robot: physics thread, trajectory checks, state and status topics."""

    EXECUTABLE = 'sim_node'

    def __init__(self, *, context=None, namespace='delta', parameter_overrides=None):
        super().__init__('sim_node', namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides)
        self.add_on_set_parameters_callback(self._check_parameters)
        fixed = {'read_only': True}
        self.declare_parameter('robot_description', '', ParameterDescriptor(
            description="robot description YAML file ('' = the built-in paper robot)", **fixed))
        self.declare_parameter('rate', 1000.0, ParameterDescriptor(
            description='physics steps and published states per second, Hz',
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=10000.0)],
            **fixed))
        self.declare_parameter('real_time', True, ParameterDescriptor(
            description='pace the physics to the wall clock (false: as fast as possible, '
                        'with /clock)', **fixed))
        self.declare_parameter('gui', False, ParameterDescriptor(
            description='open the PyBullet window', **fixed))
        self.declare_parameter('start_tolerance', 0.05, ParameterDescriptor(
            description='largest gap, rad, between the first point of a trajectory and '
                        'the joints (a larger one is a jump and is refused)',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)]))
        self.robot = load_robot(self.get_parameter('robot_description').value)
        self.rate = self.get_parameter('rate').value
        self.real_time = self.get_parameter('real_time').value
        self._sim = DeltaSim(self.robot, rate=self.rate, gui=self.get_parameter('gui').value)

        self._joint_states = self.create_publisher(JointState, interface.JOINT_STATES,
                                                   interface.SENSOR_DATA)
        self._wrench = self.create_publisher(WrenchStamped, interface.BASE_WRENCH,
                                             interface.SENSOR_DATA)
        self._status = self.create_publisher(DiagnosticArray, interface.SIM_STATUS,
                                             interface.RELIABLE)
        self._clock_publisher = None if self.real_time else self.create_publisher(
            Clock, interface.CLOCK, CLOCK_QOS)
        self._markers = self.create_publisher(MarkerArray, interface.MARKERS,
                                              interface.RELIABLE)
        # The payload first: an executor takes ready subscriptions in creation order, so a
        # payload that came with a trajectory is applied before the trajectory is checked.
        self.create_subscription(Float64, interface.PAYLOAD_MASS, self._on_payload,
                                 interface.LATCHED)
        self.create_subscription(JointTrajectory, interface.JOINT_TRAJECTORY,
                                 self._on_trajectory, interface.RELIABLE)

        self._lock = threading.Lock()
        self._execution = None
        self._trajectory_count = 0
        self._payload = 0.0
        self._payload_changed = False
        self._hold = inverse_kinematics(self.robot, self.robot.home)
        self._positions = self._hold
        self._latest = None  # (SimStep, stamp of its joint state, ns) of the latest step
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
        return self._base_ns + round(self._steps * NANOSECONDS / self.rate)

    def _check_parameters(self, parameters):
        for parameter in parameters:
            if parameter.name == 'robot_description':
                try:
                    load_robot(parameter.value)
                except RobotDescriptionError as error:
                    return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _on_payload(self, message):
        try:
            check_payload(self.robot, message.data)
        except RobotDescriptionError as error:
            self.get_logger().error(f'{interface.PAYLOAD_MASS} ignored: {error}')
            return
        with self._lock:
            self._payload, self._payload_changed = message.data, True
        self.get_logger().info(f'payload {message.data:g} kg')

    def _on_trajectory(self, message):
        with self._lock:
            self._trajectory_count += 1
            trajectory_id = self._trajectory_count
            busy = self._execution is not None
            positions = self._positions
            payload = self._payload
        if busy:
            self._publish_status(DiagnosticStatus.ERROR, 'rejected',
                                 trajectory_id=trajectory_id, reason='busy')
            return
        try:
            trajectory = make_trajectory(
                self.robot, message.joint_names, *trajectory_arrays(message),
                current_positions=positions,
                start_tolerance=self.get_parameter('start_tolerance').value)
        except TrajectoryError as error:
            self._publish_status(DiagnosticStatus.ERROR, 'rejected',
                                 trajectory_id=trajectory_id, reason=str(error))
            return
        stamp = message.header.stamp
        start_ns = stamp.sec * NANOSECONDS + stamp.nanosec
        execution = Execution(trajectory_id, trajectory,
                              start_ns if start_ns > self.now_ns() else None, payload)
        com_path = planned_com_path(self.robot, trajectory, PointMasses.of(self.robot, payload))
        with self._lock:
            self._execution, self._com_path = execution, com_path
        self._publish_status(DiagnosticStatus.OK, 'accepted', **self._move_values(execution))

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
        with self._lock:
            execution = self._execution
            payload = self._payload if self._payload_changed else None
            self._payload_changed = False
        if payload is not None:
            self._sim.set_payload(payload)
        step_start_ns = self.now_ns()
        command = (self._hold, np.zeros(3))
        if execution is not None and execution.start_ns is None:
            execution.start_ns = step_start_ns
        if execution is not None and step_start_ns >= execution.start_ns:
            elapsed = (step_start_ns - execution.start_ns) / NANOSECONDS
            (desired, following), _ = execution.trajectory.sample(
                [elapsed, elapsed + 1.0 / self.rate])
            command = (desired, (following - desired) * self.rate)
            self._track(execution, desired, elapsed, late)
        state = self._sim.step(*command)
        self._steps += 1
        self._positions = state.joint_positions
        with self._lock:
            self._latest = (state, self.now_ns())
        if execution is not None and execution.started:
            execution.saturated |= bool(state.saturated.any())
        self._publish_state(state, step_start_ns)

    def _track(self, execution, desired, elapsed, late):
        """Tracking error of the state just measured; executing and done statuses."""
        execution.late_steps += late
        if not execution.started:
            execution.started = True
            self._publish_status(DiagnosticStatus.OK, 'executing', **self._move_values(execution))
        error = float(np.abs(desired - self._positions).max())
        execution.max_tracking_error = max(execution.max_tracking_error, error)
        if elapsed >= execution.trajectory.duration:
            self._hold = execution.trajectory.final_positions
            with self._lock:
                self._execution = None
            self._publish_status(
                DiagnosticStatus.OK, 'done', **self._move_values(execution),
                max_tracking_error=execution.max_tracking_error,
                saturated=execution.saturated, late_steps=execution.late_steps)
            self.get_logger().info(
                f'trajectory {execution.trajectory_id} done: max tracking error '
                f'{execution.max_tracking_error:.3g} rad, saturated {execution.saturated}, '
                f'{execution.late_steps} steps caught up late')

    def _move_values(self, execution):
        return {'trajectory_id': execution.trajectory_id,
                'duration': execution.trajectory.duration, 'payload': execution.payload}

    def _publish_state(self, state, step_start_ns):
        """Joints at the end of the step; the wrench at its start (see :mod:`sim.run`)."""
        stamp = interface.stamp_of(self.now_ns())
        joints = JointState(name=list(self.robot.joint_names),
                            position=state.joint_positions.tolist(),
                            velocity=state.joint_velocities.tolist(),
                            effort=state.joint_torques.tolist())
        joints.header.stamp = stamp
        wrench = WrenchStamped()
        wrench.header.stamp = interface.stamp_of(step_start_ns)
        wrench.header.frame_id = interface.BASE_FRAME
        force, moment = wrench.wrench.force, wrench.wrench.torque
        force.x, force.y, force.z = state.base_force.tolist()
        moment.x, moment.y, moment.z = state.base_moment.tolist()
        self._joint_states.publish(joints)
        self._wrench.publish(wrench)
        if self._clock_publisher is not None:
            self._clock_publisher.publish(Clock(clock=stamp))

    def _publish_markers(self):
        """
        Draw the robot at its latest state, the planned CoM path and the shaking force.

        Stamped as the joint state it draws; its arrow is the wrench of that step.
        """
        with self._lock:
            latest, payload, com_path = self._latest, self._payload, self._com_path
        if latest is None:
            return
        state, stamp_ns = latest
        masses = PointMasses.of(self.robot, payload)
        parts = robot_scene(self.robot, state.joint_positions, masses, com_path,
                            state.base_force - masses.weight * GRAVITY)
        self._markers.publish(marker_array(parts, interface.stamp_of(stamp_ns)))

    def _publish_status(self, level, message, **values):
        self._status.publish(interface.status_array(interface.stamp_of(self.now_ns()),
                                                    STATUS_NAME, level, message, values))


def trajectory_arrays(message):
    """
    Return (times, positions, velocities, accelerations) of a JointTrajectory message.

    Velocities and accelerations are None when no point has any, as in
    joint_trajectory_controller; a point with a wrong number of values is refused here.
    """
    joints = len(message.joint_names)
    times = [point.time_from_start.sec + point.time_from_start.nanosec / NANOSECONDS
             for point in message.points]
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
    interface.run_node(SimNode, __doc__.strip().splitlines()[0], argv)
