"""The arch as one LP in 3-D: the CoM free inside the gate corridor (com_arch cycles)."""

from dataclasses import replace
import math

from delta_balance import PlanningError
from delta_balance.model.frame_response import frame_figures, peak_frame_reaction
from delta_balance.planning import shaped_arch as shaped_arch_module
from delta_balance.planning.arch import Arch, CornerPath, make_arch
from delta_balance.planning.com_arch import (_ArchLP, _per_axis, arch_corridor,
                                             ARCH_FORCE_TOLERANCE, com_arch, Corridor,
                                             CORRIDOR_TOLERANCE, force_cut_points,
                                             FORCE_CUT_STRIDE, knot_integrals, KNOTS)
from delta_balance.planning.pick_place import (BUDGET, CLEARANCE, frame_force, FRAME_MARGIN,
                                               LIFT, OBJECT_MASS, standard_cycle)
from delta_balance.planning.planner import check_limits, plan_platform_path
from delta_balance.planning.shaped_arch import PEAK_SLACK, shaped_arch, shortest_durations
from delta_balance.planning.topp import time_optimal_plan
import numpy as np
import pytest


@pytest.fixture(scope='module')
def cycle(com_arch_cycle):
    return com_arch_cycle


def test_the_knots_integrate_to_the_closed_form():
    """S'' = t on the knots (exact for a piecewise-linear S''): S' = t^2 / 2, S = t^3 / 6."""
    duration, knots = 0.3, 12
    t = np.linspace(0.0, duration, 97)
    accelerations, rates, positions = knot_integrals(t, duration, knots)
    values = np.linspace(0.0, duration, knots + 1)
    assert accelerations @ values == pytest.approx(t, abs=1e-15)
    assert rates @ values == pytest.approx(t ** 2 / 2.0, abs=1e-15)
    assert positions @ values == pytest.approx(t ** 3 / 6.0, abs=1e-15)
    assert positions @ np.ones(knots + 1) == pytest.approx(t ** 2 / 2.0, abs=1e-15)


def test_the_corridor_says_how_far_the_tool_is_outside():
    corridor = Corridor(np.array([0.0, 0.0, -1.0]), np.array([0.3, 0.0, -0.99]), 0.025, 0.005)
    tau = np.linspace(0.0, 1.0, 11)
    windows = corridor.windows(tau, 0.2)
    assert windows.sum(axis=1).tolist() == [3, 7, 3]  # the gates' instants in two windows
    points = np.tile([0.15, 0.0, -0.97], (11, 1))  # on the floor: -1 + 0.025 + 0.01 / 2
    points[0] = [0.008, 0.0, -1.0]  # 3 mm beyond the pick column's wall
    points[1] = [0.0, 0.0, -1.002]  # 2 mm below the pick
    points[5, 2] = -0.975  # 5 mm below the slanted floor
    points[6, 2] = -0.98  # 1 cm below the floor, as measured vertically
    points[10] = [0.3, 0.004, -0.99]  # at the place, inside its column
    outside, _ = corridor.outside(points, windows)
    expected = np.zeros(11)
    expected[[0, 1, 6]] = [0.003, 0.002, 0.01]
    expected[[2, 8, 9]] = np.hypot(0.15, 0.0) - 0.005  # in a column's window, out of it
    expected[5] = 0.005
    assert outside == pytest.approx(expected, abs=1e-12)


def test_the_windows_mirror_and_leave_the_ends_in_their_columns():
    """
    The windows mirror in time, the end in the place column's only, as the start in the pick's.

    On a grid coarser than the gate the end is the first sample after t2; it is below the
    floor by the lift, so in the floor's window it made every LP infeasible.  The windows
    end at the gates' instants, not at a sample near them: only a point at a gate is in two.
    """
    corridor = Corridor(np.array([0.0, 0.0, -1.0]), np.array([0.3, 0.0, -1.0]), 0.025, 0.005)
    windows = corridor.windows(np.linspace(0.0, 1.0, 97), 0.01)
    assert windows[:, 0].tolist() == [True, False, False]
    assert windows[:, -1].tolist() == [False, False, True]
    assert (windows[::-1, ::-1] == windows).all()
    assert windows.sum(axis=1).tolist() == [1, 95, 1]
    gates = corridor.windows(np.array([0.01, 1.0 - 0.01]), 0.01)
    assert gates.T.tolist() == [[True, True, False], [False, True, True]]


def test_a_round_cuts_every_broken_peak_and_thins_its_neighbours():
    """Two humps over the bound: both maxima are cut, their shoulders FORCE_CUT_STRIDE apart."""
    points = np.arange(40)
    norms = 1.0 + 0.1 * np.cos(2.0 * np.pi * (points - 7.0) / 20.0)  # maxima at 7 and 27
    cut = force_cut_points(norms, 1.05)
    broken = np.flatnonzero(norms > 1.05)
    assert {7, 27} <= set(cut) <= set(broken)
    assert set(cut) - {7, 27} == set(broken[broken % FORCE_CUT_STRIDE == 0])
    assert len(cut) < len(broken)
    assert force_cut_points(norms, 1.2).size == 0


def test_a_duration_decided_early_is_decided_as_the_converged_lp_decides_it(robot,
                                                                            monkeypatch):
    """
    Rounds stopped once a duration passes or fails agree with rounds run to the end.

    On either side of the shortest duration: the LP's peak they report is at most the least
    peak, and the plan of a passed one's motion keeps the force on the frame in the budget.
    The search starts from its own first guess, not the last arch's (other tests').
    """
    monkeypatch.setattr(shaped_arch_module, '_LAST_FACTORS', {})
    arch = make_arch(robot, *standard_cycle(robot), LIFT)
    problem = _ArchLP(robot, arch_corridor(arch, CLEARANCE), OBJECT_MASS, BUDGET,
                      robot.frame.residual_tolerance, 1000.0, None, 0.2)
    shortest = shortest_durations(problem, 0.0).durations
    verdicts = []
    for factor in (0.98, 0.995, 1.005, 1.02):
        decided = problem.solve(factor * shortest)
        converged = problem.solve(factor * shortest, decide=False)
        passed = converged.peaks[0] <= BUDGET * (1.0 + PEAK_SLACK)
        assert (decided.peaks[0] <= BUDGET * (1.0 + PEAK_SLACK)) == passed, factor
        # a lower bound, but for the tool linearised anew around the decided one's motion
        assert decided.peaks[0] <= converged.peaks[0] * (1.0 + 1e-4)
        if passed:  # the sampled plan of its motion, checked as com_arch checks it
            motion = decided.motion
            plan = plan_platform_path(robot, decided.t, motion.platform_positions,
                                      motion.platform_velocities, motion.platform_accelerations,
                                      OBJECT_MASS, 'com_arch', check=False)
            assert peak_frame_reaction(robot.frame, plan.t, plan.shaking_force,
                                       plan.moving_mass) <= BUDGET * (1.0 + FRAME_MARGIN)
        verdicts.append(passed)
    assert verdicts == [False, False, True, True]


def _carry_problem(robot):
    """Return the LP of the standard cycle's carry at the gate 0.2, from rest."""
    arch = make_arch(robot, *standard_cycle(robot), LIFT)
    return _ArchLP(robot, arch_corridor(arch, CLEARANCE), OBJECT_MASS, BUDGET,
                   robot.frame.residual_tolerance, 1000.0, None, 0.2)


def test_the_plans_samples_carry_the_knots_law_between_them(robot):
    """
    The LP's force on the frame at the samples is its S'' law's, sampled 20 times finer.

    The samples take the knots in, so the force is linear between them, as the frame's
    response takes it.  On a 1 kHz grid off the knots the law peaked 2-5 % above its samples.
    """
    problem = _carry_problem(robot)
    mass = problem.masses.total
    for factor in (1.25, 1.28):
        solution = problem.solve(factor * problem.rigid_durations, decide=False)
        duration = solution.durations[0]
        peaks = []
        for t in (solution.t, np.linspace(0.0, duration, 20 * len(solution.t))):
            acceleration = _per_axis(knot_integrals(t, duration, KNOTS)[0]) @ solution.values
            peaks.append(peak_frame_reaction(robot.frame, t, -mass * acceleration, mass))
        assert peaks[1] == pytest.approx(peaks[0], rel=1e-3)
        assert peaks[0] == pytest.approx(solution.peaks[0], rel=ARCH_FORCE_TOLERANCE)


def test_the_least_peak_falls_smoothly_with_the_duration(robot):
    """
    0.2 % longer, the least peak falls by 0.2-0.8 %, where the sample count steps too.

    Windows that ended at a sample near the gate, on samples off the knots, stepped it by
    1-5 % at some of the 1 kHz grid's steps: the duration search read a jump up as a fail.
    """
    problem = _carry_problem(robot)
    base = problem.rigid_durations
    for factors in (np.arange(1.276, 1.2861, 0.002), np.arange(1.296, 1.3041, 0.002)):
        peaks = np.array([problem.solve(factor * base, decide=False).peaks[0]
                          for factor in factors])
        slopes = np.diff(np.log(peaks)) / np.diff(np.log(factors))
        assert ((slopes > -4.0) & (slopes < -1.0)).all(), slopes


@pytest.mark.parametrize('ends, symmetric', [
    (((-0.1525, 0.0, -1.0), (0.1525, 0.0, -1.0)), True),  # the standard cycle's carry
    (((-0.15, -0.05, -1.0), (0.14, 0.04, -0.99)), False)])
def test_the_gate_searchs_plane_loses_nothing_where_it_is_one_of_symmetry(robot, ends, symmetric):
    """
    Reduction: the CoM kept in the vertical plane of its ends, as the gate search keeps it.

    The least peak at a duration is the 3-D LP's where that plane is a plane of symmetry
    (the frame's modes along x, y and z, the arch along x), and no less where it is not.
    """
    arch = Arch(np.array(ends[0]), np.array(ends[1]), LIFT)
    peaks = []
    for planar in (True, False):
        problem = _ArchLP(robot, arch_corridor(arch, CLEARANCE), OBJECT_MASS, BUDGET,
                          robot.frame.residual_tolerance, 1000.0, None, 0.2)
        problem.use_plane(planar)
        peaks.append(problem.solve(1.05 * problem.rigid_durations, decide=False).peaks[0])
    if symmetric:
        assert peaks[0] == pytest.approx(peaks[1], rel=2e-3)
    else:
        assert peaks[0] > peaks[1] * (1.0 + 2e-3)


def test_a_straight_corridor_gives_the_straight_arch_law(robot, monkeypatch):
    """
    Reduction: no lift and columns 0.2 mm wide leave the line pick -> place as the lowest path.

    The frame-still law on it is com_shaped's one segment (shaped_arch) on as many knots:
    rising off the line gains nothing, and the duration is the same to 1 %.
    """
    pick, place = np.array([-0.1525, 0.0, -1.0]), np.array([0.1525, 0.0, -1.0])
    plan, = com_arch(robot, Arch(pick, place, 1e-6), OBJECT_MASS, BUDGET, 2e-4, gate=0.01)
    monkeypatch.setattr(shaped_arch_module, 'ARCH_KNOTS', KNOTS)
    shaped, = shaped_arch(robot, [(pick, place)], OBJECT_MASS, BUDGET)
    assert plan.duration == pytest.approx(shaped.duration, rel=0.01)


def test_on_a_rigid_mount_it_is_faster_than_the_blended_arch(robot):
    """Free to choose its path in a corridor at least as wide, it beats toppra's fixed one."""
    rigid = replace(robot, frame=None)
    arch = make_arch(rigid, *standard_cycle(rigid), LIFT)
    plan, = com_arch(rigid, arch, OBJECT_MASS, BUDGET, CLEARANCE)
    blended = time_optimal_plan(rigid, CornerPath(arch.corners, CLEARANCE), OBJECT_MASS, BUDGET,
                                1000.0)
    assert plan.duration <= blended.duration
    assert plan.peak_shaking_force <= BUDGET * (1 + FRAME_MARGIN)
    check_limits(rigid, plan)


def test_the_cycle_keeps_the_corridor_the_budget_and_the_frame_still(robot, cycle):
    arch = make_arch(robot, *standard_cycle(robot), LIFT)
    for move, gate_path in ((cycle.carry, arch), (cycle.back, arch.backwards())):
        plan, = move.plans
        corridor = arch_corridor(gate_path, CLEARANCE)
        heights = np.minimum(gate_path.pick[2], gate_path.place[2])
        assert plan.platform_positions[:, 2].min() >= heights - CORRIDOR_TOLERANCE
        check_limits(robot, plan)
        # every sample in a window of the corridor: a column or above the floor
        in_column = [np.linalg.norm(plan.platform_positions[:, :2] - centre[:2], axis=1)
                     <= CLEARANCE + CORRIDOR_TOLERANCE for centre in (corridor.pick,
                                                                      corridor.place)]
        normal, bound = corridor.floor
        above = plan.platform_positions @ normal <= bound + CORRIDOR_TOLERANCE
        assert (in_column[0] | in_column[1] | above).all()
        assert in_column[0][0] and in_column[1][-1]
    assert cycle.frame_force <= BUDGET * (1 + FRAME_MARGIN)
    tolerance = robot.frame.residual_tolerance
    assert max(cycle.pick_residual, cycle.place_residual) <= tolerance * (1 + 1e-6)
    assert cycle.settle_time == 0.0
    assert cycle.cycles_per_minute >= 115.0


def test_the_compliant_simulator_keeps_the_budget_and_the_frame_still(robot, cycle):
    """
    Newton's law on PyBullet's compliant frame, one period from rest, against the model's.

    The arches are planned for the ringing that the repeated cycle starts them with; from
    rest the first period meets another ringing, and the force on the frame differs by what
    a residual within the tolerance adds (the model's from rest, not the budget, is the
    reference here).
    """
    from delta_balance.sim.pick_place import simulate_cycle

    run = simulate_cycle(robot, cycle, frame=robot.frame)
    predicted = frame_force(robot.frame, cycle.timed_plans(1), cycle.cycle_time)
    assert predicted * 0.99 <= run.peak_shaking_force <= predicted * 1.005
    assert run.worst_residual <= 1.5 * robot.frame.residual_tolerance


def test_the_compliant_simulators_steady_cycle_keeps_the_budget(robot, cycle):
    """The last of SIM_PERIODS periods from rest: the steady cycle the arches are planned for."""
    from delta_balance.commands.cycle import SIM_PERIODS
    from delta_balance.sim.pick_place import simulate_cycle

    run = simulate_cycle(robot, cycle, frame=robot.frame, periods=SIM_PERIODS)
    assert run.peak_shaking_force == pytest.approx(cycle.frame_force, rel=0.01)
    assert run.peak_shaking_force <= BUDGET * 1.01
    assert run.worst_residual <= 1.5 * robot.frame.residual_tolerance


def test_a_corridor_narrower_than_its_margin_is_refused(robot):
    arch = make_arch(robot, *standard_cycle(robot), LIFT)
    with pytest.raises(PlanningError, match='clearance'):
        com_arch(robot, arch, OBJECT_MASS, BUDGET, 1e-5)


def test_a_moving_column_is_the_static_one_in_its_objects_frame():
    """
    Closed form: a point that rides with a belt stays as far outside its column as at rest.

    The cuts' bounds h0 + h1 T put the wall where the object has moved to at any duration T.
    """
    velocity = np.array([0.0, 0.4, 0.0])
    static = Corridor(np.array([0.0, 0.0, -1.0]), np.array([0.3, 0.0, -1.0]), 0.025, 0.005)
    moving = replace(static, place_velocity=velocity)
    tau, duration = np.linspace(0.85, 1.0, 9), 0.2
    points = np.tile([0.308, 0.0, -0.995], (len(tau), 1))  # 3 mm outside the place column
    drifts = moving.drifts(tau, duration)
    assert drifts[1] == pytest.approx(np.outer((tau - 1.0) * duration, velocity))
    windows = moving.windows(tau, 0.2)
    riding = points + drifts[1]
    assert moving.outside(riding, windows, drifts=drifts)[0] == pytest.approx(
        static.outside(points, windows)[0], abs=1e-12)
    _, normals, bounds = moving.cuts(riding, windows, tau, duration)
    for later in (duration, 1.5 * duration):  # the cut, moved with the object: 3 mm off
        at = riding + moving.drifts(tau, later)[1] - drifts[1]
        assert np.einsum('rd,rd->r', normals, at) - (bounds[:, 0] + bounds[:, 1] * later) \
            == pytest.approx(0.003 + 1e-4, abs=1e-9)  # its wall WALL_MARGIN in


@pytest.mark.parametrize('speed', [0.1, 0.5])
def test_an_arch_onto_a_belt_meets_its_object_at_its_velocity(robot, speed):
    """
    The way back to a pick on a belt along y, and the carry off it: checked on the samples.

    It ends at the pick with the belt's velocity (the samples' own derivative, not the
    plan's velocities), below the lift it keeps within the clearance of its moving object,
    and it leaves the frame within its residual tolerance, the force on it in the budget.
    """
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, speed, 0.0])
    back, = com_arch(robot, make_arch(robot, place, pick, LIFT, None, velocity), 0.0, BUDGET,
                     CLEARANCE)
    carry, = com_arch(robot, make_arch(robot, pick, place, LIFT, velocity, None), OBJECT_MASS,
                      BUDGET, CLEARANCE)
    for plan, at_pick in ((back, -1), (carry, 0)):
        positions, t = plan.platform_positions, plan.t
        assert positions[at_pick] == pytest.approx(pick, abs=1e-9)
        rates = np.gradient(positions, t, axis=0, edge_order=2)
        assert rates[at_pick] == pytest.approx(velocity, abs=2e-3)  # m/s
        assert positions[-1 - at_pick] == pytest.approx(place, abs=1e-9)
        assert np.linalg.norm(rates[-1 - at_pick]) < 2e-3
        low = (positions[:, 2] < pick[2] + LIFT - 1e-6) & ((t < plan.duration / 2) == (
            at_pick == 0))
        riding = pick + np.outer(t - t[at_pick], velocity)
        assert np.linalg.norm((positions - riding)[low, :2], axis=1).max() <= \
            CLEARANCE + CORRIDOR_TOLERANCE
        worst = frame_figures(robot.frame, t, plan.shaking_force)[
            'frame_worst_residual_amplitude']
        assert worst <= robot.frame.residual_tolerance * (1.0 + 1e-3)
        assert peak_frame_reaction(robot.frame, t, plan.shaking_force, plan.moving_mass) <= \
            BUDGET * (1.0 + FRAME_MARGIN)
        check_limits(robot, plan)


def test_a_belt_that_is_not_level_or_finite_is_refused(robot):
    pick, place = standard_cycle(robot)
    for velocity, reason in (((0.0, 0.1, 0.05), 'horizontally'),
                             ((0.0, math.nan, 0.0), 'finite'), ((0.1, 0.2), 'three numbers')):
        with pytest.raises(PlanningError, match=reason):
            make_arch(robot, pick, place, LIFT, velocity)
