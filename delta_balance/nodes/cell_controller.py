"""
cell_controller: play the demo's scenario, or pick-and-place cycles, over the topics.

Waits until the planner, the sim and the monitor hear each other, then, as a PLC bridge
would, plays each move of :func:`delta_balance.demo.scenario.paper_scenario` (planner settings
through its parameter service, payload latched, goal), waiting for the planner's status,
the sim's ``accepted`` and ``done`` and the monitor's metrics of that trajectory, and prints
the table.  With ``--cycles N`` it asks instead for N pick and places between two points,
with ``--random-picks N`` for N, each with a new pick and place as a vision-fed cell asks,
two requests kept ahead of the one the sim runs, and prints the cycle time, the planner's
answer times, the gaps and the frame's figures; with ``--conveyor-speed V`` too, the N picks
come off a belt as a camera sees them, and it prints the picks per minute, the missed picks
and the pick errors.  Run it with ``ros2 run delta_balance cell_controller`` next to the
three nodes.
"""

import argparse
import sys
import time

from delta_balance import protocol
from delta_balance.cli import add_cycle_arguments, positive_int
from delta_balance.demo.scenario import (CellError, CycleReport, MoveResult, paper_scenario,
                                         progress_line, results_table)
from delta_balance.model.description import load_robot
from delta_balance.nodes import support
from delta_balance.nodes.cycle_request import cycle_message
from delta_balance.planning.conveyor import belt_objects, BELT_WIDTH, plan_conveyor_cycle
from delta_balance.planning.pick_place import PLANNER_PROFILES, random_requests, standard_cycle
from delta_balance.protocol import (Event, Key, stamp_seconds, status_dict, status_values,
                                    TRUE)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
import numpy as np
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState, MultiDOFJointState
from std_msgs.msg import Float64

PLANNER, SIM, MONITOR = 'planner_node', 'sim_node', 'monitor_node'
# Who must subscribe to what before the first goal: the nodes have started.
SUBSCRIBERS = ((PLANNER, protocol.GOAL), (PLANNER, protocol.PAYLOAD_MASS),
               (SIM, protocol.PAYLOAD_MASS), (SIM, protocol.JOINT_TRAJECTORY),
               (MONITOR, protocol.GOAL), (MONITOR, protocol.PAYLOAD_MASS),
               (MONITOR, protocol.BASE_WRENCH), (MONITOR, protocol.JOINT_STATES),
               (MONITOR, protocol.PLANNER_STATUS), (MONITOR, protocol.SIM_STATUS))
READY_TIMEOUT = 60.0  # s for the three nodes to start and discover each other
STEP_TIMEOUT = 20.0  # s for each answer during a move
HOMING_ANSWER_TIMEOUT = 2.0  # s for the sim's and the monitor's answers to a homing attempt
# s between two tries of a transiently refused goal or request: a few tries while the chain
# starts, not a flood that depth-10 readers (the monitor's bag) cannot keep up with.
RETRY_PERIOD = 0.05
# Cycle requests kept queued ahead of the one the sim runs, so that planning never waits:
# the next one is planned while these run (com_arch's plans need four: doc/cycles.md).
REQUESTS_AHEAD = 2
# A belt's objects come this much slower than the steady cycle on it at worst across the
# belt: a robot behind its objects meets them downstream, on longer arches, and falls
# further behind.
BELT_SPACING = 0.03
FIRST_LEAD = 5.0  # s more between a belt's first object seen and its reaching the pick
STREAM_LEAD = 1.0  # s more for the stream of objects after it
STAMP_TOLERANCE = 1e-6  # s: one instant in two stamps, each float seconds since the epoch


class Unheard(CellError):
    """A node did not hear of a move, or its answer did not come."""


class AllMissed(CellError):
    """Every object sent was refused ``missed``: each passed before the robot could reach it."""


class CellController(Node):
    """Goals, payload and planner settings out; planner, sim and monitor statuses in."""

    def __init__(self, *, context=None, watch=None):
        """``watch()``, called while waiting, may raise CellError (a node has died)."""
        super().__init__('cell_controller', context=context)
        self._watch = watch
        self._goal = self.create_publisher(PointStamped, protocol.GOAL, support.RELIABLE)
        self._cycle = self.create_publisher(MultiDOFJointState, protocol.CYCLE,
                                            support.RELIABLE)
        self._payload = self.create_publisher(Float64, protocol.PAYLOAD_MASS,
                                              support.LATCHED)
        self._planner_parameters = self.create_client(SetParameters,
                                                      f'{PLANNER}/set_parameters')
        self.statuses = {topic: [] for topic in (protocol.PLANNER_STATUS, protocol.SIM_STATUS,
                                                 protocol.MONITOR_METRICS)}
        self._subscriptions_in = [
            self.create_subscription(DiagnosticArray, topic, received.append,
                                     support.RELIABLE)
            for topic, received in self.statuses.items()]
        self._monitor_status = []
        self.create_subscription(DiagnosticArray, protocol.MONITOR_STATUS,
                                 self._monitor_status.append, support.LATCHED)
        self._joint_state = None
        self._joint_states = self.create_subscription(
            JointState, protocol.JOINT_STATES, self._on_joint_state, support.SENSOR_DATA)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        self._sent = {'payload': None, 'profile': None, 'move_duration': None,
                      'max_shaking_force': None}
        self._ready = False

    def destroy_node(self):
        self._executor.shutdown()
        super().destroy_node()

    def play(self, scenario, progress=None):
        """Play every move in turn; ``progress(index, count, result)`` after each one."""
        self.wait_until_ready()
        results = []
        for index, move in enumerate(scenario, start=1):
            results.append(self.play_move(move))
            if progress is not None:
                progress(index, len(scenario), results[-1])
        return results

    def wait_until_ready(self, timeout=READY_TIMEOUT):
        """
        Wait for the three nodes: subscriptions, publishers, parameter service, a state.

        This node's own publishers and subscriptions must have matched every endpoint it
        knows of; whether the nodes have matched each other it cannot see (see homing).
        """
        if self._ready:
            return
        for node, topic in SUBSCRIBERS:
            name = self.resolve_topic_name(topic)
            self.spin_until(lambda: any(
                info.node_name == node
                for info in self.get_subscriptions_info_by_topic(name)),
                f'{node} to subscribe to {name}', timeout)
        for publisher in (self._goal, self._payload, self._cycle):
            self.spin_until(lambda: publisher.get_subscription_count() >= self.count_subscribers(
                publisher.topic_name), f'{publisher.topic_name} to reach its subscribers',
                timeout)
        for subscription, node in zip(self._subscriptions_in, (PLANNER, SIM, MONITOR)):
            self.spin_until(lambda: 0 < self.count_publishers(subscription.topic_name)
                            <= subscription.get_publisher_count(),
                            f'{node} to publish {subscription.topic_name}', timeout)
        self.spin_until(self._planner_parameters.service_is_ready,
                        f'the parameter service of {PLANNER}', timeout)
        self.spin_until(lambda: self._joint_state is not None,
                        f'{protocol.JOINT_STATES} from {SIM}', timeout)
        self.spin_until(self._monitor_is_measuring, f'{MONITOR} to hear the sim', timeout)
        self.destroy_subscription(self._joint_states)  # one proves the sim steps; 1 kHz costs
        self._ready = True

    def play_move(self, move, timeout=STEP_TIMEOUT):
        """Play one move (a homing move until it is answered); return its MoveResult."""
        self._send_settings(move, timeout)
        if move.kind != 'home':
            return self._run(move, timeout, timeout)
        deadline = time.monotonic() + READY_TIMEOUT
        while True:
            try:
                return self._run(move, timeout, HOMING_ANSWER_TIMEOUT)
            except Unheard as error:
                if time.monotonic() > deadline:
                    raise
                self.get_logger().info(f'{error}; sending the homing goal again')
                self._pause(RETRY_PERIOD)

    def _send_settings(self, move, timeout):
        """Send the payload, then the planner's parameters, where they change."""
        self._send_payload(move.payload, timeout)
        self.set_planner_parameters(profile=move.profile, move_duration=move.duration,
                                    max_shaking_force=0.0)

    def _send_payload(self, payload, timeout):
        if self._sent['payload'] != payload:
            self._payload.publish(Float64(data=payload))
            # Acknowledged by the planner and the sim before the goal goes: each takes its
            # payload before anything that arrives after it.
            if not self._payload.wait_for_all_acked(Duration(seconds=timeout)):
                raise CellError(f'timed out after {timeout:g} s waiting for the payload '
                                f'{payload:g} kg to be acknowledged')
            self._sent['payload'] = payload

    def play_cycles(self, ends, lift, object_mass, profile, max_shaking_force, progress=None,
                    timeout=STEP_TIMEOUT, ahead=REQUESTS_AHEAD):
        """
        Ask for a pick and place between each (pick, place) of ``ends``; follow every move.

        The tool carries no payload of its own.  ``ahead`` requests are kept ahead of the
        sim: the next one goes out when the sim starts the earliest queued one;
        ``progress(index, count, queued)`` as each starts.  Returns the
        :class:`CycleReport` once every move is done and measured; a refused request, a
        rejected move or aborted cycles raise CellError.
        """
        requests = [cycle_message(pick, place, lift, object_mass) for pick, place in ends]
        return self._play_requests(requests, profile, max_shaking_force, progress, timeout,
                                   ahead)

    def play_belt_picks(self, count, speed, seed, lift, object_mass, profile,
                        max_shaking_force, progress=None, timeout=STEP_TIMEOUT,
                        ahead=REQUESTS_AHEAD, ends=None):
        """
        Ask for ``count`` picks off a belt along y at ``speed`` m/s, as a camera sees them.

        The belt runs through the pick of ``ends`` (default the standard cycle's) and each
        object goes to its place.  The objects come at the rate the robot sustains: the
        steady cycle (planning.conveyor.plan_conveyor_cycle by ``profile``) with its pick at
        the belt's middle and edges, the longest, BELT_SPACING more; anywhere across the
        belt (belt_objects).  The camera sees each ``ahead`` + 1 of those periods
        (and STREAM_LEAD s) before it reaches the pick, and each request goes out once its
        object is seen, stamped then (this node's clock, which the sim's keeps to in real
        time), ``ahead`` kept ahead as for :meth:`play_cycles`.  One object comes first on
        its own, seen FIRST_LEAD s earlier: the planner's first plan of a belt searches its
        gates, and warms its caches even when it ends too late for that object.
        A request refused ``missed`` is counted, not an error.  Returns the CycleReport of
        the ``count`` objects after that first one.
        """
        robot = load_robot()
        pick, place = standard_cycle(robot) if ends is None else ends
        velocity = np.array([0.0, float(speed), 0.0])
        across = np.array([BELT_WIDTH / 2.0, 0.0, 0.0])
        spacing = (1.0 + BELT_SPACING) * max(
            plan_conveyor_cycle(robot, pick + side * across, place, lift, object_mass,
                                max_shaking_force, velocity, row=profile).cycle_time
            for side in (-1.0, 0.0, 1.0))
        look = (ahead + 1) * spacing

        def play(count, seed, lead):
            objects = belt_objects(count, seed, pick, velocity, spacing, look + lead,
                                   first=self._now() + look + lead)
            requests = []
            for seen, position in objects:
                request = cycle_message(position, place, lift, object_mass,
                                        belt_velocity=velocity)
                request.header.stamp = support.time_message(round(seen * support.NANOSECONDS))
                requests.append(request)
            return self._play_requests(requests, profile, max_shaking_force, progress,
                                       timeout, ahead, [seen for seen, _ in objects])
        self.wait_until_ready()
        try:
            play(1, seed + 1, FIRST_LEAD)
        except AllMissed as error:
            self.get_logger().warning(f'the first object, sent to warm the planner up: {error}')
        return play(count, seed, STREAM_LEAD)

    def _play_requests(self, requests, profile, max_shaking_force, progress, timeout, ahead,
                       seen=None):
        """
        Send ``requests``, ``ahead`` kept ahead, each once this node's clock is at ``seen``.

        See :meth:`play_cycles`; with ``seen`` (the belt's objects, s) a ``missed`` refusal
        is counted in the report.
        """
        self.wait_until_ready()
        self._send_payload(0.0, timeout)
        self.set_planner_parameters(profile=profile, max_shaking_force=float(max_shaking_force))
        log = CycleLog(self.statuses)
        cycles = len(requests)
        belt = seen is not None

        def wait_to_see(index):
            if belt:
                self.spin_until(lambda: self._now() >= seen[index],
                                f'object {index + 1} to come into view',
                                max(0.0, seen[index] - self._now()) + timeout)

        def send(index):
            wait_to_see(index)
            sent_at.append(self._now())
            self._cycle.publish(requests[index])

        sent_at = []
        wait_to_see(0)
        sent_at.append(self._now())
        self.request_cycle(requests[0], log, timeout)
        sent_at[0] = log.sent
        for index in range(1, min(ahead, cycles)):
            send(index)
        sent, moves, queued, missed = min(ahead, cycles), 0, 0.0, []
        for index in range(cycles):
            answer = self.spin_until(lambda: log.read() and len(log.answers) > index
                                     and log.answers[index],
                                     f'the planner to answer cycle request {index + 1}', timeout)
            if belt and answer['message'].startswith(f'{Event.REFUSED}: {Event.MISSED}'):
                missed.append(answer['message'])
            elif answer['message'] != Event.QUEUED:
                raise CellError(f'cycle request {index + 1}: {answer["message"]}')
            else:
                first, moves = moves, moves + int(answer[Key.MOVES])
                self.spin_until(lambda: log.read() and len(log.executing) > first,
                                f'{SIM} to start cycle request {index + 1}', timeout + queued)
                queued = float(answer[Key.DURATION])
            if sent < cycles:
                send(sent)
                sent += 1
            if progress is not None:
                progress(index + 1, cycles, answer)
        answers = [answer for answer in log.answers if answer['message'] == Event.QUEUED]
        if not answers:  # any other refusal has raised
            raise AllMissed(f'every request was refused: {missed[-1]}')
        self.spin_until(lambda: log.read() and len(log.done) >= moves
                        and log.let_go(float(answers[-1][Key.RELEASE_TIME])),
                        f'{SIM} to finish the moves of the last cycle requests and let go',
                        timeout + queued)
        self.spin_until(lambda: log.read() and all(trajectory in log.metrics
                                                   for trajectory, _ in log.executing),
                        f'{MONITOR} metrics of every move', timeout)
        firsts = np.cumsum([0] + [int(answer[Key.MOVES]) for answer in answers[:-1]])
        return CycleReport(profile, tuple(answers),
                           tuple(log.executing[first][1] for first in firsts),
                           tuple(log.metrics[trajectory] for trajectory, _ in log.executing),
                           tuple(log.object_changes),
                           tuple(answered - asked for answered, asked, answer
                                 in zip(log.answer_stamps, sent_at, log.answers)
                                 if answer['message'] == Event.QUEUED), tuple(missed))

    def _run(self, move, timeout, answer_timeout):
        """Send the goal and follow it; ``answer_timeout`` for the sim's and monitor's."""
        seen = {topic: len(received) for topic, received in self.statuses.items()}
        goal = PointStamped()
        goal.header.frame_id = protocol.BASE_FRAME
        goal.header.stamp = self.get_clock().now().to_msg()
        goal.point.x, goal.point.y, goal.point.z = (float(value) for value in move.goal)
        self._goal.publish(goal)

        planned = self._next(protocol.PLANNER_STATUS, seen, lambda status: True,
                             f'the planner status of {move.label}', timeout)
        if planned['level'] != DiagnosticStatus.OK:
            # A transient refusal (no current state, no trajectory subscriber yet, busy) is
            # the chain not answering yet: the homing move is sent again.
            error = Unheard if planned.get(Key.TRANSIENT) == TRUE else CellError
            raise error(f'the planner refused {move.label}: {planned["message"]}')
        if planned[Key.PROFILE] != move.profile or float(planned[Key.PAYLOAD]) != move.payload:
            raise Unheard(f'{move.label} was planned as {planned["profile"]} with '
                          f'{planned["payload"]} kg')
        answer = self._next(protocol.SIM_STATUS, seen,
                            lambda status: status['message'] in (Event.ACCEPTED, Event.REJECTED),
                            f'{SIM} to accept {move.label}', answer_timeout)
        if answer['message'] != Event.ACCEPTED:
            raise CellError(f'{SIM} rejected {move.label}: {answer.get("reason")}')
        if float(answer[Key.PAYLOAD]) != move.payload:
            raise Unheard(f'{SIM} carries {answer["payload"]} kg for {move.label}')
        trajectory_id = answer[Key.TRAJECTORY_ID]
        done = self._next(protocol.SIM_STATUS, seen,
                          lambda status: status['message'] == Event.DONE
                          and status[Key.TRAJECTORY_ID] == trajectory_id,
                          f'{SIM} to finish trajectory {trajectory_id} ({move.label})',
                          timeout)
        metrics = self._next(protocol.MONITOR_METRICS, seen,
                             lambda status: status[Key.TRAJECTORY_ID] == trajectory_id,
                             f'{MONITOR} metrics of trajectory {trajectory_id} '
                             f'({move.label})', answer_timeout)
        if metrics[Key.PROFILE] != move.profile:
            raise Unheard(f'{MONITOR} measured trajectory {trajectory_id} without the '
                          f'planner status of {move.label}')
        return MoveResult.from_statuses(move, planned, done, metrics)

    def request_cycle(self, request, log, timeout=STEP_TIMEOUT):
        """
        Send a cycle request until the planner answers it other than transiently.

        A transient refusal (no joint state yet, say) is the chain not answering yet, as for
        the homing goal.  Returns the answer, the next of ``log.answers``.
        """
        deadline = time.monotonic() + READY_TIMEOUT
        answered = len(log.answers)
        while True:
            log.transient.clear()
            log.sent = self._now()
            self._cycle.publish(request)
            self.spin_until(lambda: log.read() and (len(log.answers) > answered
                                                    or log.transient),
                            'the planner to answer a cycle request', timeout)
            if len(log.answers) > answered:
                return log.answers[answered]
            if time.monotonic() > deadline:
                raise CellError(f'cycle request: {log.transient[-1]["message"]}')
            self._pause(RETRY_PERIOD)

    def set_planner_parameters(self, timeout=STEP_TIMEOUT, **values):
        """Set those of the planner's parameters that differ from what was last set."""
        changed = {name: value for name, value in values.items() if self._sent[name] != value}
        if not changed:
            return
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in changed.items()])
        future = self._planner_parameters.call_async(request)
        self.spin_until(future.done, f'{PLANNER} to set {changed}', timeout)
        for (name, value), result in zip(changed.items(), future.result().results):
            if not result.successful:
                raise CellError(f'{PLANNER} refused {name} = {value!r}: {result.reason}')
            self._sent[name] = value

    def _now(self):
        """Return this node's clock, s: the planner stamps its statuses by the same one."""
        return self.get_clock().now().nanoseconds / support.NANOSECONDS

    def _pause(self, seconds):
        """Spin for ``seconds``: what comes meanwhile is received."""
        resume = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= resume, 'the next try', 2 * seconds + 1.0)

    def spin_until(self, condition, what, timeout):
        """Spin until ``condition()`` is truthy and return it, or raise :class:`Unheard`."""
        clock = self.get_clock()
        deadline = clock.now() + Duration(seconds=timeout)
        while clock.now() < deadline:
            result = condition()
            if result:
                return result
            if self._watch is not None:
                self._watch()
            self._executor.spin_once(timeout_sec=0.02)
        raise Unheard(f'timed out after {timeout:g} s waiting for {what}')

    def _next(self, topic, seen, wanted, what, timeout):
        """Return the first status on ``topic`` since ``seen`` that is ``wanted``, as a dict."""
        def find():
            for array in self.statuses[topic][seen[topic]:]:
                for status in array.status:
                    values = status_dict(status)
                    if wanted(values):
                        return values
            return None
        return self.spin_until(find, what, timeout)

    def _monitor_is_measuring(self):
        """Tell whether the monitor's latest (latched) status says it hears the sim."""
        return bool(self._monitor_status) and status_values(
            self._monitor_status[-1].status[0]).get(Key.MEASURING) == TRUE

    def _on_joint_state(self, message):
        self._joint_state = message


class CycleLog:
    """
    The statuses of a run of cycles, read once each from the controller's lists.

    ``answers`` are the planner's answers to cycle requests (``answer_stamps`` their
    stamps, s), ``sent`` when the last request went out, ``executing`` (trajectory id,
    stamp s) and ``done`` the sim's moves, ``object_changes`` (stamp s, kg) its object,
    ``metrics`` the monitor's by trajectory id.  :meth:`read` raises CellError on a
    rejected move or aborted cycles.
    """

    def __init__(self, statuses):
        self._statuses = statuses
        self._read = {topic: len(received) for topic, received in statuses.items()}
        self.answers, self.executing, self.done, self.object_changes = [], [], [], []
        self.answer_stamps, self.sent = [], None
        self.transient = []  # transient refusals of cycle requests, not answers
        self.metrics = {}

    def let_go(self, release):
        """
        Return whether the sim has let go of the object at the planned ``release`` (s).

        It does at the first step at or after it, which can come a step after the move's done.
        """
        return any(mass == 0.0 and stamp >= release - STAMP_TOLERANCE
                   for stamp, mass in self.object_changes)

    def read(self):
        """Take in what came since the last call; return True."""
        for topic, received in self._statuses.items():
            for array in received[self._read[topic]:]:
                for status in array.status:
                    self._take(topic, status_dict(status), stamp_seconds(array.header.stamp))
            self._read[topic] = len(received)
        return True

    def _take(self, topic, values, stamp):
        message = values['message']
        if topic == protocol.PLANNER_STATUS and Key.CYCLE_ID in values \
                and message != Event.PLANNED:
            if values.get(Key.TRANSIENT) == TRUE:
                self.transient.append(values)
            else:
                self.answers.append(values)
                self.answer_stamps.append(stamp)
        elif topic == protocol.PLANNER_STATUS and message == Event.ABORTED:
            raise CellError(f'{PLANNER} aborted the cycles: {values[Key.REASON]}')
        elif topic == protocol.SIM_STATUS and message == Event.REJECTED:
            raise CellError(f'{SIM} rejected a move of the cycles: {values.get(Key.REASON)}')
        elif topic == protocol.SIM_STATUS and message == Event.EXECUTING:
            self.executing.append((values[Key.TRAJECTORY_ID], stamp))
        elif topic == protocol.SIM_STATUS and message == Event.DONE:
            self.done.append(values[Key.TRAJECTORY_ID])
        elif topic == protocol.SIM_STATUS and message == Event.CARRYING \
                and Key.OBJECT_MASS in values:
            self.object_changes.append((stamp, float(values[Key.OBJECT_MASS])))
        elif topic == protocol.MONITOR_METRICS:
            self.metrics[values[Key.TRAJECTORY_ID]] = values


def main(argv=None):
    """Play the paper's scenario, or ``--cycles``, against running nodes; print the table."""
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(
        prog='cell_controller', description=__doc__.strip().splitlines()[0],
        epilog='ROS arguments follow --ros-args, e.g. -r __ns:=/cell_a')
    runs = parser.add_mutually_exclusive_group()
    runs.add_argument('--cycles', type=positive_int, metavar='N',
                      help='run N pick and places instead of the paper scenario')
    runs.add_argument('--random-picks', type=positive_int, metavar='N',
                      help='run N pick and places, each pick and place drawn anew within '
                      '+-(40, 60, 15) mm of the standard ones (or of --pick and --place)')
    parser.add_argument('--seed', type=int, default=0,
                        help='the random generator seed of --random-picks (default 0)')
    parser.add_argument('--conveyor-speed', type=float, metavar='M/S',
                        help='with --random-picks: the picks off a belt along y through the '
                        'pick at this speed, each object anywhere across it (+-60 mm), as a '
                        'camera sees them at the rate the robot sustains (profile com_arch)')
    add_cycle_arguments(parser)
    parser.add_argument('--profile', default='com_shaped', choices=PLANNER_PROFILES,
                        help='how the planner plans the cycles (default com_shaped)')
    parser.add_argument('--ahead', type=positive_int, default=REQUESTS_AHEAD, metavar='N',
                        help='cycle requests kept queued ahead of the one the sim runs '
                        f'(default {REQUESTS_AHEAD}; com_arch: 4)')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    if args.conveyor_speed is not None and (args.random_picks is None
                                            or not args.conveyor_speed > 0.0):
        parser.error('--conveyor-speed takes a speed > 0 m/s and --random-picks N')
    rclpy.init(args=support.with_default_namespace(argv))
    controller = CellController()
    try:
        if args.cycles is not None or args.random_picks is not None:
            robot = load_robot()
            pick, place = standard_cycle(robot)
            pick = pick if args.pick is None else np.asarray(args.pick)
            place = place if args.place is None else np.asarray(args.place)

            def progress(index, count, _):
                print(f'cycle {index}/{count} started', flush=True)

            if args.conveyor_speed is not None:
                report = controller.play_belt_picks(
                    args.random_picks, args.conveyor_speed, args.seed, args.lift,
                    args.object_mass, args.profile, args.max_shaking_force, progress,
                    ahead=args.ahead, ends=(pick, place))
                print('\n'.join(report.lines() + report.belt_lines()))
                return 0
            ends = [(pick, place)] * args.cycles if args.random_picks is None else \
                random_requests(robot, args.random_picks, args.seed, (pick, place))
            report = controller.play_cycles(
                ends, args.lift, args.object_mass, args.profile, args.max_shaking_force,
                progress, ahead=args.ahead)
            print('\n'.join(report.lines()))
            return 0
        results = controller.play(paper_scenario(), progress=lambda *figures: print(
            progress_line(*figures), flush=True))
        print('\n'.join(results_table(results)))
        return 0
    except CellError as error:
        print(f'cell_controller: {error}', file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        controller.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
