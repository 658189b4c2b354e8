"""
Benchmark: the node suite over DDS as the demo runs it, against a bare rclpy relay.

Starts planner_node, sim_node and monitor_node as processes (config/ parameter files, sim in
real time), homes the robot, then plays ``--goals`` moves of the paper's move out and back with
the balanced profile, then again with com_shaped, one at a time as the cell does.  Prints
the latency from a goal's stamp to the DDS receive time of its trajectory here, and when
the planner stamped its status, which it publishes after the trajectory.  The planner plans
the first move out and the first back (the profile and the baseline); the moves after them
start and end where those did, and come from its cache of plans, as a cell's repeated moves
do (the latencies of the first two are printed apart too).  From the bag the monitor wrote:
the wrench rate it received, how many physics steps it missed, the spacing of arrivals and
how far the sim lagged the wall clock.

In the same run, beside the same nodes, a bare rclpy relay (``--relay POINTS``, a process)
answers each PointStamped with a pre-built JointTrajectory of the planner's size, one goal
after each move of the suite, so that both see the same load: the suite's cached-goal p95
over the relay's is what the suite adds to DDS and rclpy (goal: ratio <= 1.3).  An absolute
time does not carry from one machine to the next; the ratio does.
"""

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import threading
import time

from delta_balance import plan_move, protocol
from delta_balance.analysis.bags import read_bag
from delta_balance.demo.processes import NodeProcesses, NODES, ros_environment
from delta_balance.demo.scenario import CellMove, paper_scenario
from delta_balance.model.description import load_robot
from delta_balance.nodes import support
from delta_balance.nodes.cell_controller import CellController
from delta_balance.nodes.support import with_default_namespace
from delta_balance.planning.paper import BALANCED, PAPER_MOVE, SHAPED
from geometry_msgs.msg import PointStamped
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

GOALS = 200  # a p95 of 50 is its third-worst sample: two runs of one code gave 1.1 and 1.6
NANOSECONDS = 1_000_000_000
# The relay's topics, absolute: the client here runs in a context remapped to /delta.
RELAY_GOAL = f'/relay/{protocol.GOAL}'
RELAY_TRAJECTORY = f'/relay/{protocol.JOINT_TRAJECTORY}'
RATIO_GOAL = 1.3
SAMPLE_RATE = 1000.0  # Hz, config/planner_node.yaml's: the trajectory's points


def percentiles(values, unit_scale=1.0):
    """Text of the median, p95 and max of ``values`` times ``unit_scale``."""
    values = np.asarray(values) * unit_scale
    return (f'median {np.median(values):.2f}, p95 {np.percentile(values, 95):.2f}, '
            f'max {values.max():.2f}')


def stamp_ns(stamp):
    return stamp.sec * NANOSECONDS + stamp.nanosec


def relay(points):
    """
    Answer each PointStamped with a pre-built JointTrajectory of ``points`` points.

    It stops on SIGINT or SIGTERM as the suite's nodes do (support.run_node): with rclpy's
    own handlers, a SIGTERM now and then left it spinning and the benchmark waiting.
    """
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('relay')
    trajectory = JointTrajectory(joint_names=['joint_1', 'joint_2', 'joint_3'], points=[
        JointTrajectoryPoint(positions=[0.0] * 3, velocities=[0.0] * 3,
                             accelerations=[0.0] * 3,
                             time_from_start=support.duration_message(index * 1_000_000))
        for index in range(1, points + 1)])
    publisher = node.create_publisher(JointTrajectory, RELAY_TRAJECTORY, support.HISTORY)
    node.create_subscription(PointStamped, RELAY_GOAL,
                             lambda _: publisher.publish(trajectory), support.RELIABLE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=support.SHUTDOWN_POLL)
    node.destroy_node()
    rclpy.try_shutdown()


class RelayClient:
    """Goals to the relay, one at a time, each after a move of the suite: the same load."""

    def __init__(self, context):
        self.node = rclpy.create_node('relay_client', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.sent, self.received = [], []
        self.goal = self.node.create_publisher(PointStamped, RELAY_GOAL, support.RELIABLE)
        self.trajectory = self.node.create_subscription(
            JointTrajectory, RELAY_TRAJECTORY,
            lambda _, info: self.received.append(info['received_timestamp']), support.RELIABLE)

    def send(self, *_):
        """Send a goal stamped now and wait for the relay's trajectory."""
        while not (self.goal.get_subscription_count() and self.trajectory.get_publisher_count()):
            self.executor.spin_once(timeout_sec=0.05)
        message = PointStamped()
        message.header.stamp = self.node.get_clock().now().to_msg()
        self.sent.append(stamp_ns(message.header.stamp))
        self.goal.publish(message)
        while len(self.received) < len(self.sent):
            self.executor.spin_once(timeout_sec=1.0)

    def latencies(self, count):
        """Return goal stamp -> trajectory receive time of the last ``count`` goals, ms."""
        return (np.array(self.received[-count:]) - np.array(self.sent[-count:])) * 1e-6

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def play(folder, profile, count):
    """
    Run the moves of ``profile`` against the node processes, then goals to the relay.

    Returns the stamps of the goals and of the planner's statuses, the receive times of the
    trajectories (ns, the last ``count`` of each), the move results, the wall time and the
    relay's latencies (ms).
    """
    goals, trajectories = [], []
    nodes = NodeProcesses(os.environ, folder)
    points = len(plan_move(load_robot(), PAPER_MOVE.start, PAPER_MOVE.goal,
                           PAPER_MOVE.duration, 0.0, profile, SAMPLE_RATE).t) - 1
    relay_process = subprocess.Popen([sys.executable, __file__, '--relay', str(points)],
                                     env=os.environ, stdin=subprocess.DEVNULL)
    try:
        for name in NODES:
            nodes.start(name, [f'bag_path:={folder / "bag"}'] if name == 'monitor_node'
                        else [])
        context = rclpy.Context()
        rclpy.init(context=context, args=with_default_namespace([]))
        controller = CellController(context=context, watch=nodes.check_running)
        relay_client = RelayClient(context)
        controller.create_subscription(
            PointStamped, protocol.GOAL, lambda goal: goals.append(stamp_ns(goal.header.stamp)),
            support.RELIABLE)
        controller.create_subscription(
            JointTrajectory, protocol.JOINT_TRAJECTORY,
            lambda _, info: trajectories.append(info['received_timestamp']), support.RELIABLE)
        moves = [CellMove(profile, 0.0, goal, PAPER_MOVE.duration, kind)
                 for _ in range(count // 2)
                 for goal, kind in ((PAPER_MOVE.goal, 'out'), (PAPER_MOVE.start, 'back'))]
        try:
            started = time.monotonic()
            results = controller.play(paper_scenario()[:1] + moves, progress=relay_client.send)
            wall = time.monotonic() - started
            planned = [stamp_ns(array.header.stamp)
                       for array in controller.statuses[protocol.PLANNER_STATUS]]
            relayed = relay_client.latencies(count)
        finally:
            relay_client.close()
            controller.destroy_node()
            context.try_shutdown()
        nodes.stop('monitor_node')
    finally:
        relay_process.terminate()
        relay_process.wait()
        nodes.stop_all()
    return (np.array(goals[-count:]), np.array(planned[-count:]),
            np.array(trajectories[-count:]), results, wall, relayed)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--relay', type=int, metavar='POINTS',
                        help='run as the bare relay, with trajectories of POINTS points')
    parser.add_argument('--goals', type=int, default=GOALS,
                        help=f'moves per profile, an even number, at least 4 (default {GOALS})')
    args = parser.parse_args()
    if args.goals < 4 or args.goals % 2:  # out and back; the first two are planned, not cached
        parser.error(f'--goals {args.goals}: an even number of at least 4 moves per profile')
    if args.relay is not None:
        relay(args.relay)
        return
    os.environ.update(ros_environment(os.environ))
    for profile in (BALANCED, SHAPED):
        with tempfile.TemporaryDirectory(prefix='bench_nodes_') as folder:
            folder = Path(folder)
            goals, planned, trajectories, results, wall, relayed = play(folder, profile,
                                                                        args.goals)
            contents = read_bag(folder / 'bag', load_robot().joint_names)
        report(profile, goals, planned, trajectories, results, wall, contents, relayed)


def report(profile, goals, planned, trajectories, results, wall, contents, relayed):
    """Print the latency figures of one run, the relay's, and what the monitor recorded."""
    print(f'{profile}: {len(results)} moves (homing included) in {wall:.1f} s, '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} cores')
    latencies = (trajectories - goals) * 1e-6
    print(f'goal -> trajectory over DDS, {len(goals)} goals, ms: {percentiles(latencies)}')
    cached, bare = np.percentile(latencies[2:], 95), np.percentile(relayed, 95)
    print(f'  the {len(latencies) - 2} cached goals, ms: {percentiles(latencies[2:])}; the bare '
          f'relay, {len(relayed)} goals, ms: {percentiles(relayed)}')
    print(f'  cached-goal p95 / relay p95 = {cached:.2f} / {bare:.2f} = {cached / bare:.2f} '
          f'(goal: <= {RATIO_GOAL}); medians: '
          f'{np.median(latencies[2:]) / np.median(relayed):.2f}')
    print(f'  the planner status, built after the trajectory went out: goal -> status stamped, '
          f'ms: {percentiles(planned - goals, 1e-6)}; trajectory received here -> status '
          f'stamped, ms: {percentiles((planned - trajectories)[2:], 1e-6)}')
    print(f'  goal -> trajectory of the first out and back (planned, not from the cache), ms: '
          f'{", ".join(f"{latency:.2f}" for latency in latencies[:2])}')
    wrench = contents.wrench
    received, stamps = wrench.receive_time, wrench.stamp
    steps = round((stamps.max() - stamps.min()) * 1000.0) + 1  # sim_node.yaml: 1000 Hz
    print(f'wrench received by the monitor: {len(received)} in {np.ptp(received):.2f} s of '
          f'wall time = {(len(received) - 1) / np.ptp(received):.1f} Hz; '
          f'{steps - len(np.unique(stamps))} of {steps} physics steps missing')
    print(f'  arrival spacing, ms: {percentiles(np.diff(np.sort(received)), 1e3)}')
    print(f'  receive time - stamp (sim behind the wall clock, plus transport), ms: '
          f'{percentiles(received - stamps, 1e3)}')
    late = sum(result.late_steps for result in results)
    print(f'  steps of the moves run late (caught up): {late} of '
          f'{round(sum(result.move.duration for result in results) * 1000.0)}')


if __name__ == '__main__':
    main()
