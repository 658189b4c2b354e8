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
