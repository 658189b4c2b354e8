"""
The input-shaped rows of the cycle table: the anchors a vibration engineer would pick.

A segment's command along its path coordinate s is convolved with a shaper designed from the
frame (planning/input_shaping.py) against the modes that the unshaped segment, timed to the
budget, leaves above ``residual_tolerance`` (worst over each band): a segment that excites
none runs unshaped.  The shaped command goes through plan_platform_path (point-mass
dynamics, limit checks), and its unshaped duration is searched (budget.searched_duration)
so that the shaped plan peaks at the rigid-base budget; plan_cycle then holds the force on
the frame within the budget, settling counted, as for every row.

- ``ruckig_<kind>``: Ruckig per straight segment, jerk unbounded (the bang-bang);
- ``platform_quintic_<kind>``: the quintic per straight segment;
- ``blended_<kind>``: toppra's blended arch, its s(t) shaped.  The path is kept exactly,
  but the centripetal part of the acceleration, P''(s) s'^2, is not a convolution of the
  unshaped one: it is left as it comes out.
"""

from dataclasses import dataclass, fields
import math

from delta_balance.model.frame_response import frame_figures
from delta_balance.planning.arch import CornerPath
from delta_balance.planning.budget import searched_duration
from delta_balance.planning.input_shaping import frame_shaper, shape_command, Shaper
from delta_balance.planning.jerk_limited import (ruckig_budget_plan, ruckig_samples,
                                                 ruckig_trajectory, state_samples,
                                                 timed_state_trajectory)
from delta_balance.planning.move import plan_move
from delta_balance.planning.planner import Plan, plan_platform_path
from delta_balance.planning.sampling import sample_times
from delta_balance.planning.time_laws import TIME_LAWS
from delta_balance.planning.topp import sampled_timing, time_optimal_timing
import numpy as np


@dataclass(frozen=True)
class ShapedPlan(Plan):
    """A Plan and how it was shaped: the ``shaped_modes`` (FrameMode) and the ``shaper``."""

    shaped_modes: tuple = ()
    shaper: Shaper = None


@dataclass(frozen=True)
class Command:
    """
    A rest-to-rest command along a path coordinate, that can be timed to any duration.

    ``at(duration)`` returns evaluate(t) -> (s, s', s''), (3, N); ``place(s, s', s'')``
    returns the platform's positions, velocities and accelerations, (N, 3) each.
    """

    at: object
    place: object


def excited_modes(frame, plan):
    """Return the modes of ``frame`` that ``plan`` leaves above its residual_tolerance."""
    figures = frame_figures(frame, plan.t, plan.shaking_force)['frame']
    return tuple(mode for mode, figure in zip(frame.modes, figures)
                 if figure['worst_residual_amplitude'] > frame.residual_tolerance)


def shaped_plan(robot, command, unshaped, kind, payload, rate, profile,
                max_shaking_force=None, modes=None):
    """
    Shape ``unshaped`` (the command's Plan) against the modes it excites: a ShapedPlan.

    With ``max_shaking_force`` (N) the command's duration is searched so that the shaped
    plan peaks at it; without, the command keeps the unshaped duration and the shaper's is
    added.  ``modes`` (default: those it excites) are the modes shaped against.  Without a
    frame, or no mode excited, the unshaped plan itself.
    """
    frame = robot.frame
    if modes is None:
        modes = () if frame is None else excited_modes(frame, unshaped)
    if not modes:
        return _shaped(unshaped, profile, (), None)
    shaper = frame_shaper(frame, kind, modes)

    def plan_at(duration, check=False):
        t, *values = shape_command(shaper, command.at(duration), duration, rate)
        return plan_platform_path(robot, t, *command.place(*values), payload, profile, check)

    duration = unshaped.duration if max_shaking_force is None else searched_duration(
        lambda duration: plan_at(duration).peak_shaking_force, max_shaking_force,
        unshaped.duration)
    return _shaped(plan_at(duration, check=True), profile, modes, shaper)


def line_command(start, goal, law):
    """Return the Command of a straight platform line timed by ``law``: 'ruckig', 'quintic'."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    length = float(np.linalg.norm(goal - start))
    direction = (goal - start) / length

    def at(duration):
        if law == 'ruckig':  # jerk unbounded: the bang-bang of this acceleration lasts duration
            trajectory = ruckig_trajectory(length, 4.0 * length / duration ** 2)
            return lambda t: ruckig_samples(trajectory, t)

        def evaluate(t):
            sigma, rate, accel = TIME_LAWS[law].evaluate(t / duration)
            return length * np.array([sigma, rate / duration, accel / duration ** 2])
        return evaluate

    def place(s, velocity, acceleration):
        return (start + s[:, None] * direction, velocity[:, None] * direction,
                acceleration[:, None] * direction)
    return Command(at, place)


def shaped_line_plan(robot, start, goal, law, kind, max_shaking_force, payload=0.0,
                     rate=1000.0, profile=None):
    """Plan a straight segment by ``law`` ('ruckig', 'quintic') shaped by ``kind`` at a budget."""
    profile = profile or f'{_line_profile(law)}_{kind}'
    if law == 'ruckig':
        unshaped = ruckig_budget_plan(robot, start, goal, max_shaking_force, math.inf, payload,
                                      rate, profile)
    else:
        unshaped = plan_move(robot, start, goal, payload=payload, profile=f'platform_{law}',
                             rate=rate, max_shaking_force=max_shaking_force)
    return shaped_plan(robot, line_command(start, goal, law), unshaped, kind, payload, rate,
                       profile, max_shaking_force)


def state_command(start, start_velocity, goal, goal_velocity):
    """Return the Command of Ruckig's move between two states (m, m/s), timed to any duration."""
    def at(duration):
        trajectory = timed_state_trajectory(start, start_velocity, goal, goal_velocity, duration)
        return lambda t: state_samples(trajectory, t)

    def place(positions, velocities, accelerations):
        return positions, velocities, accelerations
    return Command(at, place)


def shaped_state_plan(robot, start, start_velocity, goal, goal_velocity, kind,
                      max_shaking_force, payload=0.0, rate=1000.0, profile=None):
    """
    Plan Ruckig's move between two states shaped by ``kind`` at a budget: onto or off a belt.

    The shaped command reaches a moving goal late, by the shaper's mean delay, and leaves a
    moving start early: the command is moved along the belts by as much (shape_command), so
    that the shaped move starts and ends at the given states.
    """
    profile = profile or f'ruckig_{kind}'
    rest = np.zeros(3)
    start_velocity = rest if start_velocity is None else start_velocity
    goal_velocity = rest if goal_velocity is None else goal_velocity

    def unshaped_from(first, last):
        return ruckig_budget_plan(robot, first, last, max_shaking_force, payload=payload,
                                  rate=rate, profile=profile, start_velocity=start_velocity,
                                  goal_velocity=goal_velocity)

    unshaped = unshaped_from(start, goal)
    frame = robot.frame
    modes = () if frame is None else excited_modes(frame, unshaped)
    if not modes:
        return _shaped(unshaped, profile, (), None)
    shaper = frame_shaper(frame, kind, modes)
    lag = float(shaper.times @ shaper.amplitudes)
    first, last = start + lag * start_velocity, goal - (shaper.duration - lag) * goal_velocity
    return shaped_plan(robot, state_command(first, start_velocity, last, goal_velocity),
                       unshaped_from(first, last), kind, payload, rate, profile,
                       max_shaking_force, modes)


def line_plan(robot, start, goal, duration, law, payload=0.0, rate=1000.0):
    """Plan the straight move of ``duration`` s by ``law`` (as in :func:`line_command`)."""
    command = line_command(start, goal, law)
    t = sample_times(duration, rate)
    return plan_platform_path(robot, t, *command.place(*command.at(duration)(t)), payload,
                              _line_profile(law))


def shaped_move(robot, start, goal, duration, law, kind, payload=0.0, rate=1000.0):
    """
    Plan the straight move of ``duration`` s by ``law``, shaped by ``kind``: a ShapedPlan.

    The shaper's duration is added to the move's; ``law`` as in :func:`line_command`.
    """
    return shaped_plan(robot, line_command(start, goal, law),
                       line_plan(robot, start, goal, duration, law, payload, rate), kind,
                       payload, rate, f'{_line_profile(law)}_{kind}')


def shaped_blended_plan(robot, corners, clearance, kind, max_shaking_force, payload=0.0,
                        rate=1000.0, profile=None):
    """Plan toppra's blended arch (``corners``, ``clearance`` m), s(t) shaped, at a budget."""
    profile = profile or f'blended_{kind}'
    path = CornerPath(corners, clearance)
    timing, least = time_optimal_timing(robot, path, payload, max_shaking_force, rate, profile)
    unshaped = sampled_timing(robot, timing, least, payload, profile, rate)

    def at(duration):
        scale = timing.duration / duration

        def evaluate(t):
            s, velocity, acceleration = timing._eval_params(t * scale)  # toppra's s(t)
            return np.array([s, velocity * scale, acceleration * scale ** 2])
        return evaluate

    def place(s, velocity, acceleration):
        tangent = path(s, 1)
        return (path(s), tangent * velocity[:, None],
                path(s, 2) * velocity[:, None] ** 2 + tangent * acceleration[:, None])
    return shaped_plan(robot, Command(at, place), unshaped, kind, payload, rate, profile,
                       max_shaking_force)


def shaped_modes(cycle):
    """
    Return the frequencies (Hz) of the modes each segment was shaped against, per arch.

    {'carry': [[...], ...], 'back': [...]}, or None for a row that does not shape.
    """
    moves = {'carry': cycle.carry, 'back': cycle.back}
    if not all(isinstance(plan, ShapedPlan) for move in moves.values() for plan in move.plans):
        return None
    return {name: [[mode.frequency for mode in plan.shaped_modes] for plan in move.plans]
            for name, move in moves.items()}


def _line_profile(law):
    return 'ruckig' if law == 'ruckig' else f'platform_{law}'


def _shaped(plan, profile, modes, shaper):
    values = {field.name: getattr(plan, field.name) for field in fields(Plan)}
    return ShapedPlan(**{**values, 'profile': profile}, shaped_modes=modes, shaper=shaper)


def _line_row(law, kind):
    def plan_arch(robot, arch, payload, force, rate, clearance):
        return tuple(shaped_line_plan(robot, start, goal, law, kind, force, payload, rate)
                     for start, goal in arch.segments)
    return plan_arch


def _blended_row(kind):
    def plan_arch(robot, arch, payload, force, rate, clearance):
        return (shaped_blended_plan(robot, arch.corners, clearance, kind, force, payload,
                                    rate),)
    return plan_arch


def _conveyor_row(kind):
    """
    Return the Ruckig row (``kind`` None) or shaped row that plans arches with belt ends.

    Three segments, each at the budget.  The lift off a moving pick and the set-down onto a
    moving place are timed from and to the belt's velocity (Ruckig's target velocity); off a
    moving pick the lift ends at rest above where its object is by then (half the static
    lift's time on: the belt's velocity falls to 0 about evenly), onto a moving place the
    set-down starts at rest above where its object is then.
    """
    profile = 'ruckig_conveyor' if kind is None else f'ruckig_{kind}_conveyor'

    def plan_segment(robot, start, start_velocity, goal, goal_velocity, payload, force, rate):
        if kind is not None and (start_velocity is not None or goal_velocity is not None):
            return shaped_state_plan(robot, start, start_velocity, goal, goal_velocity, kind,
                                     force, payload, rate, profile)
        if kind is not None:
            return shaped_line_plan(robot, start, goal, 'ruckig', kind, force, payload, rate,
                                    profile)
        return ruckig_budget_plan(robot, start, goal, force, payload=payload, rate=rate,
                                  profile=profile, start_velocity=start_velocity,
                                  goal_velocity=goal_velocity)

    def plan_arch(robot, arch, payload, force, rate, clearance):
        lift = arch.lift * np.array([0.0, 0.0, 1.0])

        def above(point, velocity, sign):
            static = ruckig_budget_plan(robot, point, point + lift, force, payload=payload,
                                        rate=rate, profile=profile).duration
            return point + lift + sign * 0.5 * static * velocity

        up = above(arch.pick, arch.pick_velocity, 1.0)
        down = above(arch.place, arch.place_velocity, -1.0)
        moves = ((arch.pick, arch.pick_velocity, up, None), (up, None, down, None),
                 (down, None, arch.place, arch.place_velocity))
        return tuple(plan_segment(robot, start, _moving(start_velocity), goal,
                                  _moving(goal_velocity), payload, force, rate)
                     for start, start_velocity, goal, goal_velocity in moves)
    return plan_arch


def _moving(velocity):
    """Return ``velocity`` if it is not 0, else None (a rest-to-rest straight line)."""
    return None if velocity is None or not np.any(velocity) else velocity


# The rows that plan arches with an end on a belt (planning/conveyor.py), and their notes.
CONVEYOR_ROWS = {'ruckig_conveyor': _conveyor_row(None), 'ruckig_ei_conveyor': _conveyor_row('ei')}
CONVEYOR_ROW_NOTES = {
    'ruckig_conveyor': 'Ruckig, jerk unbounded, onto and off the belt at its velocity, in '
                       'segments; the frame settles as the tool rides',
    'ruckig_ei_conveyor': 'as ruckig_conveyor, each segment EI-shaped against the modes it '
                          'excites',
}
# The shaped rows of the cycle table, and their notes (registered in cycle.ROWS).
SHAPED_ROWS = {
    'ruckig_zv': _line_row('ruckig', 'zv'),
    'ruckig_zvd': _line_row('ruckig', 'zvd'),
    'ruckig_ei': _line_row('ruckig', 'ei'),
    'platform_quintic_ei': _line_row('quintic', 'ei'),
    'blended_ei': _blended_row('ei'),
}
SHAPED_ROW_NOTES = {
    'ruckig_zv': 'Ruckig, jerk unbounded, ZV-shaped against the modes it excites, in segments',
    'ruckig_zvd': 'Ruckig, jerk unbounded, ZVD-shaped against the modes it excites, in '
                  'segments',
    'ruckig_ei': 'Ruckig, jerk unbounded, EI-shaped against the modes it excites, in segments',
    'platform_quintic_ei': 'platform straight, quintic, EI-shaped, in segments',
    'blended_ei': "toppra's blended arch, its s(t) EI-shaped (the centripetal part unshaped)",
}
