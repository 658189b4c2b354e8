"""
The cycle request message, read and planned as the planner does it (no DDS).

Each bad input the contract lists is refused with its reason; a good request reads back as
it was built, and plans the pick and place that the library's cycle has.
"""

from delta_balance import load_robot
from delta_balance.errors import DeltaBalanceError
from delta_balance.nodes.cycle_request import cycle_message, read_cycle_message
from delta_balance.planning.conveyor import plan_belt_pick_place
from delta_balance.planning.pick_place import (BUDGET, LIFT, OBJECT_MASS, plan_cycle,
                                               plan_pick_place, standard_cycle)
import numpy as np
import pytest
from ros_helpers import bad_cycle_requests


def plan_request(robot, message, start):
    pick, place, lift, object_mass, belt = read_cycle_message(message, 'delta_base')
    if belt is not None:  # the object where it is at the start
        return plan_belt_pick_place(robot, start, pick, belt, place, lift, object_mass, BUDGET)
    return plan_pick_place(robot, start, pick, place, lift, object_mass, BUDGET)


@pytest.mark.parametrize('index', range(len(bad_cycle_requests(load_robot()))))
def test_each_bad_request_is_refused_with_its_reason(robot, index):
    what, message, word = bad_cycle_requests(robot)[index]
    with pytest.raises(DeltaBalanceError, match=word):
        plan_request(robot, message, robot.home)


def test_a_request_reads_back_as_it_was_built(robot):
    pick, place = standard_cycle(robot)
    got = read_cycle_message(cycle_message(pick, place, LIFT, OBJECT_MASS), 'delta_base')
    assert np.allclose(got[0], pick, atol=0) and np.allclose(got[1], place, atol=0)
    assert got[2] == LIFT and got[3] == pytest.approx(OBJECT_MASS, rel=1e-15)
    empty = cycle_message(pick, place, LIFT)
    empty.wrench, empty.header.frame_id = [], ''
    assert read_cycle_message(empty, 'delta_base')[3] == 0.0  # no wrench, no object
    still = cycle_message(pick, place, LIFT, OBJECT_MASS, belt_velocity=(0.0, 0.0, 0.0))
    assert read_cycle_message(still, 'delta_base')[:3] == got[:3]  # a zero twist: at rest
    assert got[4] is None and read_cycle_message(still, 'delta_base')[4] is None
    moving = cycle_message(pick, place, LIFT, OBJECT_MASS, belt_velocity=(0.1, 0.3, 0.0))
    assert read_cycle_message(moving, 'delta_base')[4].tolist() == [0.1, 0.3, 0.0]


def test_a_request_from_the_place_is_the_library_cycle(robot):
    """From the place, a pick and place is one period of plan_cycle: same times, same plans."""
    pick, place = standard_cycle(robot)
    request = plan_request(robot, cycle_message(pick, place, LIFT, OBJECT_MASS), place)
    cycle = plan_cycle(robot, pick, place, LIFT, OBJECT_MASS, BUDGET)
    assert request.duration == pytest.approx(cycle.cycle_time, rel=1e-12)
    assert request.to_pick.plan.t[-1] == pytest.approx(cycle.back.motion_time, rel=1e-12)
    assert request.release_time - request.to_place_start == pytest.approx(
        cycle.carry.motion_time + cycle.carry.settling.time, rel=1e-12)
    assert request.to_place.payload == OBJECT_MASS and request.to_pick.payload == 0.0
    # the joined arch is its three segments back to back, at rest at the corners
    plan = request.to_place.plan
    corners = np.cumsum([segment.duration for segment in request.to_place.plans])
    at_corners = np.searchsorted(plan.t, corners[:-1] - 1e-12)
    assert np.abs(plan.platform_velocities[at_corners]).max() < 1e-9
    assert plan.peak_shaking_force == pytest.approx(request.to_place.peak_shaking_force)


def test_a_request_at_the_pick_starts_by_closing_the_gripper(robot):
    pick, place = standard_cycle(robot)
    request = plan_request(robot, cycle_message(pick, place, LIFT, OBJECT_MASS), pick)
    assert request.to_pick is None and request.attach_time == 0.0
    assert [name for name, _, _ in request.moves] == ['to place']


def test_the_object_and_the_tool_together_stay_within_payload_max(robot):
    pick, place = standard_cycle(robot)
    with pytest.raises(DeltaBalanceError, match='payload \\+ object_mass'):
        plan_pick_place(robot, place, pick, place, LIFT, robot.payload_max, BUDGET,
                        payload=1.0)
