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


def ruckig_samples(trajectory, t):
    """Return (s, s', s'') of a one-axis Ruckig ``trajectory`` at times ``t``, (3, N)."""
    return np.array([[values[0] for values in trajectory.at_time(time)] for time in t]).T


def ruckig_budget_plan(robot, start, goal, max_shaking_force, max_jerk=math.inf, payload=0.0,
                       rate=1000.0, profile='ruckig'):
    """
    Plan the Ruckig move whose acceleration limit makes it peak at ``max_shaking_force`` (N).

    The peak grows with the acceleration limit until the jerk limit keeps the move from
    reaching it; then the fastest move is taken.  If that breaks a joint velocity or torque
    limit, the acceleration limit is lowered (brentq again) until the move keeps them.
    """
    force = as_positive('max_shaking_force', max_shaking_force)

    def plan(acceleration):
        return ruckig_plan(robot, start, goal, acceleration, max_jerk, payload, rate, profile,
                           check=False)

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
    return ruckig_plan(robot, start, goal, high, max_jerk, payload, rate, profile)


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
