"""
Benchmark: the node suite over DDS as the demo runs it (goal: goal-to-trajectory p95 <= 5 ms).

Starts planner_node, sim_node and monitor_node as processes (config/ parameter files, sim in
real time), homes the robot, then plays GOALS moves of the paper's move out and back with
the balanced profile, then again with com_shaped, one at a time as the cell does.  Prints
the latency from a goal's stamp to the DDS receive time of its trajectory here and the part
of it until the planner stamped its status.  The planner plans the first move out and the
first back (the profile and the baseline); the moves after them start and end where those
did, and come from its cache of plans, as a cell's repeated moves do (the latencies of the
first two are printed apart too).  From the bag the monitor wrote: the wrench rate it
received, how many physics steps it missed, the spacing of arrivals and how far the sim
lagged the wall clock.
"""

import os
from pathlib import Path
import tempfile
import time

from delta_balance import protocol
from delta_balance.analysis.bags import read_bag
from delta_balance.cell import CellMove, paper_scenario
from delta_balance.commands.demo import NodeProcesses, NODES, ros_environment
from delta_balance.model.description import load_robot
from delta_balance.nodes import support
from delta_balance.nodes.cell_controller import CellController
from delta_balance.nodes.support import with_default_namespace
from delta_balance.planning.paper import BALANCED, PAPER_MOVE, SHAPED
from geometry_msgs.msg import PointStamped
import numpy as np
import rclpy
from trajectory_msgs.msg import JointTrajectory

GOALS = 50
NANOSECONDS = 1_000_000_000


def percentiles(values, unit_scale=1.0):
    """Text of the median, p95 and max of ``values`` times ``unit_scale``."""
    values = np.asarray(values) * unit_scale
    return (f'median {np.median(values):.2f}, p95 {np.percentile(values, 95):.2f}, '
            f'max {values.max():.2f}')


def stamp_ns(stamp):
    return stamp.sec * NANOSECONDS + stamp.nanosec


def play(folder, profile):
    """
    Run the moves of ``profile`` against the node processes.

    Returns the stamps of the goals and of the planner's statuses, the receive times of the
    trajectories (ns, the last GOALS of each), the move results and the wall time.
    """
    goals, trajectories = [], []
    nodes = NodeProcesses(os.environ, folder)
    try:
        for name in NODES:
            nodes.start(name, [f'bag_path:={folder / "bag"}'] if name == 'monitor_node'
                        else [])
        context = rclpy.Context()
        rclpy.init(context=context, args=with_default_namespace([]))
        controller = CellController(context=context, watch=nodes.check_running)
        controller.create_subscription(
            PointStamped, protocol.GOAL, lambda goal: goals.append(stamp_ns(goal.header.stamp)),
            support.RELIABLE)
        controller.create_subscription(
            JointTrajectory, protocol.JOINT_TRAJECTORY,
            lambda _, info: trajectories.append(info['received_timestamp']), support.RELIABLE)
        moves = [CellMove(profile, 0.0, goal, PAPER_MOVE.duration, kind)
                 for _ in range(GOALS // 2)
                 for goal, kind in ((PAPER_MOVE.goal, 'out'), (PAPER_MOVE.start, 'back'))]
        try:
            started = time.monotonic()
            results = controller.play(paper_scenario()[:1] + moves)
            wall = time.monotonic() - started
            planned = [stamp_ns(array.header.stamp)
                       for array in controller.statuses[protocol.PLANNER_STATUS]]
        finally:
            controller.destroy_node()
            context.try_shutdown()
        nodes.stop('monitor_node')
    finally:
        nodes.stop_all()
    return (np.array(goals[-GOALS:]), np.array(planned[-GOALS:]),
            np.array(trajectories[-GOALS:]), results, wall)


def main():
    os.environ.update(ros_environment(os.environ))
    for profile in (BALANCED, SHAPED):
        with tempfile.TemporaryDirectory(prefix='bench_nodes_') as folder:
            folder = Path(folder)
            goals, planned, trajectories, results, wall = play(folder, profile)
            contents = read_bag(folder / 'bag', load_robot().joint_names)
        report(profile, goals, planned, trajectories, results, wall, contents)


def report(profile, goals, planned, trajectories, results, wall, contents):
    """Print the latency figures of one run and what the monitor recorded of it."""
    print(f'{profile}: {len(results)} moves (homing included) in {wall:.1f} s, '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} cores')
    latencies = (trajectories - goals) * 1e-6
    print(f'goal -> trajectory over DDS, {len(goals)} goals, ms: '
          f'{percentiles(latencies)} (goal: p95 <= 5)')
    print(f'  of which goal -> planner status stamped (both plans made or cached), ms: '
          f'{percentiles(planned - goals, 1e-6)}')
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
