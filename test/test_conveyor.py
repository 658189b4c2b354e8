"""Picks from a moving belt: meet the object with its velocity, ride with it, carry it off."""

import json

from delta_balance import PlanningError
from delta_balance.model.kinematics import inverse_kinematics, UnreachableError
from delta_balance.planning.conveyor import (COLUMN_MARGIN, from_the_place, INTERCEPT_MARGIN,
                                             PLACE_TOLERANCE, plan_belt_pick_place,
                                             plan_conveyor_cycle)
from delta_balance.planning.pick_place import (BUDGET, CLEARANCE, frame_force, FRAME_MARGIN,
                                               frame_settling, LIFT, OBJECT_MASS,
                                               pick_place_timeline, plan_pick_place,
                                               standard_cycle)
import numpy as np
import pytest

SPEED = 0.3  # m/s, the belt along y


@pytest.fixture(scope='module')
def belt_cycle(robot):
    return plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET,
                               (0.0, SPEED, 0.0))


def test_the_tool_meets_rides_with_and_leaves_with_its_object(robot, belt_cycle):
    """
    One continuous motion, the object's from the pick on.

    The way back ends at the pick at the belt's velocity; the ride goes on at it, the carry
    leaves from where the object has got to.
    """
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, SPEED, 0.0])
    back, grip, carry = belt_cycle.back.plan, belt_cycle.grip, belt_cycle.carry.plan
    assert belt_cycle.wait is None  # the frame is still on arrival: nothing to wait for
    assert back.platform_positions[-1] == pytest.approx(pick, abs=1e-9)
    meet = back.t[-1]
    for plan, start in ((back, 0.0), (grip, meet), (carry, meet + grip.duration)):
        object_at = pick + np.outer(start + plan.t - meet, velocity)
        riding = (start + plan.t >= meet) & (start + plan.t <= meet + grip.duration)
        assert plan.platform_positions[riding] == pytest.approx(object_at[riding], abs=1e-9)
    assert grip.duration == belt_cycle.dwell
    assert grip.payload == OBJECT_MASS and back.payload == 0.0
    assert carry.platform_velocities[0] == pytest.approx(velocity, abs=1e-9)
    assert carry.platform_positions[-1] == pytest.approx(place, abs=1e-9)
    assert np.abs(carry.platform_velocities[-1]).max() < 1e-9


def test_a_belt_at_rest_plans_the_static_cycle(robot, com_arch_cycle):
    """Reduction: at 0 m/s the ride is a hold, and the cycle is the standard com_arch one."""
    still = plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET,
                                (0.0, 0.0, 0.0))
    assert still.cycle_time == pytest.approx(com_arch_cycle.cycle_time, rel=2e-3)
    assert np.ptp(still.grip.platform_positions, axis=0).max() == 0.0


def test_the_belt_cycle_runs_at_the_static_rate_in_budget(robot, belt_cycle, com_arch_cycle):
    assert belt_cycle.cycles_per_minute >= 0.9 * com_arch_cycle.cycles_per_minute
    assert belt_cycle.frame_force <= BUDGET * (1.0 + FRAME_MARGIN)
    tolerance = robot.frame.residual_tolerance
    assert max(belt_cycle.pick_residual, belt_cycle.place_residual) <= tolerance * (1 + 1e-3)


def test_the_compliant_simulator_keeps_the_belt_cycles_budget_and_frame(robot, belt_cycle):
    """
    Newton's law on PyBullet's compliant frame, the steady belt cycle against the model's.

    The measured force on the frame is the model's over the same timeline, the residual at
    the pick within 1.5 x tolerance; the tool is on its object, at its velocity, as the
    gripper closes.
    """
    from delta_balance.commands.cycle import SIM_PERIODS
    from delta_balance.sim.pick_place import simulate_cycle

    run = simulate_cycle(robot, belt_cycle, frame=robot.frame, periods=SIM_PERIODS)
    assert run.peak_shaking_force == pytest.approx(belt_cycle.frame_force, rel=0.01)
    assert run.worst_residual <= 1.5 * robot.frame.residual_tolerance
    assert run.cycle_time == pytest.approx(belt_cycle.cycle_time, abs=1e-9)
    position_error, velocity_error = run.pick_errors
    assert position_error <= 1e-3 and velocity_error <= 5e-3  # m, m/s: the goals


def test_the_timeline_from_the_place_holds_every_move_once_a_period(belt_cycle):
    """From the way back: back, ride, carry back to back, then the place's settle and dwell."""
    timeline = from_the_place(belt_cycle, 2)
    assert [plan.profile for _, plan in timeline] == ['com_arch', 'riding', 'com_arch'] * 2
    ends = [start + plan.duration for start, plan in timeline]
    starts = [start for start, _ in timeline]
    assert starts[0] == 0.0 and starts[3] == pytest.approx(belt_cycle.cycle_time, abs=1e-12)
    assert ends[:2] == pytest.approx(starts[1:3], abs=1e-12)
    assert starts[3] - ends[2] == pytest.approx(belt_cycle.carry.settling.time
                                                + belt_cycle.dwell, abs=1e-12)


@pytest.mark.parametrize('velocity, row, reason', [
    ((0.0, 0.3, 0.1), 'com_arch', 'horizontally'),
    ((0.0, float('inf'), 0.0), 'com_arch', 'finite'),
    ((0.0, 0.3, 0.0), 'com_shaped', 'at rest only')])
def test_a_belt_the_cycle_cannot_ride_is_refused(robot, velocity, row, reason):
    with pytest.raises(PlanningError, match=reason):
        plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET, velocity,
                            row=row)


def test_the_ruckig_anchor_meets_the_object_and_waits_riding_for_the_frame(robot, belt_cycle):
    """
    Ruckig's target velocity: the set-down ends on the object at its velocity, the lift off it.

    It leaves the frame ringing: the tool rides while it settles, and com_arch's frame-still
    arches run more cycles a minute at the same budget.
    """
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, SPEED, 0.0])
    anchor = plan_conveyor_cycle(robot, pick, place, LIFT, OBJECT_MASS, BUDGET, velocity,
                                 row='ruckig_conveyor')
    set_down, lift = anchor.back.plans[-1], anchor.carry.plans[0]
    assert set_down.platform_positions[-1] == pytest.approx(pick, abs=1e-9)
    assert set_down.platform_velocities[-1] == pytest.approx(velocity, abs=1e-9)
    assert lift.platform_positions[0] == pytest.approx(anchor.grip.platform_positions[-1],
                                                       abs=1e-9)
    assert lift.platform_velocities[0] == pytest.approx(velocity, abs=1e-9)
    assert max(plan.peak_shaking_force for plan in anchor.back.plans + anchor.carry.plans) \
        <= BUDGET * (1.0 + 1e-9)
    assert anchor.wait.duration == pytest.approx(anchor.back.settling.time, abs=1e-3)
    assert anchor.frame_force <= BUDGET * (1.0 + 1e-3)
    assert belt_cycle.cycles_per_minute > anchor.cycles_per_minute


def test_the_ei_anchor_meets_the_object_and_com_arch_leads_both_anchors(robot, belt_cycle):
    """
    The EI-shaped set-down ends on the object at its velocity, its command moved by the lag.

    The table's order at one budget: com_arch, then the EI-shaped anchor, then Ruckig's.
    """
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, SPEED, 0.0])
    anchors = [plan_conveyor_cycle(robot, pick, place, LIFT, OBJECT_MASS, BUDGET, velocity,
                                   row=row) for row in ('ruckig_ei_conveyor', 'ruckig_conveyor')]
    set_down = anchors[0].back.plans[-1]
    assert set_down.shaper is not None
    assert set_down.platform_positions[-1] == pytest.approx(pick, abs=1e-9)
    assert set_down.platform_velocities[-1] == pytest.approx(velocity, abs=1e-9)
    assert anchors[0].carry.plans[0].platform_velocities[0] == pytest.approx(velocity, abs=1e-9)
    assert anchors[0].frame_force <= BUDGET * (1.0 + FRAME_MARGIN)
    rates = [cycle.cycles_per_minute for cycle in (belt_cycle, *anchors)]
    assert rates == sorted(rates, reverse=True)


def test_the_cycle_command_on_a_belt_times_and_runs_its_rows(capsys):
    """delta-balance cycle --conveyor-speed V --sim --json: the belt rows, measured too."""
    from delta_balance.cli import main

    assert main(['cycle', '--conveyor-speed', '0.1', '--profiles',
                 'com_arch,ruckig_conveyor', '--sim', '--json']) in (0, None)
    table = json.loads(capsys.readouterr().out)
    assert [row['profile'] for row in table] == ['com_arch', 'ruckig_conveyor']
    for row in table:
        assert row['belt_speed'] == 0.1
        assert row['sim_pick_position_error'] <= 1e-3
        assert row['sim_peak_shaking_force'] <= BUDGET * 1.01
    assert table[0]['cycles_per_minute'] > table[1]['cycles_per_minute']
    with pytest.raises(SystemExit) as refused:
        main(['cycle', '--conveyor-speed', '0.1', '--profiles', 'blended'])
    assert refused.value.code == 2
    assert 'at rest only' in capsys.readouterr().err


def test_the_cycle_command_puts_the_place_on_a_second_belt(capsys):
    """--place-conveyor-speed: the steady cycle on two belts; without a pick belt, refused."""
    from delta_balance.cli import main

    assert main(['cycle', '--conveyor-speed', '0.3', '--place-conveyor-speed', '-0.2',
                 '--profiles', 'com_arch', '--json']) in (0, None)
    row, = json.loads(capsys.readouterr().out)
    assert (row['belt_speed'], row['place_belt_speed']) == (0.3, -0.2)
    assert row['peak_frame_force'] <= BUDGET * (1.0 + FRAME_MARGIN)
    with pytest.raises(SystemExit) as refused:
        main(['cycle', '--place-conveyor-speed', '0.2'])
    assert refused.value.code == 2
    assert '--place-conveyor-speed needs --conveyor-speed' in capsys.readouterr().err


def test_a_request_meets_the_object_where_the_belt_has_brought_it(robot):
    """
    Closed form: the object seen at p0 at the start is at p0 + v t; the arch ends there.

    It waits its lead first (at most the aim's margin past its duration, with its own
    duration as the guess), then rides with the object and carries it from where it is.
    """
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, SPEED, 0.0])
    seen = pick - 0.2 * velocity
    request = plan_belt_pick_place(robot, place, seen, velocity, place, LIFT, OBJECT_MASS,
                                   BUDGET)
    arrive = request.lead + request.to_pick.motion_time
    to_pick = request.to_pick.plan
    assert to_pick.platform_positions[-1] == pytest.approx(seen + arrive * velocity, abs=1e-9)
    assert to_pick.platform_velocities[-1] == pytest.approx(velocity, abs=1e-9)
    assert 0.0 <= request.lead <= INTERCEPT_MARGIN * request.to_pick.motion_time * 1.5
    grip = request.grip
    assert request.attach_time == pytest.approx(arrive + request.to_pick.settling.time)
    assert grip.platform_positions == pytest.approx(
        seen + np.outer(request.attach_time + grip.t, velocity), abs=1e-9)
    carry = request.to_place.plan
    assert carry.platform_positions[0] == pytest.approx(grip.platform_positions[-1], abs=1e-9)
    assert carry.platform_positions[-1] == pytest.approx(place, abs=1e-9)
    assert request.frame_force <= BUDGET * (1.0 + FRAME_MARGIN)
    again = plan_belt_pick_place(robot, place, seen, velocity, place, LIFT, OBJECT_MASS, BUDGET,
                                 guess=request.to_pick.motion_time)
    assert 0.0 <= again.lead <= INTERCEPT_MARGIN * again.to_pick.motion_time * 1.001


def test_a_request_on_a_belt_at_rest_is_the_static_pick_and_place(robot):
    """
    Reduction: at 0 m/s no lead, the ride a hold, the request plan_pick_place's.

    The force on the frame differs a little: where the arch meets the ride the timeline
    keeps the ride's first sample (as join_plans does), where a wait at rest steps the
    arch's force to 0 over pick_place.LOAD_STEP.
    """
    pick, place = standard_cycle(robot)
    still = plan_belt_pick_place(robot, place, pick, (0.0, 0.0, 0.0), place, LIFT, OBJECT_MASS,
                                 BUDGET)
    static = plan_pick_place(robot, place, pick, place, LIFT, OBJECT_MASS, BUDGET,
                             row='com_arch')
    assert still.lead == 0.0
    assert still.duration == pytest.approx(static.duration, rel=1e-6)
    assert still.frame_force == pytest.approx(static.frame_force, rel=5e-3)


def test_an_object_that_leaves_the_reach_first_is_missed_and_says_when(robot):
    """The instant named is where the object leaves the joints' range (within 2 ms)."""
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, 0.5, 0.0])
    seen = pick + np.array([0.0, 0.45, 0.0])
    with pytest.raises(PlanningError, match='missed: the object leaves the reach') as missed:
        plan_belt_pick_place(robot, place, seen, velocity, place, LIFT, OBJECT_MASS, BUDGET)
    leaves = float(str(missed.value).split('reach ')[1].split(' s')[0])

    def in_reach(t):
        try:
            alpha = inverse_kinematics(robot, (seen + t * velocity)[None])
        except UnreachableError:
            return False
        return bool(np.all((alpha >= robot.position_min) & (alpha <= robot.position_max)))
    assert in_reach(leaves - 2e-3) and not in_reach(leaves + 2e-3)


def test_an_object_seen_upstream_is_met_once_it_is_in_reach(robot):
    """
    A camera sees the object before the robot can reach it: the arch waits for it.

    It meets it COLUMN_MARGIN and the clearance after it came into the joints' range.
    """
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, 0.5, 0.0])
    seen = pick - np.array([0.0, 0.6, 0.0])  # beyond the joints' range upstream
    request = plan_belt_pick_place(robot, place, seen, velocity, place, LIFT, OBJECT_MASS,
                                   BUDGET, guess=0.2)
    arrive = request.lead + request.to_pick.motion_time
    assert request.lead > 0.1
    meet = seen + arrive * velocity
    assert request.to_pick.plan.platform_positions[-1] == pytest.approx(meet, abs=1e-9)
    entered = arrive - COLUMN_MARGIN - CLEARANCE / 0.5  # found within 1 ms
    for t, inside in ((entered - 3e-3, False), (entered + 3e-3, True)):
        alpha = inverse_kinematics(robot, (seen + t * velocity)[None])
        assert np.all((alpha >= robot.position_min) & (alpha <= robot.position_max)) == inside
    with pytest.raises(PlanningError, match='out of reach over the next'):
        plan_belt_pick_place(robot, place, seen, -velocity, place, LIFT, OBJECT_MASS, BUDGET)


@pytest.fixture(scope='module')
def two_belt_cycle(robot):
    """Plan the standard cycle with its place on a second belt, against the pick's flow."""
    return plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET,
                               (0.0, SPEED, 0.0), place_velocity=PLACE_VELOCITY)


PLACE_VELOCITY = np.array([0.0, -0.2, 0.0])  # m/s


def test_a_place_on_a_second_belt_is_met_ridden_and_left_at_its_velocity(
        robot, two_belt_cycle):
    """
    The carry sets down on the moving place, the gripper opens riding, the way back leaves.

    From where the place has got to, at its belt's velocity; the frame as at rest.
    """
    _, place = standard_cycle(robot)
    cycle = two_belt_cycle
    carry, release, back = cycle.carry.plan, cycle.release, cycle.back.plan
    assert cycle.place_wait is None  # com_arch: the frame still on arrival
    assert carry.platform_positions[-1] == pytest.approx(place, abs=1e-9)
    assert carry.platform_velocities[-1] == pytest.approx(PLACE_VELOCITY, abs=1e-9)
    assert release.payload == 0.0 and release.duration == cycle.dwell
    assert release.platform_positions == pytest.approx(
        place + np.outer(release.t, PLACE_VELOCITY), abs=1e-9)
    assert back.platform_positions[0] == pytest.approx(release.platform_positions[-1],
                                                       abs=1e-9)
    assert back.platform_velocities[0] == pytest.approx(PLACE_VELOCITY, abs=1e-9)
    assert [stage.plan for stage in cycle.stages() if stage.name == 'dwell at place'] == \
        [release]
    assert cycle.frame_force <= BUDGET * (1.0 + FRAME_MARGIN)
    tolerance = robot.frame.residual_tolerance
    assert max(cycle.pick_residual, cycle.place_residual) <= tolerance * (1 + 1e-3)


def test_the_two_belt_cycle_keeps_the_rate_and_the_simulated_frame(
        robot, two_belt_cycle, com_arch_cycle):
    """Newton's law on the compliant frame, the place moving too; the static cycle's rate."""
    from delta_balance.commands.cycle import SIM_PERIODS
    from delta_balance.sim.pick_place import simulate_cycle

    assert two_belt_cycle.cycles_per_minute >= 0.9 * com_arch_cycle.cycles_per_minute
    run = simulate_cycle(robot, two_belt_cycle, frame=robot.frame, periods=SIM_PERIODS)
    assert run.peak_shaking_force == pytest.approx(two_belt_cycle.frame_force, rel=0.01)
    assert run.worst_residual <= 1.5 * robot.frame.residual_tolerance


def test_the_anchor_rides_the_place_belt_until_its_frame_has_settled(robot):
    """Ruckig's ringing at the place: the tool rides with it as long as the frame settles."""
    cycle = plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET,
                                (0.0, SPEED, 0.0), row='ruckig_conveyor',
                                place_velocity=PLACE_VELOCITY)
    carry, ride = cycle.carry.plan, cycle.place_wait.duration
    assert frame_settling(robot)(carry.t, carry.shaking_force).time <= ride + 1e-12
    assert ride == cycle.carry.settling.time  # and the cycle waits it
    assert cycle.place_wait.platform_velocities == pytest.approx(
        np.tile(PLACE_VELOCITY, (len(cycle.place_wait.t), 1)), abs=1e-9)
    assert cycle.back.plan.platform_positions[0] == pytest.approx(
        standard_cycle(robot)[1] + (ride + cycle.dwell) * PLACE_VELOCITY, abs=1e-6)
    with pytest.raises(PlanningError, match='horizontally'):
        plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET,
                            (0.0, SPEED, 0.0), place_velocity=(0.0, 0.1, 0.1))


def test_a_request_from_a_ringing_frame_is_planned_on_the_ringing_its_wait_leaves(robot):
    """
    The arch onto the object starts after its wait, on the frame's ringing as it leaves it.

    So little of the budget is cut to keep the frame within it.  Planned on the ringing at
    the request's start, the arch met the ringing in another phase and the request lost
    2-8 % of its budget to the excess.
    """
    pick, place = standard_cycle(robot)
    velocity = np.array([0.0, SPEED, 0.0])
    previous = plan_belt_pick_place(robot, place, pick - 0.2 * velocity, velocity, place, LIFT,
                                    OBJECT_MASS, BUDGET)
    ringing = previous.ringing_at_end(robot.frame)
    for offset in (-0.04, 0.0, 0.04):  # across the belt
        request = plan_belt_pick_place(robot, place, pick + [offset, -0.1, 0.0], velocity,
                                       place, LIFT, OBJECT_MASS, BUDGET, ringing=ringing,
                                       guess=previous.to_pick.motion_time)
        assert request.lead > 0.0 and request.ringing is ringing
        assert frame_force(robot.frame, *pick_place_timeline(request, 1), ringing) <= \
            BUDGET * (1.0 + FRAME_MARGIN)
        assert request.budget >= 0.985 * BUDGET


def test_a_request_sets_its_object_down_on_a_place_riding_a_second_belt(robot):
    """
    Closed form: the place's spot, at q0 at the start on a belt at w, is at q0 + w t.

    The carry ends there moving at w, the tool rides with it as the gripper opens, and the
    request's one trajectory ends so, moving.  At w = 0 it is the static place's request.
    """
    pick, place = standard_cycle(robot)
    velocity, place_velocity = np.array([0.0, SPEED, 0.0]), np.array([0.0, -0.2, 0.0])
    spot = place - 1.0 * place_velocity  # on its way in
    request = plan_belt_pick_place(robot, place, pick - 0.2 * velocity, velocity, spot, LIFT,
                                   OBJECT_MASS, BUDGET, place_velocity=place_velocity)
    carry, release = request.to_place.plan, request.release
    arrive = request.to_place_start + request.to_place.motion_time
    assert carry.platform_positions[-1] == pytest.approx(spot + arrive * place_velocity,
                                                         abs=PLACE_TOLERANCE)
    assert carry.platform_velocities[-1] == pytest.approx(place_velocity, abs=1e-9)
    assert request.release_time == pytest.approx(arrive + request.to_place.settling.time)
    assert release.payload == 0.0 and release.duration == request.dwell
    assert release.platform_positions == pytest.approx(
        spot + np.outer(request.release_time + release.t, place_velocity), abs=PLACE_TOLERANCE)
    (_, start, plan, _), = request.trajectories
    assert start == request.lead
    assert plan.duration == pytest.approx(request.duration - request.lead, abs=1e-9)
    assert plan.platform_velocities[-1] == pytest.approx(place_velocity, abs=1e-9)
    assert request.frame_force <= BUDGET * (1.0 + FRAME_MARGIN)
    still = plan_belt_pick_place(robot, place, pick - 0.2 * velocity, velocity, place, LIFT,
                                 OBJECT_MASS, BUDGET, place_velocity=(0.0, 0.0, 0.0),
                                 guess=request.to_pick.motion_time)
    again = plan_belt_pick_place(robot, place, pick - 0.2 * velocity, velocity, place, LIFT,
                                 OBJECT_MASS, BUDGET, guess=request.to_pick.motion_time)
    assert still.release is None and still.duration == again.duration
