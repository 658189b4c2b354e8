"""
planner_node over DDS, in this process: trajectories, refusals, payload and parameters.

The planner and a test node that plays the cell and the sim share a private context and
executor.  Every bad input is sent over the topics and must be refused, publish no
trajectory, and leave the planner planning the next valid goal.  Every wait is on a
condition with a generous timeout, never a sleep.
"""

import math
import threading
import time

from delta_balance import plan_move
from delta_balance import protocol
from delta_balance.model.kinematics import forward_kinematics, inverse_kinematics
from delta_balance.model.mass_model import centre_of_mass, PointMasses
from delta_balance.nodes import planner_node, support
from delta_balance.nodes.cycle_request import cycle_message
from delta_balance.nodes.planner_node import PlannerNode
from delta_balance.planning.paper import PAPER_MOVE, summary
from delta_balance.planning.pick_place import (BUDGET, frame_force, FRAME_MARGIN, LIFT,
                                               OBJECT_MASS, pick_place_timeline,
                                               standard_cycle)
from delta_balance.planning.planner import LimitError
from delta_balance.planning.planner_queue import CYCLE_LEAD, plan_request
from delta_balance.protocol import Key
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from sensor_msgs.msg import JointState, MultiDOFJointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.integration

TIMEOUT = 60.0  # s for any one answer, on a loaded machine
OK_KEYS = {'goal_id', 'profile', 'duration', 'payload', 'start', 'goal', 'points',
           'trajectory_digest',
           'predicted_peak_force', 'predicted_peak_moment', 'baseline_profile',
           'baseline_predicted_peak_force', 'baseline_predicted_peak_moment'} | {
    f'{who}predicted_frame_{figure}' for who in ('', 'baseline_')
    for figure in ('residual_amplitude', 'worst_residual_amplitude', 'settling_time',
                   'mode_residual_amplitudes')}
FLOAT_EPSILON = np.finfo(np.float32).eps  # what joint_trajectory_controller calls zero
STATE_PERIOD = 0.02  # s between the joint states that the cell's sim publishes
# A real case of a reachable goal whose planned path is not, found by a random search with
# the library (the workspace within the joint stops is not convex near the top): both ends
# are 0.16 rad or more inside the stops, but the CoM plan's curved platform path drives
# joint_2 to -1.66 rad, past its stop at -1.5 rad, near the goal.
PATH_START, PATH_GOAL = (-0.02, -0.21, -0.53), (0.16, 0.01, -0.11)
NEAR_PATH_START = (-0.02, -0.21, -0.55)  # a valid move from there


class Cell(Node):
    """
    What a cell controller does with the planner, and what the sim answers.

    Goals, payload and parameters out; joint states (``state``, every STATE_PERIOD s) and
    the sim's ``accepted`` and ``done`` of each trajectory (unless ``answer`` is false).
    """

    def __init__(self, context, robot):
        super().__init__('cell', namespace='delta', context=context)
        self.robot = robot
        self.goals = self.create_publisher(PointStamped, protocol.GOAL, support.RELIABLE)
        self.payload = self.create_publisher(Float64, protocol.PAYLOAD_MASS,
                                             support.LATCHED)
        self.joint_states = self.create_publisher(JointState, protocol.JOINT_STATES,
                                                  support.SENSOR_DATA)
        self.sim_status = self.create_publisher(DiagnosticArray, protocol.SIM_STATUS,
                                                support.RELIABLE)
        self.cycles = self.create_publisher(MultiDOFJointState, protocol.CYCLE,
                                            support.RELIABLE)
        self.state = self.joint_state_at(robot.home)
        self.states_sent = 0
        self.create_timer(STATE_PERIOD, self._publish_state)
        self.answer = True
        self.trajectories, self.statuses = [], []
        self.trajectory_subscription = self.create_subscription(
            JointTrajectory, protocol.JOINT_TRAJECTORY, self._on_trajectory,
            support.RELIABLE)
        self.create_subscription(DiagnosticArray, protocol.PLANNER_STATUS,
                                 self.statuses.append, support.RELIABLE)
        self.set_client = self.create_client(SetParameters, 'planner_node/set_parameters')
        self.get_client = self.create_client(GetParameters, 'planner_node/get_parameters')
        self.spinner = SingleThreadedExecutor(context=context)
        self.spinner.add_node(self)
        self.events_executor = None

    def joint_state_at(self, platform_position):
        """Return the joint state at a platform position, joints in reverse order."""
        alpha = inverse_kinematics(self.robot, np.array(platform_position))
        return JointState(name=list(self.robot.joint_names[::-1]), position=alpha[::-1].tolist())

    def _publish_state(self):
        self.joint_states.publish(self.state)
        self.states_sent += 1

    def _on_trajectory(self, message):
        self.trajectories.append(message)
        if self.answer:
            self.answer_trajectory('accepted')
            self.answer_trajectory('done')

    def answer_trajectory(self, message):
        """
        Say on sim/status what the sim says of the latest trajectory; wait for the planner.

        Acknowledged, it is in the planner's queue before any later goal, and the planner
        takes the sim's statuses first.
        """
        self.sim_status.publish(DiagnosticArray(status=[DiagnosticStatus(
            message=message, values=[KeyValue(key='trajectory_id',
                                              value=str(len(self.trajectories)))])]))
        assert self.sim_status.wait_for_all_acked(Duration(seconds=TIMEOUT))

    def spin_until(self, condition, what):
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            if self.events_executor is None:
                self.spinner.spin_once(timeout_sec=0.05)
            else:
                self.spinner.spin_once(timeout_sec=0.005)
                self.events_executor.spin_once(timeout_sec=0.005)

    def start_planner(self, events=False, **parameters):
        """
        Start a planner in this executor, or (``events``) in an EventsExecutor of its own.

        The second is how planner_node runs (support.run_node); spin_until spins both, in
        this thread: an EventsExecutor spinning in another thread can hang a publish here.
        """
        planner = PlannerNode(context=self.context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
        if events:
            self.events_executor = EventsExecutor(context=self.context)
            self.events_executor.add_node(planner)
        else:
            self.spinner.add_node(planner)
        self.spin_until(lambda: self.goals.get_subscription_count() > 0
                        and self.cycles.get_subscription_count() > 0
                        and self.count_publishers(self.resolve_topic_name(
                            protocol.PLANNER_STATUS)) > 0
                        and self.count_publishers(self.resolve_topic_name(
                            protocol.JOINT_TRAJECTORY)) > 0
                        and self.set_client.service_is_ready(), 'the planner')
        self.spin_until(lambda: all(sub.get_publisher_count() > 0
                                    for sub in self.subscriptions), 'the planner topics')
        self.spin_until(lambda: self.joint_states.get_subscription_count() > 0
                        and self.sim_status.get_subscription_count() > 0,
                        'the planner to read the joint states and the sim status')
        sent = self.states_sent  # a few states after matching: the planner has one
        self.spin_until(lambda: self.states_sent > sent + 5, 'joint states')
        return planner

    def send_goal(self, point, frame_id=protocol.BASE_FRAME):
        """Publish a goal; return its status as a dict (with ``level`` and ``message``)."""
        seen = len(self.statuses)
        self.goals.publish(goal_message(point, frame_id))
        self.spin_until(lambda: len(self.statuses) > seen, f'the status of goal {point}')
        (status,) = self.statuses[seen].status
        if status.level == DiagnosticStatus.OK:  # its trajectory, answered unless told not to
            self.last_trajectory(sum(array.status[0].level == DiagnosticStatus.OK
                                     for array in self.statuses))
        return protocol.status_dict(status)

    def set_sim_clock(self, stamp_ns):
        """Stamp the sim's joint states at ``stamp_ns``; wait until the planner has one."""
        self.state.header.stamp = support.time_message(stamp_ns)
        sent = self.states_sent  # a few states after: the planner has one of them
        self.spin_until(lambda: self.states_sent > sent + 3, 'joint states at that time')

    def request_cycle(self, pick, place):
        """Publish a cycle request; return its answer's values, which must say queued."""
        seen = len(self.statuses)
        self.cycles.publish(cycle_message(pick, place, LIFT, OBJECT_MASS))
        return self.cycle_answer(seen)

    def cycle_answer(self, seen):
        """Return the values of the first cycle answer after ``seen`` statuses: queued."""
        def answer():  # after the planned moves' statuses of the request before, if any
            return next((status for array in self.statuses[seen:] for status in array.status
                         if status.message != 'planned'), None)
        self.spin_until(lambda: answer() is not None, 'the answer to the request')
        status = answer()
        assert status.message == 'queued', status.message
        return protocol.status_values(status)

    def send_payload(self, mass):
        """Publish a payload; wait until the planner has it."""
        self.payload.publish(Float64(data=float(mass)))
        self.spin_until(lambda: self.payload.get_subscription_count() > 0, 'the payload reader')
        assert self.payload.wait_for_all_acked(Duration(seconds=TIMEOUT))

    def last_trajectory(self, count):
        self.spin_until(lambda: len(self.trajectories) >= count, f'trajectory {count}')
        return self.trajectories[count - 1]

    def set_parameters(self, **values):
        future = self.set_client.call_async(SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]))
        self.spin_until(future.done, f'SetParameters {values}')
        return future.result().results

    def get_parameters(self, *names):
        future = self.get_client.call_async(GetParameters.Request(names=list(names)))
        self.spin_until(future.done, f'GetParameters {names}')
        return [parameter_value_to_python(value) for value in future.result().values]


@pytest.fixture
def cell(rclpy_context, robot):
    node = Cell(rclpy_context, robot)
    yield node
    if node.events_executor is not None:
        for planner in node.events_executor.get_nodes():
            planner.destroy_node()
        node.events_executor.shutdown()
    for other in node.spinner.get_nodes():
        other.destroy_node()
    node.spinner.shutdown()


def goal_message(point, frame_id=protocol.BASE_FRAME):
    goal = PointStamped()
    goal.header.frame_id = frame_id
    goal.point.x, goal.point.y, goal.point.z = (float(value) for value in point)
    return goal


def times_of(trajectory):
    return np.array([point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
                     for point in trajectory.points])


def test_a_goal_becomes_a_trajectory_as_joint_trajectory_controller_takes_it(cell, robot):
    cell.start_planner()
    status = cell.send_goal(PAPER_MOVE.goal)
    assert (status['level'], status['message']) == (DiagnosticStatus.OK, 'planned')
    assert set(status) - {'level', 'message'} == OK_KEYS
    trajectory = cell.last_trajectory(1)
    assert status['trajectory_digest'] == protocol.trajectory_digest(trajectory)
    assert trajectory.joint_names == list(robot.joint_names)
    assert (trajectory.header.stamp.sec, trajectory.header.stamp.nanosec) == (0, 0)  # now
    times = times_of(trajectory)
    assert times[0] > 0.0 and np.all(np.diff(times) > 0.0)
    assert times[-1] == pytest.approx(PAPER_MOVE.duration, abs=1e-9)
    for point in trajectory.points:
        assert len(point.positions) == len(point.velocities) == len(point.accelerations) == 3
    assert np.all(np.abs(trajectory.points[-1].velocities) <= FLOAT_EPSILON)
    assert list(trajectory.points[-1].velocities) == [0.0, 0.0, 0.0]
    end = forward_kinematics(robot, np.array(trajectory.points[-1].positions))
    np.testing.assert_allclose(end, PAPER_MOVE.goal, atol=1e-9)
    start = protocol.status_vector(status['start'])  # the joint state's, home to rounding
    np.testing.assert_allclose(start, robot.home, atol=1e-12)
    plan = plan_move(robot, start, PAPER_MOVE.goal, PAPER_MOVE.duration)
    np.testing.assert_array_equal([point.positions for point in trajectory.points],
                                  plan.joint_positions[1:])
    assert status['points'] == str(len(trajectory.points)) == str(len(plan.t) - 1)
    assert status['goal_id'] == '1' and status['profile'] == 'com_bangbang'
    assert float(status['predicted_peak_force']) == plan.peak_shaking_force
    baseline = plan_move(robot, start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                         profile='platform_quintic')
    assert float(status['baseline_predicted_peak_force']) == baseline.peak_shaking_force
    assert float(status['baseline_predicted_peak_moment']) == baseline.peak_shaking_moment
    for who, predicted in (('', summary(plan, robot)), ('baseline_', summary(baseline, robot))):
        assert float(status[f'{who}predicted_frame_worst_residual_amplitude']) == \
            predicted['frame_worst_residual_amplitude']
        residuals = status[f'{who}predicted_frame_mode_residual_amplitudes']
        assert protocol.status_vector(residuals) == pytest.approx(
            [mode['residual_amplitude'] for mode in predicted['frame']], rel=1e-15)


def test_a_goal_run_before_the_payload_waiting_beside_it_is_planned_with_that_payload(cell):
    """
    An executor may run a goal's callback before that of the payload that came first.

    The EventsExecutor runs what waits at its start in no fixed order (a restarted planner
    with a latched payload and a goal waiting): the goal reads the payload waiting first.
    """
    planner = cell.start_planner()
    cell.payload.publish(Float64(data=3.0))
    assert cell.payload.wait_for_all_acked(Duration(seconds=TIMEOUT))  # in its reader, untaken
    (on_goal,) = [subscription.callback for subscription in planner.subscriptions
                  if subscription.topic_name == planner.resolve_topic_name(protocol.GOAL)]
    seen = len(cell.statuses)
    on_goal(goal_message(PAPER_MOVE.goal))  # as an executor does, before the payload's callback
    cell.spin_until(lambda: len(cell.statuses) > seen, 'the status of the goal')
    status = protocol.status_dict(cell.statuses[seen].status[0])
    assert (status['message'], status['payload']) == ('planned', '3.0')


@pytest.mark.parametrize('events', [False, True], ids=['wait_set_executor', 'events_executor'])
def test_the_move_starts_from_the_latest_joint_state(cell, robot, events):
    """
    Under either executor: the events one runs every callback and has no guard conditions.

    The state is read on demand, and the plan comes from the worker (not from the cache).
    """
    cell.start_planner(events=events)
    start = np.array([0.1, -0.05, -0.95])
    cell.state = cell.joint_state_at(start)
    for _ in range(20):  # a state sent before the goal may come after it: send again
        status = cell.send_goal(PAPER_MOVE.goal)
        if not np.allclose(protocol.status_vector(status['start']), robot.home):
            break
    np.testing.assert_allclose(protocol.status_vector(status['start']), start, atol=1e-12)
    trajectory = cell.trajectories[-1]
    np.testing.assert_allclose(trajectory.points[0].positions,
                               inverse_kinematics(robot, start), atol=0.02)


def assert_refused_then_planned(cell, refused, why, valid_goal=PAPER_MOVE.goal):
    """Check a refusal saying ``why``, no trajectory for it, then a valid goal planned."""
    assert refused['level'] == DiagnosticStatus.ERROR
    assert refused['message'].startswith('refused: ') and why in refused['message']
    assert 'transient' not in refused  # the goal is wrong, not the moment
    planned = cell.send_goal(valid_goal)
    assert planned['level'] == DiagnosticStatus.OK, planned['message']
    assert int(planned['goal_id']) == int(refused['goal_id']) + 1
    cell.last_trajectory(1)
    assert len(cell.trajectories) == 1  # in order from one publisher: none came before
    return planned


@pytest.mark.parametrize('goal, frame_id, why', [
    (PAPER_MOVE.goal, 'world', "goal frame 'world' is not 'delta_base'"),
    ((0.1, math.nan, -1.0), protocol.BASE_FRAME, 'must be finite'),
    ((math.inf, 0.0, -1.0), protocol.BASE_FRAME, 'must be finite'),
    ((0.0, 0.0, -math.inf), '', 'must be finite'),
    ((0.0, 0.0, -3.0), protocol.BASE_FRAME, 'goal: platform position [0.0, 0.0, -3.0] m '
     'is out of reach'),
], ids=['wrong frame', 'NaN', '+inf', '-inf', 'outside the workspace'])
def test_a_bad_goal_is_refused_and_the_next_one_planned(cell, goal, frame_id, why):
    cell.start_planner()
    assert_refused_then_planned(cell, cell.send_goal(goal, frame_id), why)


def test_a_reachable_goal_whose_path_is_not_is_refused(cell, robot):
    for end in (PATH_START, PATH_GOAL, NEAR_PATH_START):  # all inside the joint stops
        alpha = inverse_kinematics(robot, np.array(end))
        assert np.all((robot.position_min < alpha) & (alpha < robot.position_max))
    with pytest.raises(LimitError, match='joints.position_min'):
        plan_move(robot, PATH_START, PATH_GOAL, PAPER_MOVE.duration)
    cell.state = cell.joint_state_at(PATH_START)
    cell.start_planner()
    refused = cell.send_goal(PATH_GOAL)
    planned = assert_refused_then_planned(
        cell, refused, 'joint_2 position -1.6', NEAR_PATH_START)
    assert 'breaks joints.position_min = -1.5' in refused['message']
    np.testing.assert_allclose(protocol.status_vector(planned['start']), PATH_START, atol=1e-12)


def test_a_move_duration_too_short_is_refused_with_the_shortest_that_passes(cell):
    cell.start_planner()
    assert cell.set_parameters(move_duration=0.05)[0].successful
    refused = cell.send_goal(PAPER_MOVE.goal)
    shortest = float(refused['shortest_duration'])
    assert 0.05 < shortest < PAPER_MOVE.duration
    assert cell.set_parameters(move_duration=shortest * 1.01)[0].successful
    planned = assert_refused_then_planned(
        cell, refused, f'the shortest duration that passes is {shortest:.4f} s')
    assert float(planned['duration']) == shortest * 1.01


def test_with_a_budget_each_goal_takes_its_shortest_duration_within_it(cell, robot):
    """move_duration is not used: the bang-bang CoM law at F has T = 2 sqrt(M |dS| / F)."""
    cell.start_planner(max_shaking_force=1200.0)
    planned = cell.send_goal(PAPER_MOVE.goal)
    assert planned['message'] == 'planned', planned
    start = np.array(protocol.status_vector(planned['start']))
    shift = moving_mass_times_shift(robot, 0.0, start, np.array(PAPER_MOVE.goal))
    assert float(planned['duration']) == pytest.approx(2.0 * math.sqrt(shift / 1200.0),
                                                       rel=1e-9)
    assert float(planned['predicted_peak_force']) == pytest.approx(1200.0, rel=1e-9)
    # the baseline is predicted for the same duration, for comparison
    assert float(planned['baseline_predicted_peak_force']) > 1200.0
    trajectory = cell.last_trajectory(1)
    assert times_of(trajectory)[-1] == pytest.approx(float(planned['duration']), abs=1e-9)


def moving_mass_times_shift(robot, payload, start, goal):
    """M |S_end - S_start|: the peak force of a bang-bang CoM move is 4 M |dS| / T^2."""
    masses = PointMasses.of(robot, payload)
    shift = centre_of_mass(robot, np.array(goal), masses) - centre_of_mass(
        robot, np.array(start), masses)
    return masses.total * np.linalg.norm(shift)


def test_the_latched_payload_is_planned_with(cell, robot):
    cell.payload.publish(Float64(data=4.0))  # before the planner exists: latched
    cell.start_planner()
    cell.spin_until(lambda: cell.payload.get_subscription_count() > 0, 'the payload reader')
    assert cell.payload.wait_for_all_acked(Duration(seconds=TIMEOUT))  # the late joiner has it
    loaded = cell.send_goal(PAPER_MOVE.goal)
    assert loaded['payload'] == '4.0'
    cell.send_payload(0.0)
    empty = cell.send_goal(PAPER_MOVE.goal)
    assert empty['payload'] == '0.0'
    ratio = moving_mass_times_shift(robot, 4.0, robot.home, PAPER_MOVE.goal) / \
        moving_mass_times_shift(robot, 0.0, robot.home, PAPER_MOVE.goal)
    assert 1.2 < ratio < 1.3
    measured = float(loaded['predicted_peak_force']) / float(empty['predicted_peak_force'])
    assert measured == pytest.approx(ratio, rel=1e-3)
    assert float(loaded['predicted_peak_force']) == plan_move(
        robot, protocol.status_vector(loaded['start']), PAPER_MOVE.goal, PAPER_MOVE.duration,
        4.0).peak_shaking_force


@pytest.mark.parametrize('mass', [-1.0, math.nan, math.inf, 12.0],
                         ids=['negative', 'NaN', 'inf', 'above payload_max'])
def test_a_bad_payload_is_refused_and_the_previous_one_kept(cell, robot, mass):
    cell.start_planner()
    cell.send_payload(4.0)
    assert cell.send_goal(PAPER_MOVE.goal)['payload'] == '4.0'  # taken, not just received
    seen = len(cell.statuses)
    cell.send_payload(mass)
    cell.spin_until(lambda: len(cell.statuses) > seen, 'the payload refusal')
    (refusal,) = cell.statuses[seen].status
    values = protocol.status_values(refusal)
    assert refusal.level == DiagnosticStatus.ERROR
    assert refusal.message.startswith(f'refused payload: payload {mass!r} kg is outside '
                                      f'[0, {robot.payload_max}] kg (masses.payload_max')
    assert values == {'payload': '4.0', 'refused_payload': repr(mass)}
    planned = cell.send_goal(PAPER_MOVE.start)
    assert planned['level'] == DiagnosticStatus.OK and planned['payload'] == '4.0'
    assert float(planned['predicted_peak_force']) == plan_move(
        robot, protocol.status_vector(planned['start']), PAPER_MOVE.start, PAPER_MOVE.duration,
        4.0).peak_shaking_force
    assert len(cell.trajectories) == 2


def test_one_move_at_a_time_the_next_goal_is_refused_busy_until_done(cell):
    cell.answer = False  # the sim says nothing of the first move for now
    cell.start_planner()
    assert cell.send_goal(PAPER_MOVE.goal)['level'] == DiagnosticStatus.OK
    cell.last_trajectory(1)
    busy = cell.send_goal(PAPER_MOVE.start)
    assert busy['level'] == DiagnosticStatus.ERROR and busy['transient'] == 'true'
    assert busy['message'].startswith('refused: busy')
    cell.answer_trajectory('accepted')
    assert cell.send_goal(PAPER_MOVE.start)['message'].startswith('refused: busy')
    cell.answer_trajectory('done')
    cell.spin_until(lambda: cell.send_goal(PAPER_MOVE.start)['level'] == DiagnosticStatus.OK,
                    'the goal after done to be planned')  # done may come after the goal
    cell.last_trajectory(2)
    assert len(cell.trajectories) == 2
    assert all(status.status[0].message.startswith('refused: busy')
               for status in cell.statuses[1:-1])


def test_a_goal_without_the_robots_trajectory_subscriber_is_refused_not_lost(cell):
    """The robot's reader, in the node of the joint states: a viewer's alone does not do."""
    cell.start_planner()
    cell.destroy_subscription(cell.trajectory_subscription)
    viewer = Node('viewer', namespace='delta', context=cell.context)
    viewer.create_subscription(JointTrajectory, protocol.JOINT_TRAJECTORY, lambda _: None,
                               support.RELIABLE)
    topic = cell.resolve_topic_name(protocol.JOINT_TRAJECTORY)
    cell.spin_until(lambda: [info.node_name for info in cell.get_subscriptions_info_by_topic(
        topic)] == ['viewer'], "the robot's subscriber to go, the viewer's to come")
    refused = cell.send_goal(PAPER_MOVE.goal)
    assert refused['level'] == DiagnosticStatus.ERROR and refused['transient'] == 'true'
    assert 'no subscriber of /delta/joint_trajectory' in refused['message']
    cell.trajectory_subscription = cell.create_subscription(
        JointTrajectory, protocol.JOINT_TRAJECTORY, cell._on_trajectory, support.RELIABLE)
    cell.spin_until(lambda: cell.send_goal(PAPER_MOVE.goal)['level'] == DiagnosticStatus.OK,
                    'a goal planned once the subscriber is back')
    assert all('no subscriber' in status.status[0].message for status in cell.statuses[:-1])
    cell.last_trajectory(1)
    assert len(cell.trajectories) == 1
    viewer.destroy_node()


def test_a_goal_with_a_cycle_only_profile_is_refused_and_the_next_one_planned(cell):
    cell.start_planner()
    assert cell.set_parameters(profile='com_arch')[0].successful
    refused = cell.send_goal(PAPER_MOVE.goal)
    assert refused['profile'] == 'com_arch'
    assert cell.set_parameters(profile='com_bangbang')[0].successful
    assert_refused_then_planned(cell, refused, 'profile com_arch plans cycle requests only')


def test_profile_and_duration_change_while_it_runs(cell, robot):
    cell.start_planner()
    results = cell.set_parameters(profile='platform_quintic', move_duration=0.2)
    assert [result.successful for result in results] == [True, True]
    status = cell.send_goal(PAPER_MOVE.goal)
    assert (status['profile'], status['duration']) == ('platform_quintic', '0.2')
    plan = plan_move(robot, protocol.status_vector(status['start']), PAPER_MOVE.goal, 0.2,
                     profile='platform_quintic')
    assert float(status['predicted_peak_force']) == plan.peak_shaking_force
    assert times_of(cell.last_trajectory(1))[-1] == pytest.approx(0.2, abs=1e-9)


def test_a_goal_sent_again_is_planned_alike_and_anew_once_a_setting_changed(cell, robot):
    cell.start_planner()
    first, again = cell.send_goal(PAPER_MOVE.goal), cell.send_goal(PAPER_MOVE.goal)
    assert (first.pop('goal_id'), again.pop('goal_id')) == ('1', '2')
    assert again == first and cell.last_trajectory(2) == cell.last_trajectory(1)
    results = cell.set_parameters(baseline_profile='com_quintic', sample_rate=500.0)
    assert [result.successful for result in results] == [True, True]
    changed = cell.send_goal(PAPER_MOVE.goal)
    baseline = plan_move(robot, protocol.status_vector(changed['start']), PAPER_MOVE.goal,
                         PAPER_MOVE.duration, profile='com_quintic', rate=500.0)
    assert changed['baseline_profile'] == 'com_quintic'
    assert float(changed['baseline_predicted_peak_force']) == baseline.peak_shaking_force
    assert changed['points'] == str(len(cell.last_trajectory(3).points)) == \
        str(len(baseline.t) - 1)


DEFAULTS = {'profile': 'com_bangbang', 'baseline_profile': 'platform_quintic',
            'move_duration': 0.1264, 'sample_rate': 1000.0, 'frame_id': 'delta_base',
            'state_timeout': 1.0, 'robot_config': ''}
WRONG_PARAMETERS = [  # name, value, what the refusal says
    ('profile', 'fastest', "profile 'fastest' is not one of com_bangbang, com_quintic"),
    ('profile', 1.0, 'Wrong parameter type'),
    ('baseline_profile', '', "baseline_profile '' is not one of"),
    ('baseline_profile', True, 'Wrong parameter type'),
    ('move_duration', -0.1, 'Parameter move_duration out of range'),
    ('move_duration', math.nan, 'Parameter move_duration out of range'),
    ('move_duration', 'fast', 'Wrong parameter type'),
    ('sample_rate', math.inf, 'Parameter sample_rate out of range'),
    ('sample_rate', 0.0, 'Parameter sample_rate out of range'),
    ('sample_rate', 1000, 'Wrong parameter type'),
    ('frame_id', '', "frame_id '': must not be empty"),
    ('frame_id', 2.0, 'Wrong parameter type'),
    ('state_timeout', 0.0, 'Parameter state_timeout out of range'),
    ('state_timeout', -math.inf, 'Parameter state_timeout out of range'),
    ('state_timeout', 'long', 'Wrong parameter type'),
    ('robot_config', '/elsewhere.yaml', 'read-only'),
]


def test_a_wrong_parameter_is_refused_with_its_reason_and_the_old_value_kept(cell):
    cell.start_planner()
    for name, value, why in WRONG_PARAMETERS:
        (result,) = cell.set_parameters(**{name: value})
        assert not result.successful and why in result.reason, (name, value, result.reason)
    assert dict(zip(DEFAULTS, cell.get_parameters(*DEFAULTS))) == DEFAULTS
    planned = cell.send_goal(PAPER_MOVE.goal)
    assert planned['level'] == DiagnosticStatus.OK
    assert (planned['profile'], planned['duration']) == ('com_bangbang', '0.1264')


def test_cycles_are_stamped_and_chained_by_the_sim_s_clock(cell, robot):
    """
    A sim 10 s behind the wall clock (a loaded machine): its joint states say its time.

    The first request starts 0.1 s after its planning by that clock, the next is chained to
    it; once the sim's clock has passed their end, the next one starts a new chain.
    """
    cell.start_planner(profile='com_bangbang', max_shaking_force=BUDGET)
    pick, place = standard_cycle(robot)

    def request():
        values = cell.request_cycle(pick, place)
        return float(values['start_time']), float(values['duration'])

    sim_time = time.time() - 10.0
    cell.set_sim_clock(round(sim_time * support.NANOSECONDS))
    first_start, first_duration = request()
    assert first_start == pytest.approx(sim_time + 0.1, abs=1e-6)  # CYCLE_LEAD after it
    second_start, second_duration = request()
    assert second_start == pytest.approx(first_start + first_duration, abs=1e-6)
    cell.set_sim_clock(round((second_start + second_duration + 0.01) * support.NANOSECONDS))
    third_start, _ = request()  # the queued moves have run
    assert third_start == pytest.approx(second_start + second_duration + 0.11, abs=1e-6)

    # Each move's status names its trajectory (the same cycle again, stamped anew: another)
    def statuses(message):
        return [protocol.status_values(status) for array in cell.statuses
                for status in array.status if status.message == message]
    moves = sum(int(values['moves']) for values in statuses('queued'))
    cell.spin_until(lambda: len(statuses('planned')) == len(cell.trajectories) == moves,
                    'every move and its status')
    digests = [values['trajectory_digest'] for values in statuses('planned')]
    assert digests == [protocol.trajectory_digest(trajectory)
                       for trajectory in cell.trajectories]
    assert len(set(digests)) == moves


def test_a_request_whose_plan_missed_its_ringing_is_planned_again_from_rest(cell, robot,
                                                                            monkeypatch):
    """
    The second request is planned on the ringing that the first leaves at its start.

    Its plan comes when the sim's clock has passed that start by enough for the ringing to
    push the frame over the budget: the planner plans it again from rest, and queues it to
    start once the frame is at rest.
    """
    keys, plans, starts = [], [], []
    entered, moved_on = threading.Event(), threading.Event()

    def plan_late(planned_robot, *key):
        keys.append(key)
        plans.append(plan_request(planned_robot, *key))
        if len(keys) == 2:  # the test moves the sim's clock on meanwhile
            entered.set()
            assert moved_on.wait(TIMEOUT)
        return plans[-1]

    monkeypatch.setattr(planner_node, 'plan_request', plan_late)
    planner = cell.start_planner(profile='com_shaped', max_shaking_force=BUDGET)
    chain, request_key = planner._chain, planner._chain.request_key

    def keep_start(*arguments, **options):
        starts.append(request_key(*arguments, **options))
        return starts[-1]

    monkeypatch.setattr(chain, 'request_key', keep_start)
    pick, place = standard_cycle(robot)
    cell.set_sim_clock(round((time.time() - 10.0) * support.NANOSECONDS))
    cell.request_cycle(pick, place)
    seen = len(cell.statuses)
    cell.cycles.publish(cycle_message(pick, place, LIFT, OBJECT_MASS))
    cell.spin_until(entered.is_set, 'the second request planned')
    planned_ns, (*_, ringing) = starts[1]
    assert ringing is not None

    def frame_force_from(start_ns):
        return frame_force(robot.frame, *pick_place_timeline(plans[1], 1),
                           chain.ringing_at(start_ns, BUDGET, 0.0))
    late_ns = next(planned_ns + delay for delay in range(0, 100_000_000, 1_000_000)
                   if frame_force_from(planned_ns + delay) > BUDGET * (1.0 + FRAME_MARGIN))
    rest_ns = chain.rest_ns(late_ns, BUDGET, 0.0)
    cell.set_sim_clock(late_ns - round(CYCLE_LEAD * support.NANOSECONDS))
    moved_on.set()
    values = cell.cycle_answer(seen)
    assert len(keys) == 3 and keys[2][-1] is None  # planned again, from rest
    assert float(values[Key.START_TIME]) == pytest.approx(rest_ns / support.NANOSECONDS,
                                                          abs=1e-6)
    assert float(values[Key.PREDICTED + Key.FRAME_FORCE]) == pytest.approx(plans[2].frame_force)
    assert plans[2].frame_force <= BUDGET * (1.0 + FRAME_MARGIN)
