"""
Plan one rest-to-rest move and print its figures (or every sample, with --json).

The move starts and ends at rest; the profile says which point moves on a straight line
(com or platform) and with which time law.
"""

import json

from delta_balance.cli import point, positive_float
from delta_balance.model.description import load_robot
from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import summary
from delta_balance.planning.planner import PROFILES
import numpy as np


def add_arguments(parser):
    parser.add_argument('--start', type=point, required=True, metavar='X,Y,Z',
                        help='platform start, m, base frame')
    parser.add_argument('--goal', type=point, required=True, metavar='X,Y,Z',
                        help='platform goal, m, base frame')
    parser.add_argument('--duration', type=positive_float, required=True, metavar='T',
                        help='move duration, s')
    parser.add_argument('--payload', type=float, default=0.0, metavar='KG',
                        help='mass carried by the platform, kg (default 0)')
    parser.add_argument('--profile', choices=PROFILES, default='com_bangbang')
    parser.add_argument('--robot', metavar='FILE', help='robot description YAML '
                        '(default: the built-in paper robot)')
    parser.add_argument('--rate', type=positive_float, default=1000.0, metavar='HZ',
                        help='sample rate of the plan (default 1000)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def run(args):
    robot = load_robot(args.robot)
    plan = plan_move(robot, args.start, args.goal, args.duration, payload=args.payload,
                     profile=args.profile, rate=args.rate)
    figures = summary(plan, robot)
    figures.update(
        joint_names=list(plan.joint_names),
        alpha_start=plan.joint_positions[0].tolist(),
        alpha_end=plan.joint_positions[-1].tolist(),
        com_start=plan.com_positions[0].tolist(),
        com_end=plan.com_positions[-1].tolist(),
    )
    if args.json:
        figures.update(t=plan.t.tolist(), joint_positions=plan.joint_positions.tolist(),
                       platform_positions=plan.platform_positions.tolist())
        print(json.dumps(figures))
        return
    print(f'{plan.profile} move of {robot.name}, {plan.duration:g} s, payload {plan.payload:g} kg,'
          f' {len(plan.t)} samples')
    for key in ('alpha_start', 'alpha_end'):
        print(f'  {key:29s} {np.round(figures[key], 5).tolist()} rad')
    for key, unit in (('com_start', 'm'), ('com_end', 'm'), ('moving_mass', 'kg'),
                      ('peak_com_acceleration', 'm/s^2'), ('peak_shaking_force', 'N'),
                      ('lower_bound_force', 'N'), ('peak_shaking_moment', 'N m'),
                      ('max_platform_path_deviation', 'm'), ('peak_joint_torque', 'N m')):
        value = figures[key]
        shown = np.round(value, 5).tolist() if isinstance(value, list) else f'{value:.6g}'
        print(f'  {key:29s} {shown} {unit}')
    if 'frame' in figures:  # the worst mode of the robot's frame
        for label, key, unit in (('frame residual amplitude', 'frame_residual_amplitude', 'm'),
                                 ('  worst over the band', 'frame_worst_residual_amplitude', 'm'),
                                 ('frame settling time', 'frame_settling_time', 's')):
            print(f'  {label:29s} {figures[key]:.6g} {unit}')
