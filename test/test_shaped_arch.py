"""The arch shaped as one LP with the force on the frame inside it (com_shaped cycles)."""

from dataclasses import replace
from types import SimpleNamespace

from delta_balance import PlanningError
from delta_balance.model.frame import FrameMode
from delta_balance.model.frame_response import (axis_reaction_basis, frame_figures, frame_reaction,
                                                frame_reaction_basis, FrameState,
                                                free_force_bound, free_response,
                                                modal_response, peak_frame_reaction,
                                                with_midpoints)
from delta_balance.planning import shaped_arch as shaped_arch_module
from delta_balance.planning.arch import make_arch
from delta_balance.planning.pick_place import (frame_force, FRAME_MARGIN, pick_place_timeline,
                                               plan_cycle, plan_pick_place, ringing_after,
                                               standard_cycle)
from delta_balance.planning.planner import check_limits, join_plans
from delta_balance.planning.shaped_arch import (keep_latest, KEPT_KEYS, load_lp, run_lp,
                                                SCALE_TOLERANCE, SERVO_MARGIN, shaped_arch,
                                                shortest_durations)
import highspy
import numpy as np
import pytest
from scipy.optimize import linprog

FORCE = 1000.0
LIFT = 0.025
OBJECT = 2.0


@pytest.fixture(scope='module')
def arch(robot):
    return make_arch(robot, *standard_cycle(robot), LIFT)


@pytest.fixture(scope='module')
def carry(robot, arch):
    return shaped_arch(robot, arch.segments, OBJECT, FORCE)


def frame_peak(robot, plans, ringing=None):
    joined = join_plans(plans)
    return peak_frame_reaction(robot.frame, joined.t, joined.shaking_force, joined.moving_mass,
                               ringing)


def test_the_basis_reaction_is_frame_reaction_column_by_column(robot):
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 0.3, 50))
    forces = rng.normal(size=(50, 3, 4)) * 300.0
    basis = frame_reaction_basis(robot.frame, t, forces, 27.5)
    for column in range(4):
        np.testing.assert_allclose(basis[:, :, column],
                                   frame_reaction(robot.frame, t, forces[:, :, column], 27.5),
                                   rtol=0.0, atol=1e-9)


def test_the_basis_at_the_midpoints_is_frame_reaction_on_the_refined_grid(robot):
    # two routes to the same response: half a hold step from each sample, and the whole
    # propagation over the samples and midpoints together
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0.0, 0.3, 60))
    forces = rng.normal(size=(60, 3, 3)) * 300.0
    basis = frame_reaction_basis(robot.frame, t, forces, 27.5, midpoints=True)
    fine_t, fine_forces = with_midpoints(t, forces)
    for column in range(3):
        np.testing.assert_allclose(basis[:, :, column], frame_reaction(
            robot.frame, fine_t, fine_forces[:, :, column], 27.5), rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('midpoints', [False, True])
def test_the_axis_basis_is_frame_reaction_of_each_series_along_each_axis(robot, midpoints):
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(0.0, 0.3, 40))
    series = rng.normal(size=(40, 3)) * 300.0
    basis = axis_reaction_basis(robot.frame, t, series, 27.5, midpoints=midpoints)
    fine_t, fine_series = with_midpoints(t, series) if midpoints else (t, series)
    for column in range(9):
        force = np.zeros((len(fine_t), 3))
        force[:, column % 3] = fine_series[:, column // 3]
        np.testing.assert_allclose(basis[:, :, column],
                                   frame_reaction(robot.frame, fine_t, force, 27.5),
                                   rtol=0.0, atol=1e-9)


def test_the_peak_between_samples_is_seen(robot):
    # a 100 Hz mode rung by a force step at 1 kHz: its swing peaks between samples; the
    # midpoints come nearer to the peak of a 16 times finer grid than the samples do, and
    # no grid sees more than the finest
    frame = replace(robot.frame, modes=(FrameMode(np.array([1.0, 0.0, 0.0]), 100.0, 0.01,
                                                  300.0),))
    t = np.arange(0.0, 0.1, 1e-3)
    force = np.zeros((len(t), 3))
    force[3:, 0] = 800.0
    samples = np.linalg.norm(frame_reaction(frame, t, force, 30.0), axis=1).max()
    fine = (t, force, np.full(len(t), 30.0))
    for _ in range(4):
        fine = with_midpoints(*fine)
    finest = np.linalg.norm(frame_reaction(frame, *fine), axis=1).max()
    between = peak_frame_reaction(frame, t, force, 30.0)
    assert samples < between <= finest * (1.0 + 1e-12)
    assert finest - between < 0.5 * (finest - samples)


def test_the_free_response_is_the_damped_sine_of_each_mode(robot):
    # x = A e^(-zeta w t) sin(w_d t + phi) through x(0) = 1e-4 m, x'(0) = 0
    frame = robot.frame
    t = np.linspace(0.0, 0.2, 201)
    response = free_response(frame, t, FrameState(np.full(3, 1e-4), np.zeros(3)))
    for index, mode in enumerate(frame.modes):
        decay, damped = mode.damping * mode.omega, mode.damped_omega
        phase = np.arctan2(damped, decay)
        amplitude = 1e-4 / np.sin(phase)
        expected = amplitude * np.exp(-decay * t) * np.sin(damped * t + phase)
        np.testing.assert_allclose(response.displacements[:, index], expected, atol=1e-15)


def test_ringing_carried_over_is_the_rest_of_the_response(robot):
    """A force history cut in two: the second half from the first's end state is the same."""
    frame = robot.frame
    t = np.linspace(0.0, 0.3, 301)
    force = np.zeros((301, 3))
    force[:120] = np.random.default_rng(0).normal(size=(120, 3)) * 500.0
    whole = frame_reaction(frame, t, force, 27.5)
    first = modal_response(frame, t[:151], force[:151])
    second = frame_reaction(frame, t[150:], force[150:], 27.5, first.end_state)
    np.testing.assert_allclose(second, whole[150:], rtol=0.0, atol=1e-9)


def test_the_arch_keeps_the_force_on_the_frame_and_leaves_it_still(robot, carry):
    """The exact check on the sampled plans, independent of the LP's knots and cuts."""
    joined = join_plans(carry)
    figures = frame_figures(robot.frame, joined.t, joined.shaking_force)
    assert figures['frame_worst_residual_amplitude'] <= robot.frame.residual_tolerance * (
        1 + 1e-6)
    peak = frame_peak(robot, carry)
    assert FORCE * 0.99 <= peak <= FORCE * (1 + FRAME_MARGIN)
    for plan in carry:
        check_limits(robot, plan)
    # three rest-to-rest segments on the gate path's corners
    assert len(carry) == 3
    for plan in carry:
        assert np.abs(plan.platform_velocities[[0, -1]]).max() < 1e-9
    np.testing.assert_allclose(carry[-1].platform_positions[-1],
                               standard_cycle(robot)[1], atol=1e-9)


def test_the_rigid_shaking_force_may_pass_the_budget_where_the_frame_gives_way(robot, carry):
    # what the budget on the frame buys over a rigid-base budget: the base moves with the push
    assert max(plan.peak_shaking_force for plan in carry) > FORCE * 1.02


def test_without_modes_to_shape_the_law_is_the_bangbang(robot, arch):
    """
    Reduction: a frame too heavy to move and a tolerance that never binds.

    The force on the frame is then the rigid shaking force, and the least-time law under a
    force bound is the bang-bang: each segment takes 2 sqrt(M |dS| / F) and peaks at 4,
    up to the ramp over one knot that a piecewise-linear sigma'' needs at the switch.
    """
    heavy = [replace(mode, modal_mass=1e9) for mode in robot.frame.modes]
    still = replace(robot, frame=replace(robot.frame, modes=tuple(heavy),
                                         residual_tolerance=1.0))
    plans = shaped_arch(still, arch.segments, OBJECT, FORCE)
    for plan in plans:
        length = np.linalg.norm(plan.com_positions[-1] - plan.com_positions[0])
        bangbang = 2.0 * np.sqrt(plan.moving_mass * length / FORCE)
        assert bangbang <= plan.duration <= bangbang * 1.05
        assert plan.peak_shaking_force == pytest.approx(FORCE * (1 - SERVO_MARGIN), rel=2e-3)


def test_the_ringing_it_starts_with_counts(robot, arch, carry):
    """Planned with the ringing of the arch before, it keeps the budget; from rest it may not."""
    back = shaped_arch(robot, arch.backwards().segments, 0.0, FORCE)
    ringing = ringing_after(robot.frame, [(0.0, join_plans(back))],
                            sum(plan.duration for plan in back) + 0.05)
    planned = shaped_arch(robot, arch.segments, OBJECT, FORCE, ringing=ringing)
    assert frame_peak(robot, planned, ringing) <= FORCE * (1 + FRAME_MARGIN)
    assert frame_peak(robot, carry, ringing) > FORCE * (1 + FRAME_MARGIN)


def test_a_joint_limit_lengthens_the_arch_until_it_holds(robot, arch, carry):
    fastest = max(np.abs(plan.joint_velocities).max() for plan in carry)
    slow = replace(robot, velocity_max=0.8 * fastest)
    plans = shaped_arch(slow, arch.segments, OBJECT, FORCE)
    for plan in plans:
        check_limits(slow, plan)
    assert sum(plan.duration for plan in plans) > sum(plan.duration for plan in carry)


def test_a_budget_no_arch_can_keep_is_refused(robot, arch):
    with pytest.raises(PlanningError, match=r'to keep the force on the frame <= 0.1 N, more '
                       'than MAX_DURATION = 10 s'):
        shaped_arch(robot, arch.segments, OBJECT, 0.1)


def test_a_pick_and_place_chained_on_the_ringing_before_keeps_the_budget(robot):
    pick, place = standard_cycle(robot)
    first = plan_pick_place(robot, place, pick + [0.02, 0.03, 0.0], place, LIFT, OBJECT, FORCE,
                            'com_shaped')
    ringing = first.ringing_at_end(robot.frame)
    second = plan_pick_place(robot, place, pick - [0.03, 0.01, 0.01], place + [0.0, 0.04, 0.0],
                             LIFT, OBJECT, FORCE, 'com_shaped', ringing=ringing)
    assert second.ringing is ringing
    assert second.frame_force <= FORCE * (1 + FRAME_MARGIN)
    # the two run back to back from rest: the frame sees what each was planned for
    timeline = [(start, plan) for start, plan in pick_place_timeline(first, 1)[0]]
    timeline += [(first.duration + start, plan)
                 for start, plan in pick_place_timeline(second, 1)[0]]
    both = frame_force(robot.frame, timeline, first.duration + second.duration)
    assert both == pytest.approx(max(first.frame_force, second.frame_force), rel=1e-5)


def test_the_standard_cycle_runs_faster_than_the_segments_timed_to_a_rigid_budget(robot):
    pick, place = standard_cycle(robot)
    arch_row = plan_cycle(robot, pick, place, LIFT, OBJECT, FORCE, 'com_shaped')
    segments = plan_cycle(robot, pick, place, LIFT, OBJECT, FORCE, 'com_shaped_segments')
    assert arch_row.settle_time == 0.0 and segments.settle_time == 0.0
    assert arch_row.cycles_per_minute > 1.05 * segments.cycles_per_minute
    assert arch_row.frame_force <= FORCE * (1 + FRAME_MARGIN)
    assert segments.frame_force <= FORCE * 1.0001


def test_the_compliant_simulator_keeps_the_budget_and_the_frame_still(robot):
    """
    Newton's law on the simulator: the steady com_shaped cycle on PyBullet's frame.

    The last of SIM_PERIODS from rest, as `cycle --sim` measures it (the start from rest has
    died out), against the model's force on the frame over the same periods, at the samples
    and halfway between them, where a simulator's step reports its constraint force.
    """
    from delta_balance.commands.cycle import SIM_PERIODS
    from delta_balance.planning.pick_place import shaking_timeline
    from delta_balance.sim.pick_place import simulate_cycle

    cycle = plan_cycle(robot, *standard_cycle(robot), LIFT, OBJECT, FORCE, 'com_shaped')
    run = simulate_cycle(robot, cycle, frame=robot.frame, periods=SIM_PERIODS)
    t, force, mass = with_midpoints(*shaking_timeline(cycle.timed_plans(SIM_PERIODS),
                                                      SIM_PERIODS * cycle.cycle_time))
    model = np.linalg.norm(frame_reaction(robot.frame, t, force, mass), axis=1)
    predicted = model[t >= (SIM_PERIODS - 1) * cycle.cycle_time].max()
    # the steady cycle of the repeated plan, as the single plan's check has it
    assert predicted <= FORCE * (1.0 + FRAME_MARGIN)
    # PyBullet's servo and stepped frame add up to about 1 % where sigma'' turns fast
    assert run.peak_shaking_force <= FORCE * 1.01
    assert run.worst_residual <= 1.5 * robot.frame.residual_tolerance


def test_an_arch_on_a_frame_mode_of_any_direction(robot, arch):
    """A mode tilted off the axes couples the lift's and the transfer's forces: still checked."""
    tilted = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
    modes = (FrameMode(tilted, 22.0, 0.02, 400.0),)
    frame = replace(robot.frame, modes=modes)
    plans = shaped_arch(replace(robot, frame=frame), arch.segments, OBJECT, FORCE)
    joined = join_plans(plans)
    assert frame_figures(frame, joined.t, joined.shaking_force)[
        'frame_worst_residual_amplitude'] <= frame.residual_tolerance * (1 + 1e-6)
    assert np.linalg.norm(frame_reaction(frame, joined.t, joined.shaking_force,
                                         joined.moving_mass), axis=1).max() <= FORCE * 1.005


def test_the_free_ringing_force_bound_holds_and_is_tight(robot):
    """The push of a freely ringing frame on a robot at rest: its bound against frame_reaction."""
    frame = robot.frame
    for state in (FrameState(np.array([4e-5, 0.0, 0.0]), np.zeros(3)),
                  FrameState(np.zeros(3), np.array([0.0, 0.0, 3e-3])),
                  FrameState(np.array([2e-5, 1e-5, -1e-5]), np.array([1e-3, -2e-3, 4e-3]))):
        t = np.linspace(0.0, 0.2, 2001)
        push = np.linalg.norm(frame_reaction(frame, t, np.zeros((len(t), 3)), 27.5, state),
                              axis=1)
        bound = free_force_bound(frame, state, 27.5)
        assert push.max() <= bound
        if np.count_nonzero(state.displacements) + np.count_nonzero(state.velocities) == 1:
            assert push.max() >= 0.9 * bound  # one mode: the bound is its peak


class JumpingPeak:
    """An arch's LP whose least peak falls as T^-2, and 6 % lower past a jump (a band grid)."""

    def __init__(self, jump):
        self.budget = self.asked = 1000.0
        self.rigid_durations, self.payload = np.array([0.2]), 0.0
        self.jump, self.solves = jump, 0

    def solve(self, durations):
        self.solves += 1
        factor = durations[0] / self.rigid_durations[0]
        peak = self.budget * (1.1 / factor) ** 2 * (1.0 if factor >= self.jump else 1.06)
        return SimpleNamespace(durations=np.asarray(durations, dtype=float),
                               peaks=np.array([peak]))


def test_one_segment_s_search_brackets_a_jump_of_its_peak(monkeypatch):
    """The secant alone steps over the jump and back (25 LPs); the bracket ends at it."""
    monkeypatch.setattr(shaped_arch_module, '_LAST_FACTORS', {})
    problem = JumpingPeak(jump=1.12)
    found = shortest_durations(problem, 0.0).durations[0] / problem.rigid_durations[0]
    assert problem.jump <= found <= problem.jump * (1.0 + SCALE_TOLERANCE)
    assert problem.solves <= 12, problem.solves


def test_an_lp_stopped_at_the_iteration_limit_goes_on_from_its_basis(monkeypatch):
    """A solve cut off at SIMPLEX_ITERATIONS is finished from its basis: scipy's optimum."""
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(400, 8))
    matrix = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    cost = rng.normal(size=8)
    highs = highspy.Highs()
    highs.setOptionValue('output_flag', False)
    load_lp(highs, matrix, cost, 0, np.zeros(0), np.ones(len(matrix)), None)
    highs.run()
    iterations = highs.getInfo().simplex_iteration_count
    assert iterations >= 10
    optimum = linprog(cost, A_ub=matrix, b_ub=np.ones(len(matrix)), bounds=(None, None)).fun

    monkeypatch.setattr(shaped_arch_module, 'SIMPLEX_ITERATIONS', (iterations + 1) // 2 + 2)
    highs.clearSolver()
    x, basis = run_lp(highs)
    assert x is not None and basis is not None
    assert cost @ x == pytest.approx(optimum, rel=1e-9)
    monkeypatch.setattr(shaped_arch_module, 'SIMPLEX_ITERATIONS', iterations // 4)
    highs.clearSolver()
    assert run_lp(highs) == (None, None)  # two runs cut off: no solution


def test_a_cache_of_arches_alike_keeps_its_latest_keys():
    """A cell whose every object weighs differently does not grow the caches without end."""
    cache = {}
    for key in range(KEPT_KEYS + 5):
        keep_latest(cache, key, -key)
    keep_latest(cache, 5, 'again')  # used again: now the latest
    keep_latest(cache, 'new', 0)
    assert len(cache) == KEPT_KEYS
    assert list(cache)[:2] == [7, 8] and list(cache)[-2:] == [5, 'new']
    assert cache[5] == 'again' and cache[KEPT_KEYS + 4] == -(KEPT_KEYS + 4)


class InfeasibleIsland(JumpingPeak):
    """An LP whose peak falls as T^-2, without a solution on a band of long factors."""

    def __init__(self, island):
        super().__init__(jump=0.0)
        self.island = island

    def solve(self, durations):
        factor = durations[0] / self.rigid_durations[0]
        if self.island[0] <= factor <= self.island[1]:
            self.solves += 1
            return None
        return super().solve(durations)


def test_a_first_guess_without_a_solution_does_not_bracket_the_search(monkeypatch):
    """Started on the island (the last arch's factor), the search still finds 1.1."""
    problem = InfeasibleIsland((1.5, 1.6))
    monkeypatch.setattr(shaped_arch_module, '_LAST_FACTORS', {
        (type(problem).__name__, 1, problem.payload): np.array([1.55])})
    found = shortest_durations(problem, 0.0).durations[0] / problem.rigid_durations[0]
    assert 1.1 <= found <= 1.1 * (1.0 + SCALE_TOLERANCE)
