"""
Straight platform moves timed by Ruckig (jerk-limited, time-optimal), held to a force budget.

This is how an industrial controller commands a Delta: the platform on a straight line,
its path coordinate limited in velocity, acceleration and jerk.  Ruckig has no shaking-force
limit, so the acceleration limit is searched (brentq) until the peak shaking force of the
point-mass model meets the budget; the jerk limit is the caller's (inf: none).
"""

import math

from delta_balance.planning.planner import duration_bounds, plan_platform_path
from delta_balance.planning.sampling import as_point, as_positive, PlanningError, sample_times
import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory
from scipy.optimize import brentq

MAX_SPEED = 100.0  # m/s, the path speed limit given to Ruckig: in effect none
ACCELERATION_RANGE = (1e-2, 1e4)  # m/s^2, where the acceleration limit is searched
SEARCH_TOLERANCE = 1e-10  # relative tolerance of the acceleration limit


def ruckig_plan(robot, start, goal, max_acceleration, max_jerk=math.inf, payload=0.0,
                rate=1000.0, profile='ruckig', check=True):
    """Plan the straight move ``start`` -> ``goal`` as Ruckig times it under these limits."""
    start, goal = as_point('start', start), as_point('goal', goal)
    length = float(np.linalg.norm(goal - start))
    if length == 0.0:
        raise PlanningError(f'start and goal {start.tolist()} m coincide: nothing to time')
    trajectory = ruckig_trajectory(length, max_acceleration, max_jerk, start, goal)
    t = sample_times(trajectory.duration, rate)
    along = ruckig_samples(trajectory, t).T  # (N, 3): s, s', s''
    direction = (goal - start) / length
    return plan_platform_path(robot, t, start + along[:, :1] * direction,
                              along[:, 1:2] * direction, along[:, 2:3] * direction, payload,
                              profile, check=check)


def ruckig_trajectory(length, max_acceleration, max_jerk=math.inf, start=None, goal=None):
    """Return Ruckig's rest-to-rest trajectory over ``length`` m (``start``, ``goal``: named)."""
    generator = InputParameter(1)
    generator.current_position, generator.target_position = [0.0], [length]
    generator.max_velocity, generator.max_acceleration = [MAX_SPEED], [max_acceleration]
    generator.max_jerk = [max_jerk]
    trajectory = Trajectory(1)
    result = Ruckig(1).calculate(generator, trajectory)
    if result != Result.Working:
        ends = '' if start is None else f' from {start.tolist()} to {goal.tolist()} m'
        raise PlanningError(f'Ruckig cannot time the move{ends}: {result}')
    return trajectory


def ruckig_state_plan(robot, start, start_velocity, goal, goal_velocity, max_acceleration,
                      max_jerk=math.inf, payload=0.0, rate=1000.0, profile='ruckig',
                      check=True):
    """
    Plan the move from ``start`` at ``start_velocity`` to ``goal`` at ``goal_velocity``.

    Ruckig times each axis under the same limits (m/s^2, m/s^3), the axes in step: a move
    onto a moving target (a belt's object) or off it.  The path is Ruckig's, not a line.
    """
    trajectory = ruckig_state_trajectory(start, start_velocity, goal, goal_velocity,
                                         max_acceleration, max_jerk)
    t = sample_times(trajectory.duration, rate)
    return plan_platform_path(robot, t, *state_samples(trajectory, t), payload, profile,
                              check=check)


def ruckig_state_trajectory(start, start_velocity, goal, goal_velocity, max_acceleration,
                            max_jerk=math.inf):
    """Return Ruckig's 3-axis trajectory between the two states (m, m/s) under the limits."""
    generator = InputParameter(3)
    generator.current_position, generator.current_velocity = list(start), list(start_velocity)
    generator.target_position, generator.target_velocity = list(goal), list(goal_velocity)
    generator.max_velocity = [MAX_SPEED] * 3
    generator.max_acceleration, generator.max_jerk = [max_acceleration] * 3, [max_jerk] * 3
    trajectory = Trajectory(3)
    result = Ruckig(3).calculate(generator, trajectory)
    if result != Result.Working:
        raise PlanningError(f'Ruckig cannot time the move from {np.round(start, 6).tolist()} m '
                            f'at {np.round(start_velocity, 6).tolist()} m/s to '
                            f'{np.round(goal, 6).tolist()} m at '
                            f'{np.round(goal_velocity, 6).tolist()} m/s: {result}')
    return trajectory


def timed_state_trajectory(start, start_velocity, goal, goal_velocity, duration):
    """Return the state move of :func:`ruckig_state_trajectory` whose limit makes it last so."""
    def excess(acceleration):
        return ruckig_state_trajectory(start, start_velocity, goal, goal_velocity,
                                       acceleration).duration - duration

    low, high = ACCELERATION_RANGE
    if excess(high) > 0.0 or excess(low) < 0.0:
        raise PlanningError(f'no state move lasts {duration:g} s with an acceleration limit in '
                            f'{ACCELERATION_RANGE} m/s^2')
    return ruckig_state_trajectory(start, start_velocity, goal, goal_velocity,
                                   brentq(excess, low, high, rtol=SEARCH_TOLERANCE))


def state_samples(trajectory, t):
    """Return the positions, velocities and accelerations of a 3-axis trajectory at t, (N, 3)."""
    return np.array([trajectory.at_time(time) for time in t]).transpose(1, 0, 2)


def ruckig_samples(trajectory, t):
    """Return (s, s', s'') of a one-axis Ruckig ``trajectory`` at times ``t``, (3, N)."""
    return np.array([[values[0] for values in trajectory.at_time(time)] for time in t]).T


def ruckig_budget_plan(robot, start, goal, max_shaking_force, max_jerk=math.inf, payload=0.0,
                       rate=1000.0, profile='ruckig', start_velocity=None, goal_velocity=None):
    """
    Plan the Ruckig move whose acceleration limit makes it peak at ``max_shaking_force`` (N).

    The peak grows with the acceleration limit until the jerk limit keeps the move from
    reaching it; then the fastest move is taken.  If that breaks a joint velocity or torque
    limit, the acceleration limit is lowered (brentq again) until the move keeps them.  With
    a ``start_velocity`` or a ``goal_velocity`` (m/s) the move is ruckig_state_plan's, else
    the straight line's.
    """
    force = as_positive('max_shaking_force', max_shaking_force)
    moving = start_velocity is not None or goal_velocity is not None
    velocities = [np.zeros(3) if velocity is None else velocity
                  for velocity in (start_velocity, goal_velocity)]

    def plan(acceleration, check=False):
        if moving:
            return ruckig_state_plan(robot, start, velocities[0], goal, velocities[1],
                                     acceleration, max_jerk, payload, rate, profile, check)
        return ruckig_plan(robot, start, goal, acceleration, max_jerk, payload, rate, profile,
                           check=check)

    def excess_force(acceleration):
        return plan(acceleration).peak_shaking_force / force - 1.0

    def excess_limits(acceleration):
        candidate = plan(acceleration)
        bounds = duration_bounds(robot, candidate)
        if bounds is None:
            raise PlanningError(f'no {profile} move from {np.round(start, 6).tolist()} m keeps '
                                f'joints.torque_max = {robot.torque_max:g} N m: the static '
                                'torque is above it')
        return max(bounds.values()) / candidate.duration - 1.0

    low, high = ACCELERATION_RANGE
    if moving:  # slower, the velocity would change over more than the move's length
        change = np.linalg.norm(velocities[1] - velocities[0]) ** 2 / (
            2.0 * max(np.linalg.norm(np.subtract(goal, start)), 1e-9))
        low = max(low, change)
    if excess_force(low) > 0.0:
        raise PlanningError(f'the {profile} move from {np.round(start, 6).tolist()} m shakes '
                            f'more than max_shaking_force = {force:g} N even at '
                            f'{low:g} m/s^2')
    if excess_force(high) > 0.0:
        high = _passing_root(excess_force, low, high)
    if excess_limits(high) > 0.0:
        if excess_limits(low) > 0.0:
            raise PlanningError(f'the {profile} move from {np.round(start, 6).tolist()} m '
                                f'breaks a joint limit even at {low:g} m/s^2')
        high = _passing_root(excess_limits, low, high)
    return plan(high, check=True)


def _passing_root(excess, low, high):
    """
    Return the largest acceleration found where ``excess`` <= 0, by brentq from [low, high].

    The sampled peaks jump where the sample count changes, so the root can sit on a step:
    brentq's answer is then nudged to the step's passing side.
    """
    root = brentq(excess, low, high, rtol=SEARCH_TOLERANCE)
    while excess(root) > 0.0:
        root *= 1.0 - 10.0 * SEARCH_TOLERANCE
    return root
