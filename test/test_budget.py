"""Planning to a shaking-force budget: the shortest duration, the binding limit, refusals."""

from dataclasses import replace
import math

from delta_balance import plan_move, PlanningError
from delta_balance.planning.budget import budget_timing, MAX_DURATION, searched_duration
from delta_balance.planning.paper import PAPER_MOVE
from delta_balance.planning.planner import LimitError, plan_unchecked
import numpy as np
import pytest
from scipy.optimize import brentq

START, GOAL = PAPER_MOVE.start, PAPER_MOVE.goal


@pytest.mark.parametrize('payload', [0.0, 4.0])
@pytest.mark.parametrize('force', [1000.0, 2000.0])
def test_com_bangbang_takes_the_bangbang_duration(robot, payload, force):
    plan = plan_move(robot, START, GOAL, payload=payload, max_shaking_force=force)
    displacement = np.linalg.norm(plan.com_positions[-1] - plan.com_positions[0])
    assert plan.duration == pytest.approx(2 * math.sqrt(plan.moving_mass * displacement / force),
                                          rel=1e-12)
    assert plan.peak_shaking_force == pytest.approx(force, rel=1e-9)


@pytest.mark.parametrize('profile', ['platform_quintic', 'platform_bangbang', 'com_quintic'])
def test_the_duration_is_the_root_of_the_peak_force(robot, profile):
    """The closed form against a root search over plan_move's own peaks."""
    force = 2000.0
    plan = plan_move(robot, START, GOAL, payload=4.0, profile=profile, max_shaking_force=force)
    assert plan.peak_shaking_force == pytest.approx(force, rel=1e-9)

    def excess(duration):
        return plan_unchecked(robot, START, GOAL, duration, 4.0, profile, 1000.0) \
            .peak_shaking_force - force

    assert plan.duration == pytest.approx(brentq(excess, 0.1, 1.0, rtol=1e-12), rel=1e-5)
    assert excess(plan.duration * (1 - 1e-4)) > 0.0


def test_the_timing_names_the_force_budget_when_it_binds(robot):
    timing = budget_timing(robot, START, GOAL, 1000.0, 4.0, 'platform_quintic')
    assert timing.binding == 'max_shaking_force'
    assert timing.duration == pytest.approx(max(timing.durations.values()), rel=1e-9)
    assert set(timing.durations) == {'max_shaking_force', 'joints.velocity_max',
                                     'joints.torque_max'}


@pytest.mark.parametrize('limit, changes', [
    ('joints.torque_max', {'torque_max': 900.0}),
    ('joints.velocity_max', {'velocity_max': 3.0}),
])
def test_a_joint_limit_that_binds_is_named_and_kept(robot, limit, changes):
    weak = replace(robot, **changes)
    force = 20000.0  # far above what the limits allow
    timing = budget_timing(weak, START, GOAL, force, 0.0, 'com_bangbang')
    assert timing.binding == limit
    plan = plan_move(weak, START, GOAL, max_shaking_force=force)
    assert plan.duration == timing.duration
    assert plan.peak_shaking_force < force
    with pytest.raises(LimitError) as refused:
        plan_move(weak, START, GOAL, timing.duration * (1 - 1e-6))
    assert refused.value.limit == limit


def test_positional_calls_still_plan_a_duration(robot):
    plan = plan_move(robot, START, GOAL, 0.2, 4.0, 'platform_quintic', 500.0)
    assert plan.duration == 0.2 and plan.payload == 4.0 and len(plan.t) == 101


@pytest.mark.parametrize('kwargs, words', [
    ({}, 'exactly one of duration'),
    ({'duration': 0.2, 'max_shaking_force': 1000.0}, 'exactly one of duration'),
    ({'max_shaking_force': 0.0}, 'max_shaking_force 0.0 must be'),
    ({'max_shaking_force': -5.0}, 'max_shaking_force -5.0 must be'),
    ({'max_shaking_force': math.nan}, 'max_shaking_force nan must be'),
    ({'max_shaking_force': math.inf}, 'max_shaking_force inf must be'),
    ({'max_shaking_force': True}, 'max_shaking_force True must be'),
    ({'max_shaking_force': 1e-3}, 'MAX_DURATION = 10 s'),
])
def test_refusals(robot, kwargs, words):
    with pytest.raises(PlanningError, match=words):
        plan_move(robot, START, GOAL, **kwargs)


def test_a_move_that_does_not_move_is_refused(robot):
    with pytest.raises(PlanningError, match='do not move the centre of mass'):
        plan_move(robot, START, START, max_shaking_force=1000.0)


def test_a_robot_too_weak_to_stand_still_is_refused(robot):
    with pytest.raises(PlanningError, match='no duration passes joints.torque_max'):
        plan_move(replace(robot, torque_max=1.0), START, GOAL, max_shaking_force=1000.0)


def test_an_unreachable_goal_is_refused_by_name(robot):
    with pytest.raises(PlanningError, match='goal'):
        plan_move(robot, START, (3.0, 0.0, -1.0), max_shaking_force=1000.0)


@pytest.mark.parametrize('power', [2.0, 3.0])
def test_the_search_of_a_law_that_changes_with_the_duration(power):
    """The shaped laws' search, with stand-in peaks A / T^p: the root is (A / F)^(1 / p)."""
    def peak_at(duration):
        return 40.0 / duration ** power

    for guess in (0.01, 0.2, 5.0):
        found = searched_duration(peak_at, 1000.0, guess)
        assert found == pytest.approx((40.0 / 1000.0) ** (1 / power), rel=1e-9)
    with pytest.raises(PlanningError, match='MAX_DURATION'):
        searched_duration(peak_at, 40.0 / (2 * MAX_DURATION) ** power, 0.1)


def test_the_searched_timing_agrees_with_the_closed_form(robot, monkeypatch):
    """The shaped laws' route (a root search) on a law that scales: the closed form's answer."""
    from delta_balance.planning import budget

    closed = budget_timing(robot, START, GOAL, 1000.0, 4.0, 'platform_quintic')
    monkeypatch.setattr(budget, 'SEARCHED_PROFILES', frozenset({'platform_quintic'}))
    searched = budget_timing(robot, START, GOAL, 1000.0, 4.0, 'platform_quintic')
    assert searched.binding == closed.binding == 'max_shaking_force'
    assert searched.duration == pytest.approx(closed.duration, rel=1e-6)


@pytest.mark.parametrize('profile', ['com_shaped', 'platform_shaped'])
def test_a_shaped_law_of_either_path_peaks_at_the_budget(robot, profile):
    """Its law changes with the duration: a closed-form scaling from one plan misses it."""
    plan = plan_move(robot, START, GOAL, profile=profile, max_shaking_force=1500.0)
    assert plan.peak_shaking_force == pytest.approx(1500.0, rel=1e-8)
