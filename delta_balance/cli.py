"""
The ``delta-balance`` command: plan, compare and analyse moves from a shell.

Each subcommand lives in :mod:`delta_balance.commands` as a module with ``add_arguments``
and ``run``; a new one joins by being listed in :data:`COMMANDS`.  Bad input ends with a
one-line error and exit status 2, never a traceback.
"""

import argparse
import importlib
import sys

from delta_balance.errors import DeltaBalanceError
from delta_balance.planning.pick_place import ACROSS, BUDGET, LIFT, OBJECT_MASS

COMMANDS = ('plan', 'compare', 'cycle', 'analyze', 'render', 'demo')


def build_parser():
    parser = argparse.ArgumentParser(
        prog='delta-balance',
        description='Shaking-force balancing of Delta robots by CoM motion planning.')
    subparsers = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name in COMMANDS:
        module = importlib.import_module(f'delta_balance.commands.{name}')
        command = subparsers.add_parser(name, help=module.__doc__.strip().splitlines()[0],
                                        description=module.__doc__)
        module.add_arguments(command)
        command.set_defaults(run=module.run)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args) or 0
    except (DeltaBalanceError, OSError) as error:
        parser.exit(2, f'delta-balance {args.command}: error: {error}\n')


def point(text):
    """Argparse type of 'X,Y,Z' in metres."""
    try:
        values = [float(part) for part in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not X,Y,Z (three numbers)') from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f'{text!r} is not X,Y,Z (three numbers)')
    return values


def positive_float(text):
    """Argparse type of a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not 0.0 < value < float('inf'):
        raise argparse.ArgumentTypeError(f'{text!r} must be > 0')
    return value


if __name__ == '__main__':
    sys.exit(main())


def positive_int(text):
    """Argparse type of a whole number > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a whole number') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'{text!r} must be > 0')
    return value


def add_cycle_arguments(parser):
    """Add the options of a pick-and-place cycle, the standard cycle by default."""
    parser.add_argument('--pick', type=point, metavar='X,Y,Z',
                        help=f'pick point, m (default: home - ({ACROSS / 2:g}, 0, 0))')
    parser.add_argument('--place', type=point, metavar='X,Y,Z',
                        help=f'place point, m (default: home + ({ACROSS / 2:g}, 0, 0))')
    parser.add_argument('--lift', type=float, default=LIFT, metavar='M',
                        help=f'height of the lift and of the set-down, m (default {LIFT:g})')
    parser.add_argument('--object-mass', type=float, default=OBJECT_MASS, metavar='KG',
                        help=f'mass carried from pick to place, kg (default {OBJECT_MASS:g})')
    parser.add_argument('--max-shaking-force', type=positive_float, default=BUDGET,
                        metavar='N', help=f'shaking-force budget, N (default {BUDGET:g})')
