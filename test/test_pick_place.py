"""Arch moves and pick-and-place cycles at a shaking-force budget, and the light robot."""

from dataclasses import replace
import json
import math

from delta_balance import load_robot, plan_move, PlanningError, RobotDescriptionError
from delta_balance.model.description import config_directory
from delta_balance.model.frame_response import modal_response
from delta_balance.planning.arch import CornerPath, distance_to_polyline, make_arch
from delta_balance.planning.jerk_limited import ruckig_budget_plan
from delta_balance.planning.paper import PAPER_MOVE
from delta_balance.planning.pick_place import (BUDGET, BUDGET_TOLERANCE, frame_force,
                                               FRAME_MARGIN, FRAME_ROWS, frame_settling, LIFT,
                                               no_settling, OBJECT_MASS, plan_arch, plan_cycle,
                                               ROWS, Settling, standard_cycle,
                                               within_frame_budget)
from delta_balance.planning.shaped_rows import shaped_modes
from delta_balance.planning.topp import time_optimal_plan
import numpy as np
import pytest

FORCE, OBJECT = BUDGET, OBJECT_MASS  # the standard cycle's: 1,000 N, 2 kg


@pytest.fixture(scope='module')
def ends(robot):
    """Pick and place of the standard cycle: 305 mm apart at home height, about home."""
    return standard_cycle(robot)


@pytest.fixture(scope='module')
def cycles(robot, ends, com_arch_cycle):
    """Plan every row's standard cycle; com_arch's is the session's (the same cycle)."""
    return {row: com_arch_cycle if row == 'com_arch' else plan_cycle(
        robot, *ends, LIFT, OBJECT, FORCE, row) for row in ROWS}


def bangbang_duration(plan, force=FORCE):
    """2 sqrt(M |dS| / F): the least time of any rest-to-rest CoM move under the budget."""
    displacement = np.linalg.norm(plan.com_positions[-1] - plan.com_positions[0])
    return 2.0 * math.sqrt(plan.moving_mass * displacement / force)


@pytest.mark.parametrize('start, goal', [
    ((0.0, 0.0, -1.0), (0.0, 0.0, -0.9)),  # on the axis, where the CoM moves straight too
    ((0.0, 0.0, -1.0), (0.3, 0.2, -0.9)),  # the paper's move: the CoM path bends a little
])
@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_toppra_on_a_straight_line_is_the_bangbang(robot, start, goal, payload):
    plan = time_optimal_plan(robot, CornerPath([start, goal]), payload, FORCE)
    assert plan.duration == pytest.approx(bangbang_duration(plan), rel=5e-3)
    assert plan.duration >= bangbang_duration(plan) * (1 - 1e-6)  # nothing beats it
    assert plan.peak_shaking_force <= FORCE * (1 + 1e-6)


def test_the_corner_path_is_its_derivatives_and_keeps_its_clearance(robot, ends):
    corners = make_arch(robot, *ends, LIFT).corners
    path = CornerPath(corners, 0.005)
    s = np.linspace(0.0, path.length, 200001)
    step = s[1] - s[0]
    position, tangent, curvature = (path(s, order) for order in range(3))
    assert position[[0, -1]] == pytest.approx(corners[[0, -1]], abs=1e-12)
    assert np.abs(np.diff(position, axis=0) / step - (tangent[1:] + tangent[:-1]) / 2).max() \
        < 1e-4
    for edge in path.breaks[1:-1]:  # position and tangent are continuous where pieces meet
        for order in (0, 1):
            assert path(edge - 1e-12, order) == pytest.approx(path(edge + 1e-12, order),
                                                              abs=1e-9)
    smooth = np.ones(len(s) - 1, dtype=bool)
    for edge in path.breaks:  # the curvature steps where an arc meets a line
        smooth &= np.abs(s[:-1] - edge) > 2 * step
    assert np.abs(np.diff(tangent, axis=0) / step - curvature[:-1])[smooth].max() < 1e-2
    distance = distance_to_polyline(position, corners)
    assert distance.max() == pytest.approx(0.005, rel=1e-3)  # the clearance is used, not more
    assert path.length < np.linalg.norm(np.diff(corners, axis=0), axis=1).sum()


@pytest.mark.parametrize('clearance', [0.002, 0.005])
def test_the_blended_arch_keeps_clearance_heights_and_budget(robot, ends, clearance):
    arch = make_arch(robot, *ends, LIFT)
    move = plan_arch(robot, arch, OBJECT, FORCE, 'blended', clearance=clearance)
    (plan,) = move.plans
    assert distance_to_polyline(plan.platform_positions, arch.corners).max() \
        <= clearance + 1e-9
    assert plan.platform_positions[:, 2].min() >= min(ends[0][2], ends[1][2]) - 1e-9
    assert plan.platform_positions[[0, -1]] == pytest.approx(arch.corners[[0, -1]], abs=1e-9)
    assert np.abs(plan.platform_velocities[[0, -1]]).max() < 1e-9
    assert plan.peak_shaking_force <= FORCE * 1.005
    segments = plan_arch(robot, arch, OBJECT, FORCE, 'com_bangbang')
    assert move.motion_time < segments.motion_time


class Planned:
    """What within_frame_budget reads of a plan: its budget and its frame's force."""

    def __init__(self, budget, frame_force):
        self.budget, self.frame_force = budget, frame_force


@pytest.mark.parametrize('jump', [0.0, 10.0])
def test_the_frame_budget_is_the_largest_budget_that_keeps_the_frame_within(jump):
    # the frame's force 1.2 times the budget, jumping by ``jump`` N at a budget of 830 N
    def plan_at(budget):
        return Planned(budget, 1.2 * budget + (jump if budget >= 830.0 else 0.0))

    planned = within_frame_budget(plan_at, FORCE)
    if jump:  # the largest budget below the jump, to the search's tolerance
        assert 830.0 * (1 - 2 * BUDGET_TOLERANCE) < planned.budget < 830.0
    else:  # 1.2 b = F
        assert planned.frame_force == pytest.approx(FORCE, rel=BUDGET_TOLERANCE)
        assert planned.frame_force <= FORCE * (1 + BUDGET_TOLERANCE)


def test_without_a_frame_or_within_it_the_budget_is_the_force():
    assert within_frame_budget(lambda budget: Planned(budget, None), FORCE).budget == FORCE
    assert within_frame_budget(lambda budget: Planned(budget, 0.9 * budget),
                               FORCE).budget == FORCE


def test_on_the_frame_the_first_budget_tried_is_the_one_given_and_cut_from_there():
    tried = []

    def plan_at(budget):
        tried.append(budget)
        return Planned(budget, 1.02 * budget)

    planned = within_frame_budget(plan_at, FORCE, on_frame=True, first=0.99 * FORCE)
    assert tried[0] == 0.99 * FORCE and planned.frame_force <= FORCE * (1 + FRAME_MARGIN)
    assert tried[1] == pytest.approx(FORCE / 1.02)  # cut by the excess, as from the force
    tried.clear()
    within_frame_budget(plan_at, FORCE, on_frame=True, first=2.0 * FORCE)
    assert tried[0] == FORCE  # never above it


def test_every_row_keeps_the_budget(cycles):
    assert set(cycles) >= {'platform_quintic', 'platform_bangbang', 'ruckig', 'com_bangbang',
                           'blended'}
    for row, cycle in cycles.items():
        if row in FRAME_ROWS:  # planned to the budget on the frame itself
            assert FORCE * 0.98 <= cycle.frame_force <= FORCE * (1 + FRAME_MARGIN), row
            continue
        assert cycle.peak_shaking_force <= FORCE * 1.005, row
        # on the compliant frame too: every row needs a lower rigid-base budget for that.  Up to
        # the budget, or a little below it where the frame's force jumps past it.
        assert FORCE * 0.98 <= cycle.frame_force <= FORCE * (1 + BUDGET_TOLERANCE), row
        assert cycle.peak_shaking_force <= cycle.budget * (1 + 1e-6) < FORCE, row


def test_on_a_rigid_mount_the_budget_is_the_rigid_one(robot, ends):
    rigid = replace(robot, frame=None)
    cycle = plan_cycle(rigid, *ends, LIFT, OBJECT, FORCE, 'com_bangbang')
    assert cycle.budget == FORCE and cycle.frame_force is None
    assert cycle.peak_shaking_force == pytest.approx(FORCE, rel=1e-9)


def test_the_force_on_the_frame_is_the_compliant_simulators(robot, cycles):
    """One period from rest at the pick: the model's push on the frame against PyBullet's."""
    from delta_balance.sim.pick_place import simulate_cycle

    cycle = cycles['platform_quintic']
    run = simulate_cycle(robot, cycle, frame=robot.frame)
    predicted = frame_force(robot.frame, cycle.timed_plans(1), cycle.cycle_time)
    assert run.peak_shaking_force == pytest.approx(predicted, rel=0.005)
    assert run.peak_shaking_force <= FORCE * 1.005


def test_com_bangbang_segments_take_the_bangbang_durations(cycles):
    cycle = cycles['com_bangbang']
    for move in (cycle.carry, cycle.back):
        assert len(move.plans) == 3
        for plan in move.plans:
            assert plan.duration == pytest.approx(bangbang_duration(plan, cycle.budget),
                                                  rel=1e-12)


def test_with_settling_counted_the_shaped_cycle_is_the_fastest(cycles):
    # The paper robot's default frame: a law that shakes it waits at every pick and place.
    fastest = sorted(cycles, key=lambda row: cycles[row].cycle_time)
    assert fastest[:2] == ['com_arch', 'com_shaped']
    rate = {row: cycle.cycles_per_minute for row, cycle in cycles.items()}
    assert rate['com_shaped'] >= 1.25 * rate['platform_quintic']
    assert rate['com_shaped'] > max(rate['ruckig'], rate['ruckig_jerk2000'])
    assert cycles['blended'].cycle_time < cycles['com_bangbang'].cycle_time
    assert cycles['com_shaped'].settle_time < cycles['com_bangbang'].settle_time


def test_the_shaped_anchors_do_not_wait_and_say_what_they_shaped(cycles):
    # the 25 mm lifts leave every mode within its tolerance; the transfer along x rings 20 Hz
    for row, bare in (('ruckig_zv', 'ruckig'), ('ruckig_zvd', 'ruckig'),
                      ('ruckig_ei', 'ruckig'), ('platform_quintic_ei', 'platform_quintic')):
        cycle = cycles[row]
        assert shaped_modes(cycle) == {'carry': [[], [20.0], []], 'back': [[], [20.0], []]}
        assert cycle.settle_time == 0.0, row
        assert cycle.cycles_per_minute > 1.5 * cycles[bare].cycles_per_minute, row
    assert shaped_modes(cycles['blended_ei']) == {'carry': [[20.0]], 'back': [[20.0]]}
    assert shaped_modes(cycles['ruckig']) is None


def test_what_each_arch_carries(robot, cycles):
    empty = plan_move(robot, robot.home, robot.home + [0, 0, 0.01], 0.1).moving_mass
    for row, cycle in cycles.items():
        assert all(plan.payload == OBJECT for plan in cycle.carry.plans), row
        assert all(plan.payload == 0.0 for plan in cycle.back.plans), row
        assert all(plan.moving_mass == pytest.approx(empty + OBJECT) for plan in
                   cycle.carry.plans)
        # the carry goes pick -> place, the way back place -> pick
        assert cycle.carry.plans[0].platform_positions[0] == pytest.approx(
            cycle.back.plans[-1].platform_positions[-1], abs=1e-9)
        carried = [stage.payload for stage in cycle.stages() if stage.name.startswith('carry')]
        assert carried and set(carried) == {OBJECT}


def test_ruckig_without_a_jerk_limit_is_the_platform_bangbang(robot, ends):
    start, goal = ends[0] + [0, 0, LIFT], ends[1] + [0, 0, LIFT]
    plan = ruckig_budget_plan(robot, start, goal, FORCE, math.inf, OBJECT)
    bangbang = plan_move(robot, start, goal, payload=OBJECT, profile='platform_bangbang',
                         max_shaking_force=FORCE)
    assert plan.duration == pytest.approx(bangbang.duration, rel=1e-3)
    assert plan.peak_shaking_force == pytest.approx(FORCE, rel=1e-6)


def test_ruckig_keeps_its_jerk_limit(robot, ends):
    start, goal = ends[0], ends[0] + [0, 0, LIFT]
    plan = ruckig_budget_plan(robot, start, goal, FORCE, 2000.0, OBJECT, rate=20000.0)
    jerk = np.diff(plan.platform_accelerations, axis=0) / np.diff(plan.t)[:, None]
    assert np.linalg.norm(jerk, axis=1).max() <= 2000.0 * (1 + 1e-6)
    assert plan.peak_shaking_force <= FORCE * (1 + 1e-6)
    assert plan.platform_positions[-1] == pytest.approx(goal, abs=1e-9)


def test_settling_waits_count_and_see_each_arch_s_force(robot, ends):
    seen = []

    def settle(t, force):  # a stand-in for the frame response: 1 ms per 100 N of peak force
        seen.append((t, force))
        return Settling(1e-5 * np.linalg.norm(force, axis=1).max(), 1e-4)

    rigid = replace(robot, frame=None)  # the budget as it is: one plan per arch
    cycle = plan_cycle(rigid, *ends, LIFT, OBJECT, FORCE, 'com_bangbang', dwell=0.03,
                       settle=settle)
    assert len(seen) == 2
    for (t, force), move in zip(seen, (cycle.carry, cycle.back)):
        assert t[0] == 0.0 and t[-1] == pytest.approx(move.motion_time, rel=1e-12)
        assert np.all(np.diff(t) > 0)
        assert np.linalg.norm(force, axis=1).max() == pytest.approx(move.peak_shaking_force)
    assert cycle.settle_time == pytest.approx(2 * 1e-5 * FORCE)
    assert cycle.cycle_time == pytest.approx(cycle.motion_time + 0.06 + cycle.settle_time)
    assert cycle.pick_residual == cycle.place_residual == 1e-4
    stages = cycle.stages()
    assert stages[-1].start + stages[-1].duration == pytest.approx(cycle.cycle_time)


def test_a_robot_without_a_frame_does_not_settle(robot):
    assert frame_settling(replace(robot, frame=None)) is no_settling


def test_a_frame_settles_when_its_free_vibration_stays_within_the_tolerance(robot):
    plan = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration)
    settled = frame_settling(robot)(plan.t, plan.shaking_force)
    assert settled.time > 0.1  # the bang-bang leaves the 20 Hz mode ringing
    # The free vibration after the move, by the exact response to a zero-force tail.
    tail = plan.t[-1] + 1e-3 * np.arange(1, 2000)
    response = modal_response(robot.frame, np.concatenate([plan.t, tail]),
                              np.vstack([plan.shaking_force, np.zeros((len(tail), 3))]))
    after = np.concatenate([plan.t, tail]) > plan.t[-1] + settled.time
    assert np.abs(response.displacements[after]).max() <= robot.frame.settle_tolerance * (1 + 1e-4)
    longer = np.concatenate([plan.t, tail]) > plan.t[-1] + 0.8 * settled.time
    assert np.abs(response.displacements[longer]).max() > robot.frame.settle_tolerance


def test_the_approach_is_planned_empty_from_where_the_robot_is(robot, ends):
    cycle = plan_cycle(robot, *ends, LIFT, OBJECT, FORCE, 'platform_bangbang',
                       start=robot.home)
    assert cycle.approach.payload == 0.0
    assert cycle.approach.plans[0].platform_positions[0] == pytest.approx(robot.home)
    assert cycle.approach.plans[-1].platform_positions[-1] == pytest.approx(ends[0])


@pytest.mark.parametrize('change, words', [
    ({'pick': (2.0, 0.0, -1.0)}, 'pick .* leaves the workspace'),
    ({'pick': (math.nan, 0.0, -1.0)}, 'pick .* must be finite'),
    ({'place': 'near'}, 'place .* must be three numbers'),
    ({'lift': 0.0}, 'lift 0.0 must be'),
    ({'lift': -0.01}, 'lift -0.01 must be'),
    ({'lift': math.inf}, 'lift inf must be'),
    ({'lift': 1.2}, 'the arch .* over a lift of 1.2 m leaves the joint range'),
    ({'object_mass': -1.0}, 'payload -1.0 kg is outside'),
    ({'object_mass': 11.0}, 'payload 11.0 kg is outside'),
    ({'max_shaking_force': math.nan}, 'max_shaking_force nan must be'),
    ({'dwell': -0.1}, 'dwell -0.1 must be'),
    ({'row': 'teleport'}, "unknown cycle row 'teleport'"),
])
def test_refusals(robot, ends, change, words):
    arguments = {'pick': ends[0], 'place': ends[1], 'lift': LIFT, 'object_mass': OBJECT,
                 'max_shaking_force': FORCE, 'row': 'platform_bangbang', 'dwell': 0.05}
    arguments.update(change)
    with pytest.raises((PlanningError, RobotDescriptionError), match=words):
        plan_cycle(robot, **arguments)


def test_an_arch_beyond_reach_is_refused(robot, ends):
    loose = replace(robot, position_min=-3.2, position_max=3.2)  # only the reach can refuse
    with pytest.raises(PlanningError, match='lift of 3 m leaves the workspace: platform '
                                            r'position \[-0.1525, 0.0, '):
        make_arch(loose, *ends, 3.0)


def test_without_a_frame_the_shaped_cycle_is_the_bangbang_one():
    """com_shaped reduces to com_bangbang on a robot without a frame, limits binding or not."""
    light = load_robot(config_directory() / 'light_delta.yaml')
    pick, place = light.home - [0.1525, 0.0, 0.0], light.home + [0.1525, 0.0, 0.0]
    for force in (150.0, 1000.0):  # at 1,000 N the torque limit binds on every segment
        shaped, bangbang = (plan_cycle(light, pick, place, LIFT, OBJECT, force, row)
                            for row in ('com_shaped', 'com_bangbang'))
        assert shaped.cycle_time == pytest.approx(bangbang.cycle_time, rel=2e-3), force


@pytest.mark.parametrize('profile, force', [('platform_quintic', 137.7),
                                            ('platform_bangbang', 103.5),
                                            ('com_bangbang', 91.9)])
def test_the_light_robot_gives_the_issue_s_figures(profile, force):
    light = load_robot(config_directory() / 'light_delta.yaml')
    plan = plan_move(light, (0.0, 0.0, -0.7), (0.15, 0.1, -0.65), 0.1, profile=profile)
    assert plan.peak_shaking_force == pytest.approx(force, abs=0.05)


def test_the_simulated_cycle_carries_the_object_as_planned(robot, cycles):
    from delta_balance.sim.pick_place import simulate_cycle

    cycle = cycles['platform_quintic']
    run = simulate_cycle(robot, cycle)
    for stage in cycle.stages():
        inside = (run.t >= stage.start + 1e-3) & (run.t < stage.start + stage.duration - 1e-3)
        assert np.all(run.payloads[inside] == stage.payload), stage.name
        if stage.plan is None and inside.any():  # at rest: the weight out is what rides
            assert np.abs(run.shaking_force[inside]).max() < 2.0, stage.name
    # the quintic is smooth enough for the servo: the simulator measures the model's peak
    assert run.peak_shaking_force == pytest.approx(cycle.peak_shaking_force, rel=5e-3)
    assert run.cycle_time >= cycle.cycle_time
    assert run.worst_residual is None  # on the force plate


def test_the_cycle_command(capsys):
    from delta_balance.cli import main

    assert main(['cycle', '--profiles', 'com_bangbang,blended', '--json']) in (0, None)
    printed = capsys.readouterr()
    table = json.loads(printed.out)
    assert printed.err.splitlines() == ['planning com_bangbang (1/2)...',
                                        'planning blended (2/2)...']  # a row may take minutes
    assert [row['profile'] for row in table] == ['com_bangbang', 'blended']
    assert table[1]['cycle_time'] < table[0]['cycle_time']
    for row in table:
        assert row['cycles_per_minute'] == pytest.approx(60 / row['cycle_time'])
        assert row['peak_shaking_force'] <= FORCE * 1.005
        assert row['shaped_modes'] is None  # neither row shapes
    with pytest.raises(SystemExit) as refused:
        main(['cycle', '--lift', '-0.01'])
    assert refused.value.code == 2
    assert 'lift -0.01 must be' in capsys.readouterr().err
