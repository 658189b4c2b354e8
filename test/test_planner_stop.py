"""
planner_node as a process stops within STOP_BOUND of a SIGINT or SIGTERM, whatever it does.

Its states: idle, planning a new com_shaped pick and place, cycles queued, the sim gone
(never there: goals refused).  A sim played here publishes joint states and reads the
trajectories.  A request that a stop interrupts is answered, refused as transient.  The
number of signals is STOP_SIGNALS_VARIABLE (default STOP_SIGNALS), spread over the states
and alternating SIGINT and SIGTERM; each start of the planner costs about a second of CPU.
"""

import itertools
import os
import signal
import statistics
import subprocess
import time

from delta_balance import protocol
from delta_balance.demo.processes import executable
from delta_balance.model.description import config_directory
from delta_balance.model.kinematics import inverse_kinematics
from delta_balance.nodes import support
from delta_balance.nodes.cycle_request import cycle_message
from delta_balance.planning.pick_place import BUDGET, LIFT, OBJECT_MASS, standard_cycle
from delta_balance.protocol import Event, Key, TRUE
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import TIMEOUT
from sensor_msgs.msg import JointState, MultiDOFJointState
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.integration

STOP_BOUND = 2.0  # s from the signal to the exit
STOP_SIGNALS_VARIABLE = 'DELTA_BALANCE_STOP_SIGNALS'
STOP_SIGNALS = 20  # in the suite; the issue asked for 200, run with the variable
STATES = ('idle', 'planning', 'cycles queued', 'sim gone')
UNREACHABLE = (2.0, 0.0, -1.0)  # m: a goal refused at once once the planner has a state
STATE_PERIOD = 0.02  # s between the joint states of the sim played here
EXIT_TIMEOUT = 30.0  # s before a planner that did not stop is killed


class Cell:
    """The sim (unless gone) and a client of the planner, in this process."""

    def __init__(self, context, robot, sim):
        self.node = rclpy.create_node('cell', context=context)
        self.statuses = []
        self.node.create_subscription(DiagnosticArray, protocol.PLANNER_STATUS,
                                      self.statuses.append, support.HISTORY)
        self.goals = self.node.create_publisher(PointStamped, protocol.GOAL, support.RELIABLE)
        self.cycles = self.node.create_publisher(MultiDOFJointState, protocol.CYCLE,
                                                 support.RELIABLE)
        self.joint_states = None
        if sim:
            state = JointState(name=list(robot.joint_names),
                               position=inverse_kinematics(robot, robot.home).tolist())
            self.joint_states = self.node.create_publisher(JointState, protocol.JOINT_STATES,
                                                           support.STREAM)
            self.node.create_timer(STATE_PERIOD, lambda: self.joint_states.publish(state))
            self.node.create_subscription(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                          lambda _: None, support.RELIABLE)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, what, timeout=TIMEOUT):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.executor.spin_once(timeout_sec=0.02)

    def wait_for_planner(self):
        endpoints = [self.goals, self.cycles] + ([self.joint_states] if self.joint_states else [])
        self.spin_until(lambda: all(endpoint.get_subscription_count() for endpoint in endpoints)
                        and self.node.count_publishers(
                            self.node.resolve_topic_name(protocol.PLANNER_STATUS)) > 0
                        and all(subscription.get_publisher_count()
                                for subscription in self.node.subscriptions),
                        'the planner')

    def send_goal(self, point):
        """Send a goal; return its answer (message, values)."""
        goal = PointStamped()
        goal.header.frame_id = protocol.BASE_FRAME
        goal.point.x, goal.point.y, goal.point.z = point
        self.goals.publish(goal)
        return self.answer(len(self.statuses) + 1)

    def wait_for_a_state(self):
        """Wait until the planner has a joint state: a goal is refused for not being reachable."""
        while True:
            message, values = self.send_goal(UNREACHABLE)
            if values.get(Key.TRANSIENT) != TRUE:
                assert 'reach' in message, message
                return

    def answer(self, count):
        """Wait for the planner's ``count``-th status; return (message, values)."""
        self.spin_until(lambda: len(self.statuses) >= count, f'planner status {count}')
        (status,) = self.statuses[count - 1].status
        return status.message, protocol.status_values(status)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def start_planner(ros_env, profile):
    return subprocess.Popen(
        [executable('planner_node'), '--ros-args', '--params-file',
         str(config_directory() / 'planner_node.yaml'), '-p', f'profile:={profile}',
         '-p', f'max_shaking_force:={BUDGET}'],
        env=ros_env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)


def bring_to(state, cell, robot):
    """Bring the planner to ``state``; return the status count that a stop must answer."""
    cell.wait_for_planner()
    if state == 'idle':
        return None
    if state == 'sim gone':
        message, values = cell.send_goal(UNREACHABLE)
        assert message.startswith(Event.REFUSED) and values[Key.TRANSIENT] == TRUE, values
        return None
    cell.wait_for_a_state()
    cell.cycles.publish(cycle_message(*standard_cycle(robot), LIFT, OBJECT_MASS))
    assert cell.cycles.wait_for_all_acked(Duration(seconds=TIMEOUT))
    if state == 'cycles queued':
        message, values = cell.answer(len(cell.statuses) + 1)
        assert message == Event.QUEUED, values
        return None
    return len(cell.statuses) + 1  # planning: answered when planned, or when a stop ends it


def stop_times(ros_env, rclpy_context, robot, count):
    """
    Signal ``count`` planners over the states in turn.

    Returns {state: [exit s]} and how many requests the stops interrupted mid-plan.
    """
    times = {state: [] for state in STATES}
    interrupted = 0
    signals = itertools.cycle((signal.SIGINT, signal.SIGTERM))
    for index, signum in zip(range(count), signals):
        state = STATES[index % len(STATES)]
        cell = Cell(rclpy_context, robot, sim=state != 'sim gone')
        planner = start_planner(ros_env, 'com_bangbang' if state == 'cycles queued'
                                else 'com_shaped')
        try:
            answered = bring_to(state, cell, robot)
            signalled = time.monotonic()
            planner.send_signal(signum)
            try:
                planner.wait(EXIT_TIMEOUT)
            except subprocess.TimeoutExpired:
                planner.kill()
            times[state].append(time.monotonic() - signalled)
            assert planner.wait() == 0, planner.stderr.read()
            if answered is not None:  # made in time, or refused as the stop ended it
                message, values = cell.answer(answered)
                interrupted += message != Event.QUEUED
                assert message == Event.QUEUED or (
                    message.startswith(Event.REFUSED) and 'stopped' in message
                    and values[Key.TRANSIENT] == TRUE), (message, values)
        finally:
            if planner.poll() is None:
                planner.kill()
                planner.wait()
            planner.stderr.close()
            cell.close()
    return times, interrupted


def test_every_signal_ends_the_planner_within_the_bound(ros_env, rclpy_context, robot):
    count = int(os.environ.get(STOP_SIGNALS_VARIABLE, STOP_SIGNALS))
    times, interrupted = stop_times(ros_env, rclpy_context, robot, count)
    every = [seconds for state in STATES for seconds in times[state]]
    print(f'{len(every)} signals: exit median {statistics.median(every):.3f} s, max '
          f'{max(every):.3f} s; by state, median/max: '
          + ', '.join(f'{state} {statistics.median(times[state]):.3f}/{max(times[state]):.3f} s'
                      for state in STATES if times[state])
          + f'; {interrupted} requests stopped mid-plan, answered refused')
    assert max(every) <= STOP_BOUND, times
