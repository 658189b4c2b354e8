"""
planner_node as a process among others: the sim killed, the planner restarted, a flood.

planner_node and sim_node run from their executables with the parameter files of config/
(the sim in real time), as ``delta-balance demo`` starts them; a probe node in this process
plays the cell controller.  Until the planner has matched the sim and has a current joint
state it refuses goals ``transient``: the probe sends a goal again until it is planned, as
the cell controller's homing does.  Every wait is on a condition with a generous timeout.
"""

from pathlib import Path
import signal
import subprocess
import time

from delta_balance import load_robot, plan_move
from delta_balance import protocol
from delta_balance.demo.processes import executable, NodeProcesses
from delta_balance.model.kinematics import inverse_kinematics
from delta_balance.nodes import support
from delta_balance.nodes.support import with_default_namespace
from delta_balance.planning.paper import PAPER_MOVE
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.integration

TIMEOUT = 60.0  # s for any one condition on a loaded 2-core machine
RESTARTS = 4  # planner restarts, each after a move
STATE_TIMEOUT = 1.0  # s, the planner's state_timeout in config/planner_node.yaml
FLOOD = 1000  # goals
FLOOD_SECONDS = 1.0
AFTER_FLOOD = (0.1, -0.1, -0.95)  # m: a goal none of the flood's moves ends at
# The planner keeps nothing per goal but a count, and the plans of the last 64 distinct
# goals (a serialised trajectory and status keys, about 20 kB each; here two): a flood may
# grow its RSS only by what Python's and DDS's allocators keep from the burst.  Keeping
# each goal's plan (18 arrays of 128 x 3 floats, about 55 kB) or trajectory message would
# add 50 MB or more.
RSS_GROWTH_BOUND_KB = 8 * 1024


class Probe(Node):
    """The cell controller's side: goals and payload out; statuses, trajectories, states in."""

    def __init__(self, context):
        super().__init__('probe', namespace='delta', context=context)
        self.goals = self.create_publisher(PointStamped, protocol.GOAL, support.RELIABLE)
        self.payload = self.create_publisher(Float64, protocol.PAYLOAD_MASS,
                                             support.LATCHED)
        self.planner, self.sim, self.trajectories = [], [], []
        self.create_subscription(DiagnosticArray, protocol.PLANNER_STATUS, lambda message:
                                 self.planner.extend(map(protocol.status_dict, message.status)),
                                 support.RELIABLE)
        self.create_subscription(DiagnosticArray, protocol.SIM_STATUS, lambda message:
                                 self.sim.extend(map(protocol.status_dict, message.status)),
                                 support.RELIABLE)
        self.create_subscription(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                 self.trajectories.append, support.RELIABLE)
        self.last_state = None  # time.monotonic() of the latest joint state
        self.create_subscription(JointState, protocol.JOINT_STATES, self._on_state,
                                 support.SENSOR_DATA)
        self.spinner = SingleThreadedExecutor(context=context)
        self.spinner.add_node(self)

    def _on_state(self, message):
        self.last_state = time.monotonic()

    def spin_until(self, condition, what, timeout=TIMEOUT):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
            self.spinner.spin_once(timeout_sec=0.02)

    def publish_goal(self, point):
        goal = PointStamped()
        goal.header.frame_id = protocol.BASE_FRAME
        goal.point.x, goal.point.y, goal.point.z = (float(value) for value in point)
        self.goals.publish(goal)

    def send_goal(self, point):
        """
        Publish a goal and return the planner's status of it.

        Goals that waited while the planner planned are answered after it: their statuses
        may come first, and the one of this goal is the first that names it.
        """
        seen = len(self.planner)
        self.publish_goal(point)
        goal = ','.join(repr(float(value)) for value in point)

        def answer():
            return next((status for status in self.planner[seen:]
                         if status.get('goal') == goal), None)
        self.spin_until(answer, f'the status of goal {point}')
        return answer()

    def plan(self, point):
        """Send a goal until it is planned; only transient refusals may come before."""
        self.spin_until(lambda: self.goals.get_subscription_count() > 0, 'the planner')
        while True:
            status = self.send_goal(point)
            if status['level'] == DiagnosticStatus.OK:
                return status
            assert status.get('transient') == 'true', status['message']
            deadline = time.monotonic() + 0.1  # pace the retries a little
            self.spin_until(lambda: time.monotonic() > deadline, 'the next try')

    def finish(self, trajectory_count):
        """Wait for the sim's done of trajectory ``trajectory_count`` since this probe began."""
        try:
            self.spin_until(lambda: sum(status['message'] == 'done' for status in self.sim)
                            >= trajectory_count, f'the sim to finish move {trajectory_count}')
        except AssertionError as error:  # did the sim hear it, or reject it?
            raise AssertionError(f'{error}; the sim said {self.sim}') from None


@pytest.fixture
def cell(ros_env, tmp_path):
    """Start the planner and sim processes and the probe; logs go to tmp_path."""
    import rclpy

    nodes = NodeProcesses(ros_env, tmp_path)
    context = rclpy.Context()
    rclpy.init(context=context, args=with_default_namespace([]))
    probe = Probe(context)
    try:
        for name in ('sim_node', 'planner_node'):
            nodes.start(name)
        probe.spin_until(lambda: all(subscription.get_publisher_count() > 0
                                     for subscription in probe.subscriptions)
                         and probe.last_state is not None, 'the nodes to publish')
        yield nodes, probe
    finally:
        probe.spinner.shutdown()
        probe.destroy_node()
        context.try_shutdown()
        nodes.stop_all()


def test_after_a_sim_restart_the_planner_plans_from_the_new_state(cell):
    nodes, probe = cell
    assert probe.plan(PAPER_MOVE.goal)['level'] == DiagnosticStatus.OK
    probe.finish(1)
    nodes.processes['sim_node'].kill()  # SIGKILL: no goodbye to DDS
    nodes.processes.pop('sim_node').wait()
    probe.spin_until(lambda: time.monotonic() - probe.last_state > 3 * STATE_TIMEOUT,
                     'the joint states to stop')
    trajectories = len(probe.trajectories)
    stale = probe.send_goal(PAPER_MOVE.start)
    assert stale['level'] == DiagnosticStatus.ERROR and stale['transient'] == 'true'
    assert 'no current joint state' in stale['message']
    nodes.start('sim_node')  # the new sim starts at home
    planned = probe.plan(PAPER_MOVE.goal)
    start = protocol.status_vector(planned['start'])
    np.testing.assert_allclose(start, PAPER_MOVE.start, atol=1e-3)  # the servo's rest error
    assert np.linalg.norm(start - PAPER_MOVE.goal) > 0.3  # not where the old sim stopped
    probe.spin_until(lambda: len(probe.trajectories) > trajectories, 'the trajectory')
    assert len(probe.trajectories) == trajectories + 1  # none for the refused goals
    first = probe.trajectories[-1].points[0].positions  # 1 ms in: no jump for the new sim
    rest = inverse_kinematics(load_robot(), np.array(PAPER_MOVE.start))
    assert np.abs(np.array(first) - rest).max() < 0.05  # sim_node's start_tolerance


def test_a_restarted_planner_plans_with_the_latched_payload(cell):
    nodes, probe = cell
    robot = load_robot()
    probe.payload.publish(Float64(data=4.0))  # once
    # received by the planner and the sim before the goal goes (two topics: no order)
    probe.spin_until(lambda: probe.payload.get_subscription_count() == 2, 'both readers')
    assert probe.payload.wait_for_all_acked(Duration(seconds=TIMEOUT))
    first = probe.plan(PAPER_MOVE.goal)
    assert first['payload'] == '4.0'
    probe.finish(1)
    # rclpy's signal handler missed waking a planner's wait about once in 30 restarts (a
    # planner that never stopped): each restart here is another try of that race.
    for restart, goal in enumerate([PAPER_MOVE.start, PAPER_MOVE.goal] * (RESTARTS // 2)):
        planner = nodes.processes.pop('planner_node')
        planner.send_signal(signal.SIGTERM)
        assert planner.wait(TIMEOUT) == 0
        probe.spin_until(lambda: probe.goals.get_subscription_count() == 0,
                         'the planner to go')
        nodes.start('planner_node')
        probe.spin_until(lambda: probe.payload.get_subscription_count() == 2,
                         'the new planner')
        assert probe.payload.wait_for_all_acked(Duration(seconds=TIMEOUT))
        planned = probe.plan(goal)
        assert planned['payload'] == '4.0'
        assert float(planned['predicted_peak_force']) == plan_move(
            robot, protocol.status_vector(planned['start']), goal, PAPER_MOVE.duration,
            4.0).peak_shaking_force
        probe.finish(restart + 2)


def rss_kb(pid):
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    raise AssertionError(f'no VmRSS for {pid}')


def test_a_goal_flood_is_refused_busy_one_move_at_a_time(cell):
    nodes, probe = cell
    probe.plan(PAPER_MOVE.goal)
    probe.finish(1)
    probe.plan(PAPER_MOVE.start)  # a warm planner: both ways planned once
    probe.finish(2)
    pid = nodes.processes['planner_node'].pid
    before, seen, sim_seen = rss_kb(pid), len(probe.planner), len(probe.sim)
    started = time.monotonic()
    for index in range(FLOOD):
        probe.publish_goal(PAPER_MOVE.goal if index % 2 else PAPER_MOVE.start)
        due = started + (index + 1) * FLOOD_SECONDS / FLOOD
        while time.monotonic() < due:
            probe.spinner.spin_once(timeout_sec=0.0)
    flood_seconds = time.monotonic() - started
    after_goal = probe.plan(AFTER_FLOOD)  # the flood's statuses all come before it
    after = rss_kb(pid)
    assert nodes.processes['planner_node'].poll() is None
    flood = probe.planner[seen:probe.planner.index(after_goal)]
    planned = [status for status in flood if status['level'] == DiagnosticStatus.OK]
    busy = [status for status in flood if status['message'].startswith('refused: busy')]
    assert len(planned) + len(busy) == len(flood) and planned and busy
    # Of a flood of answers a KEEP_LAST 10 reader may miss some (DDS drops the oldest unread);
    # of trajectories, one per move, none: count those.
    # the last trajectory is the goal's after the flood, planned once the flood's were done
    after_joints = inverse_kinematics(load_robot(), np.array(AFTER_FLOOD))
    probe.spin_until(lambda: probe.trajectories and np.allclose(
        probe.trajectories[-1].points[-1].positions, after_joints, atol=1e-9),
        'the trajectory of the goal after the flood')
    moves = len(probe.trajectories) - 2  # the flood's and the one after it
    assert moves >= len(planned) + 1
    probe.finish(2 + moves)
    sim = probe.sim[sim_seen:]
    accepted = [status for status in sim if status['message'] == 'accepted']
    rejected = [status for status in sim if status['message'] == 'rejected']
    # One move at a time: every trajectory published is accepted, none meets the sim busy.
    assert len(accepted) == moves and not rejected
    print(f'flood of {FLOOD} goals in {flood_seconds:.2f} s: {len(flood)} answered, '
          f'{moves - 1} planned ({len(planned)} of their statuses seen), {len(busy)} busy; '
          f'planner RSS {before} -> {after} kB')
    assert after - before < RSS_GROWTH_BOUND_KB


@pytest.mark.parametrize('parameter, why', [
    ('profile:=fastest', "profile 'fastest' is not one of"),
    ('move_duration:=-1.0', 'Parameter move_duration out of range'),
    ('move_duration:=fast', 'move_duration'),
])
def test_a_bad_start_up_parameter_is_one_line_and_status_2(ros_env, parameter, why):
    result = subprocess.run([executable('planner_node'), '--ros-args', '-p', parameter],
                            env=ros_env, capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    assert result.stderr.splitlines()[-1].startswith('planner_node: error: ')
    assert why in result.stderr.splitlines()[-1]
