"""
Run the node suite on the paper's move: planner, sim and monitor, played by a cell.

Starts planner_node, sim_node and monitor_node as separate processes through their
executables with the parameter files of config/, as a launch file would; plays the cell's
scenario (delta_balance.cell) over the topics; prints the predicted and measured peaks and
their reductions; stops the monitor so that it closes its bag, and draws the figures from
that bag.  Everything goes under --output: the bag, figures/, logs/ and results.json.
DDS stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), in ROS_DOMAIN_ID or, if
that is not set, a domain chosen from the process id.
"""

import ctypes
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

from delta_balance.analysis.bags import read_bag
from delta_balance.analysis.frame_plots import plot_frame_displacements
from delta_balance.analysis.shaking import measure_moves
from delta_balance.cell import CellError, move_names, paper_scenario, progress_line, results_table
from delta_balance.commands.analyze import plot_moves
from delta_balance.model.description import config_directory, load_robot
from delta_balance.planning.cycle import ACROSS, BUDGET, LIFT, OBJECT_MASS, standard_cycle

NODES = ('planner_node', 'sim_node', 'monitor_node')
# The short cycle section: the standard cycle over the topics, per profile.
CYCLE_PROFILES = ('platform_quintic', 'com_bangbang', 'com_shaped')
DEMO_CYCLES = 10
STOP_TIMEOUT = 15.0  # s for a node to exit after SIGINT before it is killed
_PR_SET_PDEATHSIG = 1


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


def ros_environment(environ):
    """Return the ROS variables of every process of the demo: this host, one domain."""
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_DOMAIN_ID': environ.get('ROS_DOMAIN_ID') or str(os.getpid() % 90 + 5)}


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


class NodeProcesses:
    """
    The demo's node processes: started from their executables, stopped in order.

    Each runs in its own process group (a Ctrl-C in the terminal reaches the demo only,
    which stops them in order) and gets SIGTERM if the demo dies without stopping it.
    """

    def __init__(self, environment, logs):
        self.environment = dict(os.environ, **environment)
        self.logs = logs
        self.config = config_directory()
        self.processes = {}

    def start(self, name, parameters=(), namespace=None):
        """
        Start executable ``name`` with its parameter file and ``-p`` ``parameters``.

        In ``namespace`` (default /delta) it is known as ``<namespace>/<name>`` here.
        """
        params_file = self.config / f'{name}.yaml'
        if not params_file.is_file():
            raise FileNotFoundError(f'{params_file}: no parameter file for {name}')
        command = [executable(name), '--ros-args', '--params-file', str(params_file)]
        for parameter in parameters:
            command += ['-p', parameter]
        key = name
        if namespace is not None:
            command += ['-r', f'__ns:=/{namespace.strip("/")}']
            key = f'{namespace.strip("/")}/{name}'
        with open(self._log(key), 'wb') as log:
            self.processes[key] = subprocess.Popen(
                command, env=self.environment, stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, process_group=0, preexec_fn=_die_with_parent)

    def _log(self, key):
        return self.logs / f'{key.replace("/", "_")}.log'

    def stop(self, name):
        """SIGINT, then SIGKILL after STOP_TIMEOUT; the exit status, told if not 0."""
        process = self.processes.pop(name)
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        if process.returncode != 0:
            print(f'demo: {name} exited with status {process.returncode} (see '
                  f'{self._log(name)})', file=sys.stderr)
        return process.returncode

    def stop_all(self):
        """Stop the nodes still running, the last started first."""
        for name in reversed(list(self.processes)):
            self.stop(name)

    def check_running(self):
        """Raise :class:`CellError` if a node has exited: no answer will come from it."""
        for name, process in self.processes.items():
            if process.poll() is not None:
                log = self._log(name)
                tail = log.read_text(encoding='utf-8', errors='replace').splitlines()[-5:]
                raise CellError(f'{name} exited with status {process.returncode}; the end of '
                                f'{log}:\n    ' + '\n    '.join(tail))


def executable(name):
    """Find a node's executable: beside ``delta-balance``, the interpreter, or on PATH."""
    for folder in (Path(sys.argv[0]).resolve().parent, Path(sys.executable).parent):
        if os.access(folder / name, os.X_OK):
            return str(folder / name)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f'executable {name} not found (is delta_balance installed?)')
    return found


def _die_with_parent():
    """In the child before exec: get SIGTERM when the demo's process dies (Linux)."""
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _remove(path):
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
