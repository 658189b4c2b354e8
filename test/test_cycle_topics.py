"""
Pick-and-place cycles over the topics: the real executables as processes, a cell controller.

One cycle request message asks for a pick and place; each bad request is refused with its
reason and the next valid one still runs; 100 cycles run without a gap, every move measured,
the object carried exactly between the pick and the place; 30 requests, each a new pick and
place, run without a gap too, by com_shaped and by com_arch; 20 objects off a belt are met,
ridden with and carried.
"""

import os

from delta_balance.demo.processes import NodeProcesses, NODES
from delta_balance.nodes.cell_controller import CellController, CycleLog, REQUESTS_AHEAD
from delta_balance.nodes.cycle_request import cycle_message
from delta_balance.nodes.support import with_default_namespace
from delta_balance.planning.pick_place import (BUDGET, LIFT, OBJECT_MASS, random_requests,
                                               standard_cycle)
from delta_balance.protocol import Event, Key, status_vector
import numpy as np
import pytest
import rclpy
from ros_helpers import bad_cycle_requests

pytestmark = pytest.mark.integration

CYCLES = 100
RANDOM_PICKS = 30
BELT_PICKS = 20
PROFILE = 'com_shaped'
ANSWER_TIMEOUT = 60.0  # s, on a loaded machine


@pytest.fixture(scope='module')
def cell(tmp_path_factory, robot):
    """Start the three nodes as processes, and a controller that plans cycles to BUDGET."""
    folder = tmp_path_factory.mktemp('cycles')
    nodes = NodeProcesses(dict(os.environ), folder)
    context = rclpy.Context()
    try:
        for name in NODES:
            nodes.start(name, [f'bag_path:={folder / "bag"}'] if name == 'monitor_node'
                        else [])
        rclpy.init(context=context, args=with_default_namespace([]))
        controller = CellController(context=context, watch=nodes.check_running)
        controller.wait_until_ready()
        controller.set_planner_parameters(profile=PROFILE, max_shaking_force=BUDGET)
        yield controller
        controller.destroy_node()
    finally:
        context.try_shutdown()
        nodes.stop_all()


def test_every_bad_cycle_request_is_refused_and_a_valid_one_runs_after(cell, robot):
    pick, place = standard_cycle(robot)
    log = CycleLog(cell.statuses)
    # the chain answers (a transient refusal until the planner has a joint state)
    assert cell.request_cycle(cycle_message(pick, place, LIFT, OBJECT_MASS), log,
                              ANSWER_TIMEOUT)['message'] == Event.QUEUED
    cases = bad_cycle_requests(robot)
    for what, message, word in cases:
        answer = cell.request_cycle(message, log, ANSWER_TIMEOUT)
        assert answer['message'].startswith(Event.REFUSED) and word in answer['message'], \
            (what, answer['message'])
    queued = cell.request_cycle(cycle_message(pick, place, LIFT, OBJECT_MASS), log,
                                ANSWER_TIMEOUT)
    assert queued['message'] == Event.QUEUED, queued
    moves = sum(int(answer[Key.MOVES]) for answer in log.answers
                if answer['message'] == Event.QUEUED)
    cell.spin_until(lambda: log.read() and len(log.done) == moves
                    and log.let_go(float(queued[Key.RELEASE_TIME])),
                    'the valid requests to run and the object to be let go', ANSWER_TIMEOUT)
    assert log.object_changes[-2:] == [pytest.approx((float(queued[Key.ATTACH_TIME]),
                                                      OBJECT_MASS), abs=2e-3),
                                       pytest.approx((float(queued[Key.RELEASE_TIME]), 0.0),
                                                     abs=2e-3)]


def test_a_hundred_cycles_run_without_gaps_every_move_measured(cell, robot):
    pick, place = standard_cycle(robot)
    report = cell.play_cycles([(pick, place)] * CYCLES, LIFT, OBJECT_MASS, PROFILE, BUDGET,
                              timeout=ANSWER_TIMEOUT)
    assert len(report.requests) == CYCLES
    assert all(request['message'] == Event.QUEUED for request in report.requests)
    # every move measured, none cut short; the force on the frame planned within the budget
    # (+0.5 %), the shaking force on the sim's force plate as planned (+0.5 %)
    assert len(report.moves) == sum(int(request[Key.MOVES]) for request in report.requests)
    assert all(move[Key.INTERRUPTED] == 'false' and int(move[Key.SAMPLES]) > 100
               for move in report.moves)
    assert report.figure(Key.PREDICTED + Key.FRAME_FORCE, report.requests) <= 1.005 * BUDGET, \
        [(request[Key.CYCLE_ID], request[Key.PREDICTED + Key.FRAME_FORCE])
         for request in report.requests]
    assert report.figure(Key.PEAK_FORCE) <= 1.005 * report.figure(Key.PREDICTED_PEAK_FORCE,
                                                                  report.requests)
    # every steady cycle as planned, within 3 %, and so their mean (the report says why not)
    planned_periods, measured_periods = report.periods
    assert report.worst_cycle_time_error <= 0.03, (report.lines(), [
        (index, planned, measured) for index, (planned, measured)
        in enumerate(zip(planned_periods, measured_periods)) if measured > 1.03 * planned])
    assert report.measured_cycle_time == pytest.approx(report.planned_cycle_time, rel=0.03), \
        report.lines()
    # the object: taken at each planned attach, let go at each planned release, carried by
    # every move to a place and by no move to a pick
    planned = [change for request in report.requests
               for change in ((float(request[Key.ATTACH_TIME]), OBJECT_MASS),
                              (float(request[Key.RELEASE_TIME]), 0.0))]
    first = float(report.requests[0][Key.START_TIME])  # what came before is the last test's
    changes = [change for change in report.object_changes if change[0] >= first]
    assert len(changes) == len(planned)
    assert np.all(np.abs(np.array(changes) - np.array(planned)).max(axis=0) <= [1.5e-3, 1e-12])
    carried = [float(move[Key.PAYLOAD]) for move in report.moves]
    assert carried[-2 * (CYCLES - 1):] == [0.0, OBJECT_MASS] * (CYCLES - 1)


@pytest.mark.parametrize('profile, ahead', [(PROFILE, REQUESTS_AHEAD), ('com_arch', 4)])
def test_every_pick_a_new_one_runs_without_a_gap(cell, robot, profile, ahead):
    """
    30 requests, each a new pick and place, ``ahead`` kept ahead of the sim (issues 16, 20).

    com_arch's plans take longer where the sim and the monitor take most of the two cores:
    four ahead leave each two more cycles' time (doc/cycles.md).
    """
    ends = random_requests(robot, RANDOM_PICKS, seed=30)
    report = cell.play_cycles(ends, LIFT, OBJECT_MASS, profile, BUDGET, timeout=ANSWER_TIMEOUT,
                              ahead=ahead)
    assert [(request['message'], request[Key.PROFILE]) for request in report.requests] == \
        [(Event.QUEUED, profile)] * RANDOM_PICKS
    # each request is the one asked for: its moves end at its place
    for request, (_, place) in zip(report.requests, ends):
        np.testing.assert_allclose(status_vector(request['place']), place,
                                   atol=1e-9)
    # no gap in the chain: the sim idles at most 1 ms a cycle between a request and the next
    assert report.idle_time <= 1e-3 * (RANDOM_PICKS - 1), report.lines()
    assert len(report.moves) == sum(int(request[Key.MOVES]) for request in report.requests)
    assert all(move[Key.INTERRUPTED] == 'false' and move[Key.PROFILE] == profile
               for move in report.moves)
    assert report.figure(Key.PREDICTED + Key.FRAME_FORCE, report.requests) <= 1.005 * BUDGET
    moves = [(move[Key.PEAK_FORCE], move[Key.PREDICTED_PEAK_FORCE]) for move in report.moves]
    assert report.figure(Key.PEAK_FORCE) <= 1.005 * report.figure(Key.PREDICTED_PEAK_FORCE,
                                                                  report.requests), \
        (report.lines(), 'each move, measured and planned, N:', moves)
    assert report.measured_cycle_time == pytest.approx(report.planned_cycle_time, rel=0.03), \
        report.lines()
    assert len(report.answer_times) == RANDOM_PICKS


def test_picks_off_a_belt_are_met_ridden_and_carried(cell, robot):
    """
    Issue 21 over the topics: objects anywhere across a belt at 0.3 m/s, as a camera sends them.

    Each object the planner takes is taken by the gripper, the tool on it, at its velocity,
    as it closes (the sim's measure, within the issue's 1 mm, 5 mm/s), the frame still as
    the tool meets it (the monitor's measure); each move carries it; the frame's budget is
    kept.  The planner may miss a few: on two cores a plan of over 2 s now and then (the sim
    and the monitor take most of them) drains the chain, and the objects after it pass
    before it can reach them (doc/cycles.md).
    """
    report = cell.play_belt_picks(BELT_PICKS, 0.3, 31, LIFT, OBJECT_MASS, 'com_arch', BUDGET,
                                  timeout=ANSWER_TIMEOUT, ahead=4)
    lines = report.lines() + report.belt_lines()
    assert len(report.missed) <= BELT_PICKS // 10, lines
    assert all(message.startswith('refused: missed: the object') for message in report.missed)
    assert len(report.requests) + len(report.missed) == BELT_PICKS
    assert all(request['message'] == Event.QUEUED and status_vector(
        request[Key.BELT_VELOCITY]) == pytest.approx([0.0, 0.3, 0.0])
        for request in report.requests)
    picks = [move for move in report.moves if Key.PICK_POSITION_ERROR in move]
    assert len(picks) == len(report.moves) == len(report.requests)  # the ride in its move
    assert all(move[Key.MISSED] == 'false' for move in picks), lines
    assert max(float(move[Key.PICK_POSITION_ERROR]) for move in picks) <= 1e-3
    assert max(float(move[Key.PICK_VELOCITY_ERROR]) for move in picks) <= 5e-3
    # the bound on the frame as the tool meets its object, from the measured wrench
    assert max(float(move[Key.FRAME_RESIDUAL_AT_PICK]) for move in picks) <= \
        1.5 * robot.frame.residual_tolerance, lines
    taken = [stamp for stamp, mass in report.object_changes
             if mass > 0.0 and stamp >= float(report.requests[0][Key.START_TIME])]
    assert len(taken) == len(report.requests)
    assert report.figure(Key.PREDICTED + Key.FRAME_FORCE, report.requests) <= 1.005 * BUDGET
