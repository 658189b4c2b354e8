"""
Draw a move: the simulated robot at its start, middle and end, with the CoM path.

Plans the move (by default the paper's, balanced profile) and writes one PNG of three views
rendered by PyBullet's TinyRenderer (no display needed), the plan's CoM path in red and the
platform's path dashed in blue.
"""

from delta_balance.cli import point, positive_float
from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import load_robot
from delta_balance.planning.paper import BALANCED, PAPER_MOVE
from delta_balance.planning.planner import plan_move, PROFILES


def add_arguments(parser):
    parser.add_argument('--output', metavar='FILE', default='delta_render.png',
                        help='PNG to write (default delta_render.png)')
    parser.add_argument('--profile', choices=PROFILES, default=BALANCED,
                        help=f'planning profile (default {BALANCED})')
    parser.add_argument('--start', type=point, default=PAPER_MOVE.start, metavar='X,Y,Z',
                        help="platform start, m (default: the paper's move)")
    parser.add_argument('--goal', type=point, default=PAPER_MOVE.goal, metavar='X,Y,Z',
                        help='platform goal, m')
    parser.add_argument('--duration', type=positive_float, default=PAPER_MOVE.duration,
                        metavar='S', help='move duration, s')
    parser.add_argument('--payload', type=float, default=0.0, metavar='KG',
                        help='mass carried by the platform, kg (default 0)')
    parser.add_argument('--size', type=int, default=480, metavar='PIXELS',
                        help='side of each of the three views (default 480)')
    parser.add_argument('--robot', metavar='FILE', help='robot description YAML '
                        '(default: the built-in paper robot)')


def run(args):
    from delta_balance.sim.render import render_move

    if not 16 <= args.size <= 4096:
        raise DeltaBalanceError(f'--size {args.size} must be between 16 and 4096 pixels')
    robot = load_robot(args.robot)
    plan = plan_move(robot, args.start, args.goal, args.duration, payload=args.payload,
                     profile=args.profile)
    render_move(robot, plan, args.output, size=args.size)
    print(f'{args.output}: {plan.profile} from {list(args.start)} to {list(args.goal)} m in '
          f'{args.duration:g} s, payload {args.payload:g} kg')
