"""
Draw a move: the simulated robot at its start, middle and end, with the CoM path.

Plans the move (by default the paper's, balanced profile) and writes one PNG of three views
rendered by PyBullet's TinyRenderer (no display needed), the plan's CoM path in red and the
platform's path dashed in blue.  With --animate FILE it writes a GIF instead: the robot as
the simulator moves it, the planned CoM path and the measured shaking force as an arrow at
the base centre, with one camera for every profile of a move.  With --conveyor-speed V the
GIF is of the standard cycle by com_arch with its pick on a belt along y
(planning/conveyor.py): one simulated period, the belt and its objects drawn.
"""

from delta_balance.cli import point, positive_float
from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import load_robot
from delta_balance.planning.conveyor import plan_conveyor_cycle
from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import BALANCED, PAPER_MOVE
from delta_balance.planning.pick_place import BUDGET, LIFT, OBJECT_MASS, standard_cycle
from delta_balance.planning.planner import PROFILES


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
    parser.add_argument('--animate', metavar='GIF', help='write an animated GIF of the move '
                        'to GIF instead of the PNG')
    parser.add_argument('--frames', type=int, metavar='N',
                        help='frames of the GIF (default 48, delta_balance.sim.animation)')
    parser.add_argument('--size', type=int, default=480, metavar='PIXELS',
                        help='side of each of the three views, or of the GIF (default 480)')
    parser.add_argument('--conveyor-speed', type=positive_float, metavar='M/S',
                        help='with --animate: a period of the standard com_arch cycle, its '
                             'pick on a belt along y at this speed, m/s')
    parser.add_argument('--robot', metavar='FILE', help='robot description YAML '
                        '(default: the built-in paper robot)')


def run(args):
    from delta_balance.sim.animation import animate_belt_cycle, animate_move, FRAMES
    from delta_balance.sim.render import render_move

    if not 16 <= args.size <= 4096:
        raise DeltaBalanceError(f'--size {args.size} must be between 16 and 4096 pixels')
    frames = FRAMES if args.frames is None else args.frames
    if not 2 <= frames <= 1000:
        raise DeltaBalanceError(f'--frames {frames} must be between 2 and 1000')
    robot = load_robot(args.robot)
    if args.conveyor_speed is not None:
        if not args.animate:
            raise DeltaBalanceError('--conveyor-speed draws a GIF: give --animate GIF')
        cycle = plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET,
                                    (0.0, args.conveyor_speed, 0.0))
        animate_belt_cycle(robot, cycle, args.animate, frames=frames, size=args.size)
        print(f'{args.animate}: com_arch, the pick on a belt at {args.conveyor_speed:g} m/s, '
              f'{cycle.cycles_per_minute:.1f} cycles/min')
        return
    plan = plan_move(robot, args.start, args.goal, args.duration, payload=args.payload,
                     profile=args.profile)
    if args.animate:
        animate_move(robot, plan, args.animate, frames=frames, size=args.size)
    else:
        render_move(robot, plan, args.output, size=args.size)
    print(f'{args.animate or args.output}: {plan.profile} from {list(args.start)} to '
          f'{list(args.goal)} m in {args.duration:g} s, payload {args.payload:g} kg')
