"""
The planner's entry point: a move planned for a duration, or for a shaking-force budget.

It sits above :mod:`planner`, which plans a move of a given duration, and :mod:`budget`,
which finds the shortest duration at a budget by planning with the planner.
"""

from delta_balance.model.kinematics import inverse_kinematics, UnreachableError
from delta_balance.planning.budget import budget_timing
from delta_balance.planning.planner import check_limits, plan_unchecked
from delta_balance.planning.sampling import as_point, PlanningError


def plan_move(robot, start, goal, duration=None, payload=0.0, profile='com_bangbang',
              rate=1000.0, max_shaking_force=None, jerk_max=None):
    """
    Plan a rest-to-rest move of the platform from ``start`` to ``goal`` in ``duration`` s.

    Samples are spaced by at most 1 / ``rate`` and include both ends.  The plan is checked
    against the robot's limits before it is returned (:class:`LimitError` otherwise).
    Instead of a duration, ``max_shaking_force`` (N) asks for the shortest duration whose
    peak shaking force stays within it and that keeps every limit (:mod:`budget`).  A
    ``*_shaped`` profile leaves every mode of ``robot.frame`` still, under ``jerk_max``
    (m/s^3 along the CoM's line) if given.
    """
    if (duration is None) == (max_shaking_force is None):
        raise PlanningError(f'give exactly one of duration ({duration!r}) and '
                            f'max_shaking_force ({max_shaking_force!r})')
    try:
        if max_shaking_force is not None:
            duration = budget_timing(robot, start, goal, max_shaking_force, payload, profile,
                                     rate).duration
        plan = plan_unchecked(robot, start, goal, duration, payload, profile, rate, jerk_max)
    except UnreachableError as error:
        for name, point in (('start', start), ('goal', goal)):
            try:
                inverse_kinematics(robot, as_point(name, point))
            except UnreachableError as end_error:
                raise PlanningError(f'{name}: {end_error}') from None
        raise PlanningError(f'the {profile} path leaves the workspace: {error}') from None
    check_limits(robot, plan)
    return plan
