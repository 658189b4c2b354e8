"""
Measure every move of a bag recorded by monitor_node: tared shaking force and moment.

The moves, the tare and the figures are recomputed from the recorded wrench, joint states
and statuses with delta_balance.metrics, the code the monitor measured them with live.
--plot DIR draws the shaking force and moment magnitudes against the time from each move's
start, one figure per payload with every profile overlaid (as in the paper's Fig. 5 to 7).
"""

import json
import math
from pathlib import Path

from delta_balance.bags import read_bag
from delta_balance.metrics import evaluate_move, segment_moves
from delta_balance.robot import load_robot

# (title, key, width, format) of each column of the table
COLUMNS = (('move', 'trajectory_id', 5, ''), ('profile', 'profile', 17, ''),
           ('payload kg', 'payload', 10, '.2f'), ('duration s', 'duration', 10, '.4f'),
           ('peak F N', 'peak_force', 9, '.1f'), ('RMS F N', 'rms_force', 9, '.1f'),
           ('peak M N m', 'peak_moment', 11, '.1f'), ('RMS M N m', 'rms_moment', 10, '.1f'),
           ('predicted F N', 'predicted_peak_force', 13, '.1f'),
           ('predicted M N m', 'predicted_peak_moment', 15, '.1f'))


def add_arguments(parser):
    parser.add_argument('bag', metavar='BAG', help='rosbag2 folder written by monitor_node')
    parser.add_argument('--plot', metavar='DIR', type=Path,
                        help='write one PNG per payload into DIR (created if needed)')
    parser.add_argument('--robot', metavar='FILE', help='robot description YAML '
                        '(default: the built-in paper robot)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def run(args):
    robot = load_robot(args.robot)
    contents = read_bag(args.bag, robot.joint_names)
    measured = [evaluate_move(robot, move, contents.wrench, contents.joints)
                for move in segment_moves(contents.statuses, contents.wrench)]
    figures = plot_moves(measured, args.plot) if args.plot else []
    rows = [metrics.figures() for metrics in measured]
    if args.json:
        print(json.dumps({'bag': str(contents.path), 'robot': robot.name,
                          'messages': contents.counts,
                          'moves': [{key: _json_number(value) for key, value in row.items()}
                                    for row in rows],
                          'figures': [str(path) for path in figures]}))
        return
    print(f'{contents.path}: {sum(contents.counts.values())} messages, {len(rows)} moves '
          f'(robot {robot.name}; shaking wrench tared at rest, about O)')
    print('  '.join(f'{title:>{width}}' for title, _, width, _ in COLUMNS))
    for row in rows:
        print('  '.join(f'{row[key]:>{width}{spec}}' for _, key, width, spec in COLUMNS)
              + ('  interrupted' if row['interrupted'] else ''))
    for path in figures:
        print(f'wrote {path}')


def plot_moves(measured, folder, names=None):
    """
    Write one figure per payload of |F_sh| and |M_sh| against time; return the paths.

    ``names`` maps a trajectory id to the move's name in the legend ('move <id>' if absent).
    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    import numpy as np

    names = names or {}
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for payload in sorted({metrics.move.payload for metrics in measured}):
        figure, (force_axes, moment_axes) = pyplot.subplots(2, 1, sharex=True,
                                                            figsize=(7.0, 6.0))
        for metrics in measured:
            move = metrics.move
            if move.payload != payload or not metrics.samples:
                continue
            name = names.get(move.trajectory_id, f'move {move.trajectory_id}')
            label = f'{move.profile} ({name})'
            force_axes.plot(metrics.time, np.linalg.norm(metrics.force, axis=1), label=label)
            moment_axes.plot(metrics.time, np.linalg.norm(metrics.moment, axis=1),
                             label=label)
        force_axes.set_ylabel('shaking force |F| (N)')
        moment_axes.set_ylabel('shaking moment |M| (N m)')
        moment_axes.set_xlabel('time from the start of the move (s)')
        force_axes.set_title(f'Payload {payload:g} kg')
        for axes in (force_axes, moment_axes):
            axes.grid(True, alpha=0.3)
        force_axes.legend(fontsize='small')
        figure.tight_layout()
        path = folder / f'shaking_payload_{payload:g}kg.png'
        figure.savefig(path, dpi=120)
        pyplot.close(figure)
        paths.append(path)
    return paths


def _json_number(value):
    """Write a NaN (no prediction, no sample) as null: JSON has no NaN."""
    return None if isinstance(value, float) and not math.isfinite(value) else value
