"""
The shortest duration of a move whose peak shaking force stays within a budget.

For a law that does not change with the duration T, the geometric path is fixed: velocities
scale as 1/T and the shaking force, purely dynamic, as 1/T^2 (doc/method.md, "Budget timing").
One plan then gives the duration in closed form, T = T0 sqrt(F0 / F), next to the closed-form
bounds of the velocity and torque limits (planner.duration_bounds).  A law that changes with
T (``com_shaped`` and ``platform_shaped``, shaped against the frame's modes) needs a root
search instead.
"""

from dataclasses import dataclass
import math

from delta_balance.planning.planner import duration_bounds, PATHS, plan_unchecked, SHAPED
from delta_balance.planning.sampling import as_positive, PlanningError
import numpy as np
from scipy.optimize import brentq

MAX_DURATION = 10.0  # s: a budget that needs a longer move is refused
REFERENCE_DURATION = 1.0  # s, the duration of the first plan, whose figures are scaled
GRID_ITERATIONS = 6  # re-plans until the sample grid of the scaled duration stops changing
AGREEMENT = 1e-9  # relative: a plan whose figures ask for its own duration to this is final
SEARCH_TOLERANCE = 1e-12  # relative duration tolerance of the root search
LIMIT_MARGIN = 1e-9  # relative: a joint limit's own bound would meet it to rounding only
# Profiles whose law changes with the duration, timed by a root search: the frame-shaped law
# of either path.
SEARCHED_PROFILES = frozenset(f'{path}_{SHAPED}' for path in PATHS)
FORCE_LIMIT = 'max_shaking_force'


@dataclass(frozen=True)
class BudgetTiming:
    """
    The shortest duration of a move under a budget, and which limit sets it.

    ``durations`` holds the shortest duration, s, that each limit allows on its own:
    'max_shaking_force', 'joints.velocity_max' and 'joints.torque_max'; ``binding`` is the
    key of the largest, which is ``duration``.
    """

    duration: float
    binding: str
    durations: dict


def force_duration(plan, max_shaking_force):
    """T0 sqrt(F0 / F): the duration at which the plan's path peaks at ``max_shaking_force``."""
    return plan.duration * math.sqrt(plan.peak_shaking_force / max_shaking_force)


def budget_timing(robot, start, goal, max_shaking_force, payload=0.0,
                  profile='com_bangbang', rate=1000.0):
    """
    Time the move from ``start`` to ``goal`` as briefly as ``max_shaking_force`` (N) allows.

    The plan's peak force is taken over its samples, so the scaling is re-done on the sample
    grid of the scaled duration until the plan asks for its own duration: it then peaks at
    the budget to rounding, unless a joint limit binds.  (A bang-bang sample on the switch
    can take either sign of acceleration from one grid to the next: the shortest duration
    tried that kept its own limits is returned.)
    """
    force = as_positive('max_shaking_force', max_shaking_force)
    if profile in SEARCHED_PROFILES:
        return _searched_timing(robot, start, goal, force, payload, profile, rate)
    duration, passing = REFERENCE_DURATION, {}
    for _ in range(GRID_ITERATIONS):
        plan = plan_unchecked(robot, start, goal, duration, payload, profile, rate)
        _check_moves(plan, start, goal)
        durations = _limit_durations(robot, plan, profile)
        durations[FORCE_LIMIT] = force_duration(plan, force)
        needed = max(durations.values())
        _check_duration(needed, durations, force, profile)
        if needed <= duration * (1.0 + AGREEMENT):
            passing[duration] = durations
        if abs(needed - duration) <= AGREEMENT * duration:
            break
        duration = needed
    if not passing:  # every grid tried wanted a little more than it had: take the most
        passing[max(duration, needed)] = durations
    duration = min(passing)
    durations = passing[duration]
    return BudgetTiming(float(duration), max(durations, key=durations.get), durations)


def searched_duration(peak_at, max_shaking_force, guess):
    """
    Return the shortest duration T with ``peak_at(T)`` <= ``max_shaking_force``, by brentq.

    For a law that changes with T.  The root is bracketed from ``guess`` (s) by steps of
    x1.25, assuming the peak falls as the move slows; PlanningError past MAX_DURATION.
    """
    def excess(duration):
        return peak_at(duration) - max_shaking_force

    high = min(guess, MAX_DURATION)
    while excess(high) > 0.0:
        if high >= MAX_DURATION:
            raise PlanningError(f'no duration up to MAX_DURATION = {MAX_DURATION:g} s keeps the '
                                f'peak shaking force <= max_shaking_force = '
                                f'{max_shaking_force:g} N')
        high = min(high * 1.25, MAX_DURATION)
    low = high / 1.25
    while excess(low) <= 0.0:  # ends: the peak of a move grows without bound as T -> 0
        high, low = low, low / 1.25
    return brentq(excess, low, high, xtol=SEARCH_TOLERANCE * high, rtol=SEARCH_TOLERANCE)


def _searched_timing(robot, start, goal, force, payload, profile, rate):
    def plan_at(duration):
        return plan_unchecked(robot, start, goal, duration, payload, profile, rate)

    reference = plan_at(REFERENCE_DURATION)
    _check_moves(reference, start, goal)
    found = searched_duration(lambda duration: plan_at(duration).peak_shaking_force, force,
                              force_duration(reference, force))
    duration = found
    for _ in range(GRID_ITERATIONS):  # the law changes with T: its limits are re-read at T
        durations = _limit_durations(robot, plan_at(duration), profile)
        durations[FORCE_LIMIT] = found
        needed = max(durations.values())
        _check_duration(needed, durations, force, profile)
        if needed <= duration * (1.0 + AGREEMENT):
            break
        duration = needed
    return BudgetTiming(float(duration), max(durations, key=durations.get), durations)


def _limit_durations(robot, plan, profile):
    bounds = duration_bounds(robot, plan)
    if bounds is None:
        raise PlanningError(f'no duration passes joints.torque_max = {robot.torque_max:g} N m: '
                            f'the {profile} move from {plan.platform_positions[0].tolist()} '
                            f'needs more torque than that at rest')
    return {limit: bound * (1.0 + LIMIT_MARGIN) for limit, bound in bounds.items()}


def _check_duration(duration, durations, force, profile):
    if duration > MAX_DURATION:
        binding = max(durations, key=durations.get)
        raise PlanningError(f'the {profile} move needs {duration:.4g} s to keep {binding} '
                            f'(max_shaking_force = {force:g} N), more than MAX_DURATION = '
                            f'{MAX_DURATION:g} s')


def _check_moves(plan, start, goal):
    if not plan.peak_shaking_force > 0.0:
        raise PlanningError(f'start {np.round(start, 6).tolist()} and goal '
                            f'{np.round(goal, 6).tolist()} m do not move the centre of mass: '
                            'a budget gives no duration')
