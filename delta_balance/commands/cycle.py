"""
Time pick-and-place cycles at a shaking-force budget: how many picks per minute, per profile.

The cycle lifts off the pick, moves across, sets down at the place (the gripper dwells at
both), then returns empty.  Default: the standard cycle, 25 mm up, 305 mm across and 25 mm
down, pick and place at home height on either side of home, a 2 kg object and a 1,000 N
budget, on the rigid base and on the robot's frame (--rigid: the rigid base alone).  Each
row plans both arches its way (see the notes under the table); with --sim every row is also
run in the PyBullet simulator, on the compliant frame where the robot has one, the object put
on and taken off as planned.  With --conveyor-speed the pick is on a belt along y: the rows
that can meet a moving object (planning/conveyor.py) meet it at the pick point.
"""

from dataclasses import replace
import json
import sys

from delta_balance.cli import add_cycle_arguments, positive_float
from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import load_robot
from delta_balance.planning.conveyor import plan_conveyor_cycle
from delta_balance.planning.pick_place import (BELT_ROWS, CLEARANCE, DWELL, plan_cycle,
                                               ROW_NOTES, ROWS, standard_cycle)
from delta_balance.planning.shaped_rows import shaped_modes
import numpy as np

# The simulator measures the last of this many periods from rest: the steady cycle, the
# frame ringing from the periods before (a plan's start from rest has died out by then).
SIM_PERIODS = 4
# (title, key, width, format) of each column; residuals and sim columns may be None
COLUMNS = (('profile', 'profile', 19, ''), ('motion s', 'motion_time', 8, '.4f'),
           ('settle s', 'settle_time', 8, '.4f'), ('cycle s', 'cycle_time', 7, '.4f'),
           ('cycles/min', 'cycles_per_minute', 10, '.1f'),
           ('peak F N', 'peak_shaking_force', 8, '.1f'),
           ('on frame N', 'peak_frame_force', 10, '.1f'),
           ('pick res. m', 'pick_residual', 11, '.2e'),
           ('place res. m', 'place_residual', 12, '.2e'))
SIM_COLUMNS = (('sim cycle s', 'sim_cycle_time', 11, '.4f'),
               ('sim F N', 'sim_peak_shaking_force', 8, '.1f'),
               ('sim res. m', 'sim_worst_residual', 10, '.2e'))
# on a belt: the tool's errors from its object as the gripper closes, in the simulator
BELT_SIM_COLUMNS = (('pick err. m', 'sim_pick_position_error', 11, '.2e'),
                    ('pick err. m/s', 'sim_pick_velocity_error', 13, '.2e'))


def add_arguments(parser):
    add_cycle_arguments(parser)
    parser.add_argument('--profiles', type=_names, default=None, metavar='A,B,...',
                        help=f'rows to plan (default all: {",".join(ROWS)})')
    parser.add_argument('--dwell', type=float, default=DWELL, metavar='S',
                        help=f'gripper time at the pick and at the place, s (default {DWELL:g})')
    parser.add_argument('--rigid', action='store_true',
                        help="plan as on a rigid mount: the description's frame left out (no "
                             'settling, the budget on the rigid-base force only)')
    parser.add_argument('--clearance', type=float, default=CLEARANCE, metavar='M',
                        help='how far the blended arch may stray from the gate path, and '
                             f"com_arch's columns' radius, m (default {CLEARANCE:g})")
    parser.add_argument('--robot', metavar='FILE', help='robot description YAML '
                        '(default: the built-in paper robot)')
    parser.add_argument('--rate', type=positive_float, default=1000.0, metavar='HZ',
                        help='planning and simulation rate, Hz (default 1000)')
    parser.add_argument('--sim', action='store_true',
                        help='also run every row in the PyBullet simulator')
    parser.add_argument('--conveyor-speed', type=float, default=None, metavar='M/S',
                        help='the pick on a belt along y at this speed, m/s: the rows that '
                             f'meet a moving object (default rows: {",".join(BELT_ROWS)})')
    parser.add_argument('--place-conveyor-speed', type=float, default=0.0, metavar='M/S',
                        help='with --conveyor-speed: the place on a second belt along y at '
                             'this speed, m/s (default 0: at rest)')
    parser.add_argument('--json', action='store_true', help='print a JSON list of rows')


def run(args):
    robot = load_robot(args.robot)
    if args.rigid:
        robot = replace(robot, frame=None)
    pick, place = standard_cycle(robot)
    pick = pick if args.pick is None else args.pick
    place = place if args.place is None else args.place
    belt = args.conveyor_speed is not None
    if args.place_conveyor_speed and not belt:
        raise DeltaBalanceError('--place-conveyor-speed needs --conveyor-speed (the rows '
                                'that meet moving objects)')
    names = (BELT_ROWS if belt else ROWS) if args.profiles is None else args.profiles
    cycles = []
    for index, name in enumerate(names):  # a row can take minutes (com_arch's LPs)
        print(f'planning {name} ({index + 1}/{len(names)})...', file=sys.stderr, flush=True)
        options = {'row': name, 'dwell': args.dwell, 'rate': args.rate,
                   'clearance': args.clearance}
        if belt:
            cycles.append(plan_conveyor_cycle(robot, pick, place, args.lift, args.object_mass,
                                              args.max_shaking_force,
                                              (0.0, args.conveyor_speed, 0.0), **options,
                                              place_velocity=(0.0, args.place_conveyor_speed,
                                                              0.0)))
        else:
            cycles.append(plan_cycle(robot, pick, place, args.lift, args.object_mass,
                                     args.max_shaking_force, **options))
    table = [{**cycle.summary(), 'shaped_modes': shaped_modes(cycle)} for cycle in cycles]
    if belt:
        for row in table:
            row.update(belt_speed=args.conveyor_speed,
                       place_belt_speed=args.place_conveyor_speed)
    if args.sim:
        from delta_balance.sim.pick_place import simulate_cycle

        for index, (cycle, row) in enumerate(zip(cycles, table)):
            print(f'simulating {cycle.row} ({index + 1}/{len(cycles)}, '
                  f'{cycle.cycle_time:.3f} s of cycle)...', file=sys.stderr, flush=True)
            measured = simulate_cycle(robot, cycle, rate=args.rate,
                                      frame=getattr(robot, 'frame', None), periods=SIM_PERIODS)
            row.update(sim_cycle_time=measured.cycle_time,
                       sim_peak_shaking_force=measured.peak_shaking_force,
                       sim_worst_residual=measured.worst_residual)
            if measured.pick_errors is not None:
                row.update(zip(('sim_pick_position_error', 'sim_pick_velocity_error'),
                               measured.pick_errors))
    if args.json:
        print(json.dumps(table))
        return
    print(f'Cycle of {robot.name}: pick {np.round(pick, 4).tolist()} -> place '
          f'{np.round(place, 4).tolist()} m over {args.lift:g} m, {args.object_mass:g} kg '
          f'object, budget {args.max_shaking_force:g} N, dwell {args.dwell:g} s'
          + (f', the pick on a belt at {args.conveyor_speed:g} m/s along y' if belt else '')
          + (f', the place on one at {args.place_conveyor_speed:g} m/s'
             if args.place_conveyor_speed else '')
          + ('' if getattr(robot, 'frame', None) is not None else ', no frame (no settling)'))
    columns = COLUMNS + (SIM_COLUMNS + (BELT_SIM_COLUMNS if belt else ()) if args.sim else ())
    print('  ' + ' '.join(f'{title:{"<" if not style else ">"}{width}s}'
                          for title, _, width, style in columns))
    for row in table:
        cells = []
        for _, key, width, style in columns:
            text = '-' if row[key] is None else format(row[key], style)
            cells.append(f'{text:{"<" if not style else ">"}{width}s}')
        print('  ' + ' '.join(cells))
    for name, row in zip(names, table):
        shaped = '' if row['shaped_modes'] is None else '; shaped against (Hz, per segment) ' \
            + ', '.join(f'{arch} {modes}' for arch, modes in row['shaped_modes'].items())
        print(f'  {name}: {ROW_NOTES[name]}{shaped}')


def _names(text):
    return [name.strip() for name in text.split(',') if name.strip()]
