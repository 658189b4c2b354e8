"""
planner_node: plan goals and pick-and-place cycles into JointTrajectory messages for the sim.

Plans each goal on /delta/goal from the latest joint state with the latched payload; one
status per goal on planner/status (``planned`` with the predictions, or ``refused:
<reason>``).  Each cycle request on /delta/cycle is planned when it comes, from where the
cycles queued before it end, and gets a ``queued`` status; its moves go out at once,
stamped to start when the moves before them end.  Each trajectory goes out first, then its
``planned`` status, which names it by its digest (``protocol.trajectory_digest``).  The
topic contract, the refusals and the one-move-at-a-time policy of goals are in
doc/interfaces.md.

A plan not in the caches is made in a worker thread, so that the executor stays free and a
stop ends the node mid-plan; the goals and requests that come meanwhile wait their turn.
The queue and the chain are :mod:`delta_balance.planning.planner_queue`'s.
"""

import functools
import math
import os
import sys
import time

from delta_balance import protocol
from delta_balance.analysis.shaking import frame_keys
from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import check_payload, load_robot, RobotDescriptionError
from delta_balance.model.kinematics import forward_kinematics
from delta_balance.nodes import parameters, support
from delta_balance.nodes.cycle_request import read_cycle_message
from delta_balance.planning.conveyor import check_belt_speed
from delta_balance.planning.move import plan_move
from delta_balance.planning.pick_place import CYCLE_ONLY_PROFILES, DWELL, PLANNER_PROFILES
from delta_balance.planning.planner import PROFILES
from delta_balance.planning.planner_queue import (CycleChain, MissedStart, NotReady,
                                                  plan_request, PlanningQueue, RecentPlans)
from delta_balance.protocol import Event, Key, Source
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState, MultiDOFJointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

REQUEST_CACHE_SIZE = 32  # pick and places planned before, whose plans are kept
# Planned goals kept with their trajectory and status keys: a cell repeats its moves, and a
# goal seen again (same start, goal, duration or budget, payload, profiles, rate) is not
# planned again.
PLAN_CACHE = 64
STOP_ACK_TIMEOUT = 0.5  # s for the answer to a request that a stop interrupted to be acked
PARAMETERS = (
    parameters.ROBOT_CONFIG,
    parameters.Spec('profile', 'com_bangbang', 'how goals and cycle requests are planned '
                    f'({", ".join(CYCLE_ONLY_PROFILES)}: cycle requests only)',
                    choices=PLANNER_PROFILES),
    parameters.Spec('baseline_profile', 'platform_quintic', 'the profile whose predicted peaks '
                    'go on each status, for comparison', choices=PROFILES),
    parameters.Spec('move_duration', 0.1264, 'duration of the move to each goal, s, when '
                    'max_shaking_force is 0', limits=(1e-3, 60.0)),
    parameters.Spec('max_shaking_force', 0.0, 'shaking-force budget, N: goals and cycles are '
                    'planned to the shortest duration whose peak shaking force stays within '
                    'it (0: none; goals then take move_duration, cycle requests are refused)',
                    limits=(0.0, 1e6)),
    parameters.Spec('dwell', DWELL, 'time the gripper takes to close at a pick and to open at '
                    'a place, s', limits=(0.0, 10.0)),
    parameters.Spec('sample_rate', 1000.0, 'trajectory points per second, Hz',
                    limits=(1.0, 1e5)),
    parameters.Spec('frame_id', protocol.BASE_FRAME, 'the frame goals must be given in (an '
                    'empty goal frame means this one)', check=parameters.check_not_empty),
    parameters.Spec('state_timeout', 1.0, 'a joint state received longer ago than this, s, is '
                    'stale: goals are refused until a current one comes', limits=(1e-3, 60.0)),
)


class PlannerNode(Node):
    """Goals in, trajectories and one status per goal out; the planning is the library's."""

    EXECUTABLE = 'planner_node'
    EVENTS_EXECUTOR = True  # a goal's answer is the suite's latency (bench/bench_nodes.py)

    def __init__(self, **node_options):
        super().__init__('planner_node', **node_options)
        self.robot = load_robot(parameters.declare(self, PARAMETERS)['robot_config'] or None)
        self._payload = 0.0
        self._joint_state = None
        self._joint_state_ns = None  # when it was received, system clock (as DDS stamps it)
        self._goal_count = 0
        self._plans = RecentPlans(PLAN_CACHE)
        self._requests = RecentPlans(REQUEST_CACHE_SIZE)
        # The worker hands a plan to the executor as a task (create_task is thread-safe).
        self._queue = PlanningQueue(lambda: self.executor.create_task(self._queue.planned))
        # By the sim's clock, which runs behind the wall clock on a loaded machine.
        self._chain = CycleChain(self.robot, self._sim_now_ns, time.monotonic)
        # A robot at rest comes back to the same joint positions: their platform position too.
        self._platform_at = functools.lru_cache(maxsize=PLAN_CACHE)(
            lambda alpha: tuple(forward_kinematics(self.robot, np.array(alpha))))
        # Kept for the monitor's recorder, should it match after they went out.
        self._trajectories = self.create_publisher(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                                   support.HISTORY)
        self._status = self.create_publisher(DiagnosticArray, protocol.PLANNER_STATUS,
                                             support.HISTORY)
        # Followed as it comes, and read when a goal or a request comes too: one that waits
        # beside the goal is taken first, whatever order the executor runs them in.
        self._payloads = self.create_subscription(Float64, protocol.PAYLOAD_MASS,
                                                  self._on_payload, support.LATCHED)
        self.create_subscription(PointStamped, protocol.GOAL,
                                 functools.partial(self._queue.in_turn, self._on_goal),
                                 support.RELIABLE)
        self.create_subscription(MultiDOFJointState, protocol.CYCLE,
                                 functools.partial(self._queue.in_turn, self._on_cycle),
                                 support.RELIABLE)
        self._object_schedule = self.create_publisher(JointTrajectory, protocol.OBJECT_SCHEDULE,
                                                      support.HISTORY)
        self._cycle_count = 0
        # The latest, read when a goal comes: a 1 kHz stream that no executor wakes for.
        self._state_reader = support.unspun_node(self, 'state_reader')
        self._joint_states = self._state_reader.create_subscription(
            JointState, protocol.JOINT_STATES, lambda _: None, support.LATEST)
        self._matched_counts = None  # (trajectory readers, joint-state writers) found matched
        # Followed as they come, so that a goal finds them read; and read when a goal or a
        # request comes too, since every answer of the sim received before it counts.
        self._sim_statuses = self.create_subscription(
            DiagnosticArray, protocol.SIM_STATUS, self._follow_sim, support.STREAM)
        budget = self._parameter('max_shaking_force')
        self.get_logger().info(
            f'{self.robot.name}: planning {self._parameter("profile")} moves '
            + (f'to a {budget:g} N budget' if budget > 0.0
               else f'of {self._parameter("move_duration")} s'))

    def _parameter(self, name):
        return self.get_parameter(name).value

    def destroy_node(self):
        """Answer the request that a stop interrupts as refused, transient, then stop."""
        planning = self._queue.stop()
        if planning is not None and self.context.ok():
            planning.refuse(NotReady('the planner stopped while it planned this'))
            self._status.wait_for_all_acked(Duration(seconds=STOP_ACK_TIMEOUT))
        self._state_reader.destroy_node()
        super().destroy_node()

    def _on_payload(self, message):
        try:
            check_payload(self.robot, message.data)
        except RobotDescriptionError as error:
            self.get_logger().error(f'payload refused, {self._payload:g} kg kept: {error}')
            self._publish_status(DiagnosticStatus.ERROR, f'refused payload: {error}',
                                 {Key.PAYLOAD: self._payload, 'refused_payload': message.data})
            return
        self._payload = message.data

    def _follow_sim(self, message):
        """Free the next goal when the sim answers the move sent: done, or rejected."""
        for status in message.status:
            values = protocol.status_values(status)
            aborted = self._chain.follow_sim(status.message, values.get(Key.TRAJECTORY_ID),
                                             values.get(Key.REASON, ''))
            if aborted is not None:
                self._abort_cycles(aborted)

    def _read_payload(self):
        for message, _ in support.take_all(self._payloads):
            self._on_payload(message)

    def _on_goal(self, message):
        self._read_payload()
        self._goal_count += 1
        profile, budget = self._parameter('profile'), self._parameter('max_shaking_force')
        duration = None if budget > 0.0 else self._parameter('move_duration')
        goal = [message.point.x, message.point.y, message.point.z]
        values = {'goal_id': self._goal_count, Key.PROFILE: profile, Key.DURATION: duration,
                  'max_shaking_force': budget or None, Key.PAYLOAD: self._payload, 'goal': goal}
        try:
            frame = self._parameter('frame_id')
            if message.header.frame_id not in ('', frame):
                raise DeltaBalanceError(f'goal frame {message.header.frame_id!r} is not {frame!r}')
            if profile in CYCLE_ONLY_PROFILES:
                raise DeltaBalanceError(f'profile {profile} plans cycle requests only (an arch '
                                        f'through the gate corridor); a goal is one straight '
                                        f'move: set profile to one of {", ".join(PROFILES)}')
            values['start'] = self._start()
            self._check_ready()
        except DeltaBalanceError as error:
            self._refuse_goal(values, error)
            return
        key = (values['start'], tuple(goal), duration, budget or None, self._payload, profile,
               self._parameter('baseline_profile'), self._parameter('sample_rate'))
        self._queue.plan_then(self._plans, self._plan, key,
                              functools.partial(self._publish_goal, values),
                              functools.partial(self._refuse_goal, values))

    def _refuse_goal(self, values, error):
        values['shortest_duration'] = getattr(error, 'shortest_duration', None)
        self._refuse(f'goal {values["goal_id"]}', error, values)

    def _publish_goal(self, values, plan):
        """Send the trajectory, then its status: nothing the trajectory needs waits on it."""
        duration, trajectory, planned = plan
        self._trajectories.publish(trajectory)
        self._chain.goal_sent(duration)
        values.update(planned)
        self._publish_status(DiagnosticStatus.OK, Event.PLANNED, values)

    def _refuse(self, what, error, values):
        """Log and publish the refusal of a request; a NotReady one is marked transient."""
        text = f'{what} refused: {error}'
        if isinstance(error, NotReady):  # a flood of these must not flood the log
            values[Key.TRANSIENT] = True
            self.get_logger().warning(text, throttle_duration_sec=1.0)
        else:
            self.get_logger().warning(text)
        self._publish_status(DiagnosticStatus.ERROR, f'{Event.REFUSED}: {error}', values)

    def _on_cycle(self, message):
        """Plan a pick and place from where the queued cycles end, and queue its moves."""
        self._read_payload()
        self._cycle_count += 1
        profile, budget = self._parameter('profile'), self._parameter('max_shaking_force')
        values = {Key.CYCLE_ID: self._cycle_count, Key.PROFILE: profile,
                  'max_shaking_force': budget, Key.PAYLOAD: self._payload}
        try:
            pick, place, lift, object_mass, velocity = read_cycle_message(
                message, self._parameter('frame_id'))
            values.update(pick=list(pick), place=list(place), lift=lift,
                          **{Key.OBJECT_MASS: object_mass})
            belt = None
            if velocity is not None:
                stamp_ns = support.stamp_nanoseconds(message.header.stamp)
                values[Key.BELT_VELOCITY] = velocity.tolist()
                check_belt_speed(self.robot, pick, velocity)
                if stamp_ns == 0:
                    raise DeltaBalanceError('a pick on a belt is where its object is at the '
                                            "request's header.stamp (the sim's time): give one")
                belt = (velocity, stamp_ns)
            if budget <= 0.0:
                raise DeltaBalanceError('cycles are planned to a shaking-force budget: set the '
                                        'parameter max_shaking_force (N) > 0')
            self._follow_cycles()
            start = self._chain.request_start(self._ready_start)
        except DeltaBalanceError as error:
            self._refuse_cycle(values, error)
            return
        self._plan_cycle(values, (start, pick, place, lift, object_mass, budget, profile,
                                  self._payload, self._parameter('dwell'),
                                  self._parameter('sample_rate'), belt))

    def _plan_cycle(self, values, arguments, from_rest=False):
        """Plan a request (request_key's ``arguments``) to start where the chain says."""
        start_ns, key = self._chain.request_key(*arguments, from_rest=from_rest)
        since = None if self._requests.get(key) is not None else time.monotonic()
        self._queue.plan_then(self._requests, functools.partial(plan_request, self.robot), key,
                              functools.partial(self._queue_cycle, values, start_ns, since,
                                                arguments),
                              functools.partial(self._refuse_cycle, values))

    def _refuse_cycle(self, values, error):
        self._refuse(f'cycle request {values[Key.CYCLE_ID]}', error, values)

    def _queue_cycle(self, values, planned_ns, since, arguments, request):
        """
        Queue a planned request's moves after those queued before, and say when.

        At ``planned_ns``, the start it was planned for, unless the planning did not keep up.
        A request planned in the worker from ``since`` (monotonic s; None: from the cache)
        tells the chain how long its profile takes to plan.  One that cannot start as
        planned is planned again, as MissedStart says: from rest, or on a belt from a later
        start.
        """
        if since is not None:
            self._chain.took(values[Key.PROFILE], time.monotonic() - since)
        self._follow_cycles()  # planning may have taken a while
        try:
            start_ns, frame_force_now = self._chain.queue(
                request, planned_ns, values['max_shaking_force'], self._payload,
                values[Key.PROFILE])
        except MissedStart as missed:
            self.get_logger().info(f'cycle request {values[Key.CYCLE_ID]} planned again'
                                   f'{", from rest" if missed.from_rest else ""}: {missed}')
            self._plan_cycle(values, arguments, from_rest=missed.from_rest)
            return
        values.update(**{Key.START_TIME: start_ns / support.NANOSECONDS,
                         Key.DURATION: request.duration, Key.MOVES: len(request.trajectories),
                         Key.ATTACH_TIME: start_ns / support.NANOSECONDS + request.attach_time,
                         Key.RELEASE_TIME: start_ns / support.NANOSECONDS + request.release_time,
                         Key.PREDICTED_PEAK_FORCE: request.peak_shaking_force,
                         Key.RIGID_BUDGET: request.budget,
                         Key.PREDICTED + Key.FRAME_FORCE: frame_force_now})
        residuals = [move.settling.residual for _, _, move in request.moves
                     if move.settling.residual is not None]
        if residuals:
            values[Key.PREDICTED + Key.FRAME_WORST_RESIDUAL_AMPLITUDE] = max(residuals)
        self._publish_status(DiagnosticStatus.OK, Event.QUEUED, values)
        self._publish_moves(request, start_ns, values)

    def _ready_start(self):
        """Where an idle robot starts a cycle: its current state, when no goal's move runs."""
        start = self._start()
        self._check_ready()
        return start

    def _publish_moves(self, request, start_ns, request_values):
        """Publish the request's moves, stamped, each followed by its status; and its object."""
        for name, start, plan, payload in request.trajectories:
            stamp_ns = start_ns + round(start * support.NANOSECONDS)
            # a belt's trajectory meets its object on the way: when, and the frame then
            pick_time = request.arrival_time - start if request.grip is not None else math.nan
            values = {Key.CYCLE_ID: request_values[Key.CYCLE_ID], Key.MOVE: name,
                      Key.PROFILE: plan.profile, Key.PAYLOAD: payload,
                      Key.DURATION: plan.duration, Key.START_TIME: stamp_ns / support.NANOSECONDS,
                      'start': plan.platform_positions[0].tolist(),
                      'goal': plan.platform_positions[-1].tolist(),
                      **predictions(self.robot, plan, pick_time)}
            if not math.isnan(pick_time):
                values[Key.PICK_TIME] = pick_time
            trajectory = trajectory_message(plan)
            trajectory.header.stamp = support.time_message(stamp_ns)
            self._trajectories.publish(trajectory)
            values[Key.TRAJECTORY_DIGEST] = protocol.trajectory_digest(trajectory)
            self._publish_status(DiagnosticStatus.OK, Event.PLANNED, values)
        # the gripper closes after the move to the pick and opens after the move to the place;
        # on a belt it closes on the object where the request has it then, moving with it
        closing = (request.attach_time, request.object_mass)
        if request.grip is not None:
            closing += (request.grip.platform_positions[0], request.grip.platform_velocities[0])
        self._object_schedule.publish(object_schedule_message(start_ns, (
            closing, (request.release_time, 0.0))))

    def _follow_cycles(self):
        """Forget cycles that have ended, or whose chain broke (the sim rejected a move)."""
        for message, _ in support.take_all(self._sim_statuses):
            self._follow_sim(message)
        self._chain.forget_ended()

    def _sim_now_ns(self):
        """
        Return the sim's time: the stamp of its latest joint state (this node's if it has none).

        A sim that runs behind the wall clock (a loaded machine) runs its queued moves after
        their planned end by the wall clock: by its own clock they end at their stamps.
        """
        self._read_joint_states()
        stamp = 0 if self._joint_state is None \
            else support.stamp_nanoseconds(self._joint_state.header.stamp)
        return stamp or self.get_clock().now().nanoseconds

    def _abort_cycles(self, reason):
        """Plan the next cycle request from the current state: the planned one is not reached."""
        self.get_logger().error(f'cycles aborted: {reason}')
        self._publish_status(DiagnosticStatus.ERROR, Event.ABORTED, {Key.REASON: reason})

    def _start(self):
        """Platform position of the latest joint state, if it is current (NotReady if not)."""
        self._read_joint_states()
        timeout = self._parameter('state_timeout')
        if self._joint_state is None:
            raise NotReady(f'no current joint state: none received yet on '
                           f'{self._joint_states.topic_name} (is the sim running?)')
        age = (time.time_ns() - self._joint_state_ns) / support.NANOSECONDS
        if age > timeout:
            raise NotReady(f'no current joint state: the latest came {age:.1f} s ago, more '
                           f'than state_timeout = {timeout:g} s (is the sim running?)')
        names = list(self._joint_state.name)
        missing = [name for name in self.robot.joint_names if name not in names]
        if missing:
            raise DeltaBalanceError(f'the latest joint state has no {missing[0]!r}')
        return self._platform_at(tuple(self._joint_state.position[names.index(name)]
                                       for name in self.robot.joint_names))

    def _read_joint_states(self):
        for message, info in support.take_all(self._joint_states):
            self._joint_state, self._joint_state_ns = message, info['received_timestamp']

    def _check_ready(self):
        """Refuse a goal whose trajectory would be lost, or would meet a move in flight."""
        self._follow_cycles()
        if not self._robot_matched():
            raise NotReady(f'no subscriber of {self._trajectories.topic_name} matched in the '
                           f'node that publishes {self._joint_states.topic_name} (is the sim '
                           f'running?): the trajectory would be lost')
        self._chain.check_idle()

    def _robot_matched(self):
        """
        Whether the trajectory writer has matched the reader of the robot it plans from.

        The robot is the node that publishes the joint states; any other reader (a recorder,
        a viewer) matched does not say that the robot's is.  Its reader counts once the graph
        lists it in that node and the writer has matched every reader the graph lists.  Asked
        of the graph only when the matched counts change: those are cheap, the graph is not.
        """
        counts = (self._trajectories.get_subscription_count(),
                  self._joint_states.get_publisher_count())
        if counts == self._matched_counts:
            return True
        robots = {(info.node_namespace, info.node_name) for info in
                  self.get_publishers_info_by_topic(self._joint_states.topic_name)}
        readers = self.get_subscriptions_info_by_topic(self._trajectories.topic_name)
        matched = counts[0] >= len(readers) and any(
            (info.node_namespace, info.node_name) in robots for info in readers)
        self._matched_counts = counts if matched else None
        return matched

    def _plan(self, start, goal, duration, budget, payload, profile, baseline_profile, rate):
        """
        Plan a move: its duration, its trajectory serialised, its status keys (or raise).

        The status keys are the duration, the trajectory's points and digest, the predictions
        and the baseline's (the same move in the same duration).
        """
        plan = plan_move(self.robot, start, goal, duration, payload, profile, rate,
                         max_shaking_force=budget)
        trajectory = trajectory_message(plan)
        return plan.duration, serialize_message(trajectory), dict(
            points=len(trajectory.points),
            **{Key.TRAJECTORY_DIGEST: protocol.trajectory_digest(trajectory)},
            **predictions(self.robot, plan),
            **self._baseline(start, goal, plan.duration, payload, baseline_profile, rate),
            **{Key.DURATION: plan.duration})

    def _baseline(self, start, goal, duration, payload, profile, rate):
        """Predictions of the same move with the baseline profile (its reason if refused)."""
        values = {Key.BASELINE + Key.PROFILE: profile}
        try:
            plan = plan_move(self.robot, start, goal, duration, payload, profile, rate)
        except DeltaBalanceError as error:
            return dict(values, **{Key.BASELINE + Key.REASON: str(error)})
        return dict(values, **{Key.BASELINE + key: value
                               for key, value in predictions(self.robot, plan).items()})

    def _publish_status(self, level, message, values):
        self._status.publish(support.status_array(
            self.get_clock().now().to_msg(), Source.PLANNER, level, message, values))


def predictions(robot, plan, pick_time=math.nan):
    """
    Return the status keys of a plan's predictions: peaks, and the frame's figures.

    A plan that meets a belt's object at ``pick_time`` (s) predicts the frame's residual then.
    """
    values = {Key.PREDICTED_PEAK_FORCE: plan.peak_shaking_force,
              Key.PREDICTED_PEAK_MOMENT: plan.peak_shaking_moment}
    if robot.frame is not None:
        values.update({Key.PREDICTED + key: value for key, value in
                       frame_keys(robot.frame, plan.t, plan.shaking_force, pick_time).items()})
    return values


def trajectory_message(plan):
    """
    Write a plan as joint_trajectory_controller takes a JointTrajectory.

    A zero ``header.stamp`` means start now.  The plan's sample at t = 0 is the state it
    starts from and is left out: with a first point after 0, the controller (and the sim)
    interpolates from the robot's actual state to it, where a first point at t = 0 would be
    commanded at once, a jump if the robot is not exactly there.  Times strictly increase;
    the last point is at rest (zero velocity, which the controller checks).
    """
    nanoseconds = np.round(plan.t[1:] * support.NANOSECONDS).astype(np.int64)
    return JointTrajectory(joint_names=list(plan.joint_names), points=[
        JointTrajectoryPoint(positions=positions, velocities=velocities,
                             accelerations=accelerations,
                             time_from_start=support.duration_message(int(ns)))
        for positions, velocities, accelerations, ns in zip(
            plan.joint_positions[1:].tolist(), plan.joint_velocities[1:].tolist(),
            plan.joint_accelerations[1:].tolist(), nanoseconds)])


def object_schedule_message(start_ns, changes):
    """
    Build the object schedule: kg held from each (s after ``start_ns``, kg) on.

    A change may add where the object is then (m) and its velocity (m/s), an object on a
    belt: the schedule then names protocol.OBJECT_POSITION_JOINTS too, zeros where not given.
    """
    moving = any(len(change) > 2 for change in changes)
    names = [protocol.OBJECT_JOINT] + (list(protocol.OBJECT_POSITION_JOINTS) if moving else [])
    points = []
    for seconds, mass, *belt in changes:
        position, velocity = belt if belt else (np.zeros(3), np.zeros(3))
        point = JointTrajectoryPoint(positions=[float(mass)], time_from_start=(
            support.duration_message(round(seconds * support.NANOSECONDS))))
        if moving:
            point.positions = [float(mass), *(float(value) for value in position)]
            point.velocities = [0.0, *(float(value) for value in velocity)]
        points.append(point)
    schedule = JointTrajectory(joint_names=names, points=points)
    schedule.header.stamp = support.time_message(start_ns)
    return schedule


def main(argv=None):
    support.run_node(PlannerNode, __doc__.strip().splitlines()[0], argv)
    # The node is destroyed and its context shut down.  A plan that a stop left in the
    # worker must not meet the interpreter's exit: HiGHS's threads abort the process when
    # its statics are destroyed under them, so the process ends here, its output flushed.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == '__main__':
    main()
