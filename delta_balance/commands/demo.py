"""
Run the node suite on the paper's move: planner, sim and monitor, played by a cell.

Starts planner_node, sim_node and monitor_node as separate processes through their
executables with the parameter files of config/, as a launch file would; plays the cell's
scenario (delta_balance.demo.scenario) over the topics; prints the predicted and measured peaks and
their reductions; stops the monitor so that it closes its bag, and draws the figures from
that bag.  Everything goes under --output: the bag, figures/, logs/ and results.json.
DDS stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), in ROS_DOMAIN_ID or, if
that is not set, a domain chosen from the process id.
"""

import json
import os
from pathlib import Path
import shutil
import signal
import sys
import time

from delta_balance.analysis.bags import read_bag
from delta_balance.analysis.frame_plots import plot_frame_displacements
from delta_balance.analysis.shaking import measure_moves
from delta_balance.commands.analyze import plot_moves
from delta_balance.demo.processes import NodeProcesses, NODES, ros_environment
from delta_balance.demo.scenario import (CellError, move_names, paper_scenario, progress_line,
                                         results_table)
from delta_balance.model.description import load_robot
from delta_balance.planning.pick_place import ACROSS, BUDGET, LIFT, OBJECT_MASS, standard_cycle

# The short cycle section: the standard cycle over the topics, per profile.
CYCLE_PROFILES = ('platform_quintic', 'com_bangbang', 'com_shaped')
DEMO_CYCLES = 10


def add_arguments(parser):
    parser.add_argument('--output', type=Path, default=Path('demo_output'), metavar='DIR',
                        help='folder for the bag, figures, logs and results '
                             '(default demo_output; what an earlier demo left there is '
                             'replaced)')


def run(args):
    started = time.monotonic()
    output = args.output
    for stale in ('bag', 'figures', 'logs', 'results.json'):
        _remove(output / stale)
    (output / 'logs').mkdir(parents=True)
    environment = ros_environment(os.environ)
    os.environ.update(environment)  # the cell controller runs in this process
    print(f'demo: ROS_DOMAIN_ID={environment["ROS_DOMAIN_ID"]}, discovery on this host; '
          f'output in {output}', flush=True)
    previous_sigterm = signal.signal(signal.SIGTERM, _interrupt)
    try:
        results, cycles = run_nodes(environment, output)
        report(results, output)
        print(f'\nPick and place over the topics: the standard cycle, {ACROSS * 1e3:g} mm '
              f'across, {LIFT * 1e3:g} mm lift, {OBJECT_MASS:g} kg object, {BUDGET:g} N budget, '
              'settling counted')
        for cycle in cycles:
            print('\n'.join(cycle.lines()))
    except CellError as error:
        print(f'demo: error: {error}\ndemo: the nodes logged to {output / "logs"}',
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('demo: interrupted', file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous_sigterm)
    print(f'demo: done in {time.monotonic() - started:.1f} s', flush=True)
    return 0


def run_nodes(environment, output):
    """Start the nodes, play the scenario, stop them (the monitor first); the results."""
    nodes = NodeProcesses(environment, output / 'logs')
    try:
        for name in NODES:
            nodes.start(name, [f'bag_path:={output / "bag"}'] if name == 'monitor_node'
                        else [])
        results = play_scenario(nodes.check_running)
        nodes.stop('monitor_node')  # SIGINT: the monitor closes its bag
        return results
    finally:
        nodes.stop_all()


def play_scenario(watch):
    """Play the cell's scenario from this process, one progress line per move."""
    import rclpy  # here, not at the top: every other delta-balance command runs without DDS
    from rclpy.signals import SignalHandlerOptions

    from delta_balance.nodes.cell_controller import CellController
    from delta_balance.nodes.support import with_default_namespace

    context = rclpy.Context()
    # Ctrl-C stays a KeyboardInterrupt here, so that the nodes are stopped in order.
    rclpy.init(context=context, args=with_default_namespace([]),
               signal_handler_options=SignalHandlerOptions.NO)
    controller = CellController(context=context, watch=watch)
    try:
        results = controller.play(paper_scenario(), progress=lambda *figures: print(
            progress_line(*figures), flush=True))
        pick, place = standard_cycle(load_robot())
        cycles = []
        for profile in CYCLE_PROFILES:
            print(f'cycles: {DEMO_CYCLES} pick and places with {profile}...', flush=True)
            cycles.append(controller.play_cycles([(pick, place)] * DEMO_CYCLES, LIFT,
                                                 OBJECT_MASS, profile, BUDGET))
        return results, cycles
    finally:
        controller.destroy_node()
        context.try_shutdown()


def report(results, output):
    """Print the table, write results.json, and draw the figures from the bag."""
    print('\n'.join(results_table(results)))
    (output / 'results.json').write_text(json.dumps(
        [result.as_dict() for result in results], indent=1) + '\n', encoding='utf-8')
    robot = load_robot()
    contents = read_bag(output / 'bag', robot.joint_names)
    measured = measure_moves(robot, contents.statuses, contents.wrench, contents.joints)
    live = {str(result.trajectory_id): result.peak_force for result in results}
    gaps = [abs(metrics.peak_force - live[metrics.move.trajectory_id])
            for metrics in measured if metrics.move.trajectory_id in live]
    print(f'bag {contents.path}: {sum(contents.counts.values())} messages, {len(measured)} '
          f'moves; peak forces recomputed from it differ from the live ones by at most '
          f'{max(gaps, default=float("nan")):.3g} N')
    moves = {str(result.trajectory_id) for result in results if result.move.kind != 'home'}
    shown = [metrics for metrics in measured if metrics.move.trajectory_id in moves]
    paths = plot_moves(shown, output / 'figures', names=move_names(results))
    if robot.frame is not None:
        paths += plot_frame_displacements(shown, robot.frame, output / 'figures',
                                          names=move_names(results))
    for path in paths:
        print(f'wrote {path}')


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _remove(path):
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
