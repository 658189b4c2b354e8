"""
Compare the balanced profile with the baseline on the paper's move.

Prints each profile's predicted peak shaking force and moment, the reductions, and the
lower bound 4 M |dS| / T^2 that no rest-to-rest law can beat.  With --sim, every case is
also run in the PyBullet simulator (0 and 4 kg, both profiles, and the balanced profile
planned for 0 kg while carrying 4 kg) and the measured peaks stand beside the model's.
With --frame, every case is run again with the robot hanging from the description's
compliant frame: the residual vibration it leaves and the peak force on that frame; the
quintic shaped by ZVD and by EI joins the cases, with the duration each adds, and the
EI-shaped quintic is timed to com_shaped's peak force to see how much longer it takes.
"""

import json

from delta_balance.model.description import load_robot, RobotDescriptionError
from delta_balance.planning.paper import (BASELINE, compare_profiles, PAPER_MOVE,
                                          PAPER_PAYLOADS, SHAPED, summary)
from delta_balance.planning.shaped_rows import shaped_line_plan

# (title, key, width, format) of each column of the --sim table
SIM_COLUMNS = (('profile', 'profile', 20, ''), ('kg', 'payload', 4, '.0f'),
               ('planned kg', 'planned_payload', 10, '.0f'),
               ('model F N', 'model_peak_force', 9, '.1f'),
               ('sim F N', 'sim_peak_force', 8, '.1f'),
               ('model M N m', 'model_peak_moment', 11, '.1f'),
               ('sim M N m', 'sim_peak_moment', 10, '.1f'),
               ('F red.', 'sim_force_reduction', 6, '.1%'),
               ('M red.', 'sim_moment_reduction', 6, '.1%'),
               ('track mrad', 'max_joint_tracking_error', 10, '.4f'),
               ('Newton', 'newton_force_error', 6, '.2%'),
               ('vs model', 'model_force_error', 8, '.1%'),
               ('saturated', 'saturated_steps', 9, 'd'))
# the columns --frame adds: the compliant run's worst mode residual, platform residual, force
FRAME_COLUMNS = (('frame res. m', 'sim_frame_residual_amplitude', 12, '.3e'),
                 ('platform res. m', 'sim_platform_residual', 15, '.3e'),
                 ('frame F N', 'sim_frame_peak_force', 9, '.1f'))


def add_arguments(parser):
    parser.add_argument('--payload', type=float, default=None, metavar='KG',
                        help='mass carried by the platform, kg (default 0; with --sim, '
                             'default both 0 and 4)')
    parser.add_argument('--robot', metavar='FILE', help='robot description YAML '
                        '(default: the built-in paper robot)')
    parser.add_argument('--sim', action='store_true',
                        help='also measure every case in the PyBullet simulator')
    parser.add_argument('--rate', type=float, default=1000.0, metavar='HZ',
                        help='planning and simulation rate, Hz (default 1000)')
    parser.add_argument('--plot', metavar='FILE',
                        help='write the shaking force and moment against time (implies --sim)')
    parser.add_argument('--frame', action='store_true',
                        help="also run every case on the description's compliant frame "
                             '(implies --sim)')
    parser.add_argument('--json', action='store_true', help='print JSON (with --sim: a list '
                        'of one object per case)')


def run(args):
    robot = load_robot(args.robot)
    if args.sim or args.plot or args.frame:
        return run_simulated(robot, args)
    payload = 0.0 if args.payload is None else args.payload
    comparison = compare_profiles(robot, PAPER_MOVE, payload=payload, rate=args.rate)
    balanced, baseline = comparison['plans']
    if args.json:
        print(json.dumps({
            'move': {'start': PAPER_MOVE.start, 'goal': PAPER_MOVE.goal,
                     'duration': PAPER_MOVE.duration},
            'payload': payload,
            'profiles': [summary(balanced), summary(baseline)],
            'force_reduction': comparison['force_reduction'],
            'moment_reduction': comparison['moment_reduction'],
            'lower_bound_force': comparison['lower_bound_force'],
        }))
        return
    print(f'Paper move {PAPER_MOVE.start} -> {PAPER_MOVE.goal} m in {PAPER_MOVE.duration} s, '
          f'payload {payload:g} kg, robot {robot.name} (point-mass model)')
    print(f'  {"profile":18s} {"peak force N":>13s} {"peak moment N m":>16s}')
    for plan in (balanced, baseline):
        print(f'  {plan.profile:18s} {plan.peak_shaking_force:13.1f} '
              f'{plan.peak_shaking_moment:16.1f}')
    print(f'  {"reduction":18s} {100 * comparison["force_reduction"]:12.1f}% '
          f'{100 * comparison["moment_reduction"]:15.1f}%')
    print(f'  lower bound 4 M |dS| / T^2 = {comparison["lower_bound_force"]:.1f} N')


def run_simulated(robot, args):
    """Print the --sim table (or JSON list) and write the --plot figure."""
    from delta_balance.sim.compare import case_table, plot_shaking, simulate_paper_cases

    payloads = PAPER_PAYLOADS if args.payload is None else (args.payload,)
    frame = getattr(robot, 'frame', None) if args.frame else None
    if args.frame and frame is None:
        raise RobotDescriptionError(f'{robot.source} has no frame section, which --frame needs')
    cases = simulate_paper_cases(robot, payloads=payloads, rate=args.rate, frame=frame)
    rows = case_table(cases)
    if frame is not None:
        _add_shaping_figures(robot, rows, args.rate)
    if args.plot:
        plot_shaking(cases, args.plot)
    if args.json:
        print(json.dumps(rows))
        return
    print(f'Paper move {PAPER_MOVE.start} -> {PAPER_MOVE.goal} m in {PAPER_MOVE.duration} s, '
          f'robot {robot.name}: point-mass model and PyBullet at {args.rate:g} Hz')
    columns = SIM_COLUMNS + (FRAME_COLUMNS if args.frame else ())
    print('  ' + ' '.join(f'{title:{"<" if not style else ">"}{width}s}'
                          for title, _, width, style in columns))
    for row in rows:
        cells = []
        for _, key, width, style in columns:
            value = row[key] * 1e3 if key == 'max_joint_tracking_error' else row[key]
            text = '-' if value is None else format(value, style)
            cells.append(f'{text:{"<" if not style else ">"}{width}s}')
        print('  ' + ' '.join(cells))
    for row in rows:
        if not row['profile'].startswith(BASELINE) and row['planned_payload'] == row['payload']:
            print(f'  {row["profile"]} {row["payload"]:g} kg: measured peak force '
                  f'{row["sim_peak_force"] / row["force_lower_bound"] - 1:+.2%} from the '
                  f'bound 4 M |dS| / T^2 = {row["force_lower_bound"]:.1f} N')
        if row['sim_force_degradation'] is not None:
            print(f'  {row["profile"]} planned for {row["planned_payload"]:g} kg, carrying '
                  f'{row["payload"]:g} kg: peak force {row["sim_force_degradation"]:+.2%} '
                  f'measured, {row["model_force_degradation"]:+.2%} predicted, against the '
                  f'plan for {row["payload"]:g} kg')
    if frame is not None:
        _print_shaping(rows, frame)
    worst = max(row['max_loop_gap'] for row in rows)
    drift = max(row['max_orientation_drift'] for row in rows)
    static = max(abs(row['sim_static_force'] / row['weight'] - 1.0) for row in rows)
    print(f'  at rest, base force vs weight within {static:.1e}; loop gap <= {worst * 1e3:.3f} '
          f'mm; platform orientation drift <= {drift * 1e3:.3f} mrad')
    print('  "vs model" is pointwise, % of the model peak: meaningful on the smooth quintic;'
          ' the bang-bang law steps its acceleration between two samples')
    if args.plot:
        print(f'  figure written to {args.plot}')


def _add_shaping_figures(robot, rows, rate):
    """
    Add what shaping costs: ``added_duration`` and ``duration_at_shaped_force`` (s).

    Every row's duration over the paper move's; on EI's rows, the duration of the EI-shaped
    quintic timed to com_shaped's peak force (None elsewhere).
    """
    shaped_force = {row['payload']: row['model_peak_force'] for row in rows
                    if row['profile'] == SHAPED and row['planned_payload'] == row['payload']}
    for row in rows:
        row['added_duration'] = row['duration'] - PAPER_MOVE.duration
        row['duration_at_shaped_force'] = None
        if row['profile'] == f'{BASELINE}_ei':
            row['duration_at_shaped_force'] = shaped_line_plan(
                robot, PAPER_MOVE.start, PAPER_MOVE.goal, 'quintic', 'ei',
                shaped_force[row['payload']], row['payload'], rate).duration


def _print_shaping(rows, frame):
    """Print each mode's residual (plan / compliant sim) and what shaping the quintic costs."""
    names = ' / '.join(f'{mode.frequency:g} Hz' for mode in frame.modes)
    print(f'  residual per mode ({names}), plan / compliant sim, um:')
    for row in rows:
        cells = ', '.join(f'{1e6 * plan:.0f} / {1e6 * sim:.0f}' for plan, sim in zip(
            row['model_frame_mode_residuals'], row['sim_frame_mode_residuals']))
        planned = '' if row['planned_payload'] == row['payload'] else \
            f' planned for {row["planned_payload"]:g} kg'
        print(f'    {row["profile"]} {row["payload"]:g} kg{planned}: {cells}')
    for row in rows:
        if row['profile'].startswith(f'{BASELINE}_'):
            print(f'  {row["profile"]} {row["payload"]:g} kg: {1e3 * row["added_duration"]:.1f} '
                  f'ms added to the quintic, peak force {row["model_peak_force"]:.1f} N')
        if row['duration_at_shaped_force'] is not None:
            duration = row['duration_at_shaped_force']
            print(f'  {row["profile"]} {row["payload"]:g} kg at the peak force of {SHAPED}: '
                  f'{duration:.4f} s, {duration / PAPER_MOVE.duration - 1.0:+.1%} over its '
                  f'{PAPER_MOVE.duration:g} s')
