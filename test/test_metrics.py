"""Shaking metrics without ROS: tare, static moment, moves, buffers, the statuses' values."""

from dataclasses import replace
import math
from types import SimpleNamespace

from delta_balance import load_robot, plan_move
from delta_balance.analysis.buffer import SampleBuffer
from delta_balance.analysis.records import ExecutedMove, JointSeries, Status, WrenchSeries
from delta_balance.analysis.segmenter import MoveSegmenter, segment_moves
from delta_balance.analysis.shaking import (evaluate_move, frame_keys, frame_residual_at,
                                            static_model_wrench, TARE_WINDOW)
from delta_balance.model.description import GRAVITY
from delta_balance.model.frame import Frame, FrameMode
from delta_balance.planning.paper import PAPER_MOVE, summary
from delta_balance.protocol import (Event, Key, Level, Source, status_dict, status_text,
                                    status_values, status_vector, TRUE)
from helpers import force_plate, OFFSET_FORCE, OFFSET_MOMENT, REST_SAMPLES, START
import numpy as np
import pytest

PLANNER, SIM = Source.PLANNER, Source.SIM


@pytest.fixture(scope='module')
def robot():
    robot = load_robot()
    assert robot.upper_arm_at_elbow == 1.0  # no mass left at A_i: the weight is M S x g
    return robot


@pytest.fixture(scope='module', params=[0.0, 4.0])
def plan(robot, request):
    return plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                     payload=request.param)


def paper_move_record(plan):
    return ExecutedMove(trajectory_id='1', start=START, end=START + plan.duration,
                        payload=plan.payload, profile=plan.profile)


def test_a_status_reads_back_what_its_values_were_written_as():
    written = {Key.PAYLOAD: 0.1 + 0.2, 'start': np.array([0.1, -0.2, 1.0 / 3.0]),
               Key.TRANSIENT: True, Key.TRAJECTORY_ID: 7}
    status = SimpleNamespace(message=Event.PLANNED, level=Level.OK, values=[
        SimpleNamespace(key=key, value=status_text(value)) for key, value in written.items()])
    values = status_values(status)
    assert set(values) == set(written)
    assert float(values[Key.PAYLOAD]) == 0.1 + 0.2  # repr precision: exactly
    assert np.array_equal(status_vector(values['start']), written['start'])
    assert (values[Key.TRANSIENT], values[Key.TRAJECTORY_ID]) == (TRUE, '7')
    assert status_dict(status) == dict(values, message=Event.PLANNED, level=Level.OK)


def test_the_known_shaking_comes_back_tared(robot, plan):
    wrench, joints = force_plate(plan)
    metrics = evaluate_move(robot, paper_move_record(plan), wrench, joints)
    assert metrics.samples == len(plan.t)
    assert metrics.duration == pytest.approx(plan.duration)
    assert metrics.tare.samples == round(TARE_WINDOW / plan.t[1])
    np.testing.assert_allclose(metrics.tare.force, OFFSET_FORCE, atol=1e-9)
    np.testing.assert_allclose(metrics.tare.moment, OFFSET_MOMENT, atol=1e-9)
    np.testing.assert_allclose(metrics.force, plan.shaking_force, atol=1e-8)
    np.testing.assert_allclose(metrics.moment, plan.shaking_moment, atol=1e-8)
    assert metrics.peak_force == pytest.approx(plan.peak_shaking_force, rel=1e-12)
    assert metrics.peak_moment == pytest.approx(plan.peak_shaking_moment, rel=1e-12)
    magnitude = np.linalg.norm(plan.shaking_force, axis=1)
    assert metrics.rms_force == pytest.approx(math.sqrt(np.mean(magnitude ** 2)), rel=1e-12)
    assert metrics.rms_force < metrics.peak_force
    # The frame's figures of the measured move are those the plan predicts.
    predicted = summary(plan, robot)
    figures = metrics.figures()
    for key in ('frame_residual_amplitude', 'frame_worst_residual_amplitude',
                'frame_settling_time'):
        assert figures[key] == pytest.approx(predicted[key], rel=1e-6), key
    assert figures['frame_mode_residual_amplitudes'] == pytest.approx(
        [mode['residual_amplitude'] for mode in predicted['frame']], rel=1e-6)


def test_a_constant_tare_would_take_the_weight_shift_for_shaking(robot, plan):
    """The weight's moment moves by M dS x g: the static moment must follow the joints."""
    wrench, joints = force_plate(plan, shaking=False)
    metrics = evaluate_move(robot, paper_move_record(plan), wrench, joints)
    assert metrics.peak_moment < 1e-8
    rest_mean = wrench.moment[:REST_SAMPLES].mean(axis=0)
    constant_tare = np.linalg.norm(wrench.moment[REST_SAMPLES:] - rest_mean, axis=1).max()
    shift = plan.com_positions[-1] - plan.com_positions[0]
    expected = plan.moving_mass * np.linalg.norm(np.cross(shift, GRAVITY))
    assert constant_tare == pytest.approx(expected, rel=1e-9)
    assert constant_tare > 50.0  # N m, for the paper's move


def test_the_tare_leaves_out_the_sample_at_the_start_of_the_rest(robot, plan):
    """
    The sample stamped at the move before's done or at an object change is no rest.

    Its step takes the change (the last of the braking, the new weight), which the sim's
    wrench reads far off: in the tare's mean it put the next move's peak up to 3 % up.
    """
    wrench, joints = force_plate(plan)
    rest_start = wrench.stamp[REST_SAMPLES - 20]
    wrench.force[REST_SAMPLES - 20] += [0.0, 0.0, 500.0]
    move = replace(paper_move_record(plan), rest_start=rest_start)
    metrics = evaluate_move(robot, move, wrench, joints)
    assert metrics.tare.samples == 19
    np.testing.assert_allclose(metrics.force, plan.shaking_force, atol=1e-8)


def test_joint_states_at_other_times_are_interpolated(robot):
    """Joints at half the wrench rate, moving at constant speed: the static moment holds."""
    stamps = np.arange(0.0, 0.4, 0.001)
    joint_stamps = stamps[::2]
    start, end = np.full(3, -0.95), np.array([-0.7, -1.1, -0.85])

    def positions(t):
        return start + (end - start) * (t[:, None] / 0.4)

    force, moment = static_model_wrench(robot, 0.0, positions(stamps))
    wrench = WrenchSeries(stamps, stamps, force + OFFSET_FORCE, moment + OFFSET_MOMENT)
    joints = JointSeries(joint_stamps, joint_stamps, positions(joint_stamps))
    metrics = evaluate_move(robot, ExecutedMove('1', start=0.2, end=0.38), wrench, joints)
    assert metrics.samples == 181
    assert metrics.peak_force < 1e-9 and metrics.peak_moment < 1e-9


def test_a_move_without_joint_states_has_no_figures(robot, plan):
    wrench, _ = force_plate(plan)
    empty = JointSeries(np.empty(0), np.empty(0), np.empty((0, 3)))
    metrics = evaluate_move(robot, paper_move_record(plan), wrench, empty)
    assert metrics.samples == 0 and math.isnan(metrics.peak_force)


def status(receive_time, name, message, stamp=0.0, level=0, **values):
    return Status(receive_time=receive_time, stamp=stamp, name=name, level=level,
                  message=message, values={key: str(value) for key, value in values.items()})


def plan_status(receive_time, profile, payload, force, digest, **values):
    """Return the planner's status of the trajectory of ``digest``."""
    return status(receive_time, PLANNER, 'planned', profile=profile, payload=payload,
                  predicted_peak_force=force, predicted_peak_moment=force / 2,
                  trajectory_digest=digest, **values)


def feed(segmenter, events):
    """Feed ('sample', receive, stamp) and Status events in order; return the moves."""
    moves = []
    for event in events:
        moves += segmenter.on_sample(*event[1:]) if isinstance(event, tuple) else \
            segmenter.on_status(event)
    return moves


def samples(first, last, period=0.001, receive_offset=100.0):
    return [('sample', stamp + receive_offset, stamp)
            for stamp in np.arange(first, last + period / 2, period)]


def offline(events):
    """Cut the same events into moves with ``segment_moves``, as from a bag."""
    statuses = [event for event in events if isinstance(event, Status)]
    rows = [event[1:] for event in events if isinstance(event, tuple)]
    receive, stamps = (np.array(column) for column in zip(*rows))
    wrench = WrenchSeries(receive, stamps, np.zeros((len(rows), 3)), np.zeros((len(rows), 3)))
    return segment_moves(statuses, wrench)


def test_a_move_takes_the_plan_of_its_trajectory_digest():
    events = (samples(1.0, 1.5)
              + [plan_status(101.5, 'com_bangbang', 4.0, 1888.0, 'a'),
                 status(101.5, SIM, 'accepted', trajectory_id=1, trajectory_digest='a'),
                 plan_status(101.6, 'platform_quintic', 0.0, 2186.0, 'b'),  # the sim is busy
                 status(101.6, SIM, 'rejected', level=2, trajectory_id=2, reason='busy'),
                 status(101.6, SIM, 'executing', stamp=1.6, trajectory_id=1,
                        trajectory_digest='a')]
              + samples(1.501, 1.8)
              + [status(101.8, SIM, 'done', stamp=1.73, trajectory_id=1, trajectory_digest='a')])
    moves = feed(MoveSegmenter(), events)
    assert moves == [ExecutedMove(trajectory_id='1', start=1.6, end=1.73,
                                  profile='com_bangbang', payload=4.0,
                                  predicted_peak_force=1888.0, predicted_peak_moment=944.0)]
    assert offline(events) == moves


def test_a_move_whose_plan_comes_after_the_sims_answers_takes_it():
    """
    The planner publishes a trajectory, then its status: the sim may answer first.

    Each move takes the status of its own trajectory: not the one received last before it
    (the move before's), nor an earlier one of the same trajectory (platform_quintic does
    not depend on the payload; the sim rejected that one).
    """
    def move(first_stamp, number, digest, late_plan):
        start, end = first_stamp + 0.1, first_stamp + 0.2
        return (samples(first_stamp, start)
                + [status(100.0 + start, SIM, 'accepted', trajectory_id=number,
                          trajectory_digest=digest),
                   status(100.0 + start, SIM, 'executing', stamp=start, trajectory_id=number,
                          trajectory_digest=digest),
                   late_plan]
                + samples(start + 0.001, end)
                + [status(100.0 + end, SIM, 'done', stamp=end, trajectory_id=number,
                          trajectory_digest=digest)])

    events = ([plan_status(101.0, 'platform_quintic', 0.0, 2186.0, 'out')]
              + samples(1.0, 1.05)
              + [status(101.05, SIM, 'executing', stamp=1.05, trajectory_id=1,
                        trajectory_digest='out')]
              + samples(1.051, 1.15)
              + [status(101.15, SIM, 'done', stamp=1.15, trajectory_id=1,
                        trajectory_digest='out')]
              + move(1.2, 2, 'back', plan_status(101.3, 'com_bangbang', 4.0, 1888.0, 'back'))
              + [plan_status(101.45, 'platform_quintic', 0.0, 2186.0, 'out'),
                 status(101.45, SIM, 'rejected', level=2, trajectory_id=3, reason='busy')]
              + move(1.5, 4, 'out', plan_status(101.6, 'platform_quintic', 4.0, 2500.0, 'out')))
    moves = feed(MoveSegmenter(), events)
    assert [(move.trajectory_id, move.profile, move.payload, move.predicted_peak_force,
             move.interrupted) for move in moves] == [
        ('1', 'platform_quintic', 0.0, 2186.0, False), ('2', 'com_bangbang', 4.0, 1888.0, False),
        ('4', 'platform_quintic', 4.0, 2500.0, False)]
    assert offline(events) == moves


def test_a_move_without_a_plan_of_its_trajectory_is_unknown():
    """A trajectory the planner did not send (a plan of another is not its plan)."""
    events = (samples(1.0, 1.2) + [plan_status(101.0, 'com_bangbang', 4.0, 1888.0, 'a'),
                                   status(101.2, SIM, 'executing', stamp=1.2, trajectory_id=1,
                                          trajectory_digest='b')]
              + samples(1.201, 1.3)
              + [status(101.3, SIM, 'done', stamp=1.3, trajectory_id=1, trajectory_digest='b')])
    (move,) = feed(MoveSegmenter(), events)
    assert (move.profile, move.payload, math.isnan(move.predicted_peak_force)) == \
        ('unknown', 0.0, True)


def test_a_bag_from_before_digests_gives_each_move_the_plan_before_it():
    """Neither side named trajectories then: the planner's status came before each trajectory."""
    def move(first_stamp, number, plan):
        start, end = first_stamp + 0.1, first_stamp + 0.2
        return ([plan] + samples(first_stamp, start)
                + [status(100.0 + start, SIM, 'executing', stamp=start, trajectory_id=number)]
                + samples(start + 0.001, end)
                + [status(100.0 + end, SIM, 'done', stamp=end, trajectory_id=number)])

    events = (move(1.0, 1, status(101.0, PLANNER, 'planned', profile='com_bangbang',
                                  payload=4.0, predicted_peak_force=1888.0))
              + move(1.3, 2, status(101.3, PLANNER, 'planned', profile='platform_quintic',
                                    payload=0.0, predicted_peak_force=2186.0)))
    moves = feed(MoveSegmenter(), events)
    assert [(move.trajectory_id, move.profile, move.payload) for move in moves] == [
        ('1', 'com_bangbang', 4.0), ('2', 'platform_quintic', 0.0)]
    assert offline(events) == moves


def test_queued_moves_take_their_plans_by_digest_whatever_the_order_of_the_statuses():
    """
    A cycle's moves are planned, sent and accepted before the first one runs.

    The sim accepts the second while the first runs (queued, no interruption), and its
    ``accepted`` may come before the planner's status of that move: the digests match them.
    """
    def planned(receive_time, payload, digest, start_time):
        return plan_status(receive_time, 'com_shaped', payload, 1000.0 + payload, digest,
                           start_time=start_time)

    events = (samples(1.0, 1.2)
              + [planned(101.2, 0.0, 'pick', 1.3),
                 status(101.2, SIM, 'accepted', trajectory_id=1, start_time=1.3,
                        trajectory_digest='pick'),
                 status(101.21, SIM, 'accepted', trajectory_id=2, start_time=1.6,
                        trajectory_digest='place'),
                 planned(101.22, 2.0, 'place', 1.6),  # after the sim's answer to it
                 status(101.22, PLANNER, 'queued', cycle_id=1, payload=0.0)]
              + samples(1.201, 1.3)
              + [status(101.3, SIM, 'executing', stamp=1.3, trajectory_id=1,
                        trajectory_digest='pick')]
              + samples(1.301, 1.5) + [status(101.5, SIM, 'done', stamp=1.5, trajectory_id=1)]
              + samples(1.501, 1.6)
              + [status(101.6, SIM, 'executing', stamp=1.6, trajectory_id=2,
                        trajectory_digest='place')]
              + samples(1.601, 1.8) + [status(101.8, SIM, 'done', stamp=1.8, trajectory_id=2)])
    moves = feed(MoveSegmenter(), events)
    assert [(move.trajectory_id, move.payload, move.predicted_peak_force, move.interrupted)
            for move in moves] == [('1', 0.0, 1000.0, False), ('2', 2.0, 1002.0, False)]
    assert offline(events) == moves


def test_the_tare_window_starts_after_the_previous_move():
    events = (samples(1.0, 1.2) + [status(101.2, SIM, 'executing', stamp=1.2, trajectory_id=1)]
              + samples(1.201, 1.3) + [status(101.3, SIM, 'done', stamp=1.3, trajectory_id=1)]
              + samples(1.301, 1.35)
              + [status(101.35, SIM, 'executing', stamp=1.35, trajectory_id=2)]
              + samples(1.351, 1.4) + [status(101.4, SIM, 'done', stamp=1.4, trajectory_id=2)])
    first, second = feed(MoveSegmenter(), events)
    assert first.rest_start == -math.inf and second.rest_start == 1.3
    assert first.profile == 'unknown' and math.isnan(first.predicted_peak_force)


def test_a_silent_sim_interrupts_the_move_at_its_last_sample():
    segmenter = MoveSegmenter(silence_timeout=2.0)
    events = samples(1.0, 1.2) + [status(101.2, SIM, 'executing', stamp=1.2,
                                         trajectory_id=7)] + samples(1.201, 1.25)
    assert feed(segmenter, events) == []
    assert segmenter.check_silence(101.25 + 1.9) == []
    moves = segmenter.check_silence(101.25 + 2.1)
    assert [(move.trajectory_id, move.end, move.interrupted) for move in moves] == \
        [('7', pytest.approx(1.25), True)]
    late = samples(1.4, 1.5) + [status(101.5, SIM, 'done', stamp=1.5, trajectory_id=7)]
    assert feed(segmenter, late) == []  # its done, after the gap, ends nothing


def test_a_sim_silent_from_the_start_of_a_move_gives_well_formed_figures(robot):
    # The sim dies right after `executing`: none of the move's samples reach the monitor.
    segmenter = MoveSegmenter(silence_timeout=2.0)
    events = samples(1.0, 1.2) + [plan_status(101.2, 'com_bangbang', 0.0, 1513.5, 'a'),
                                  status(101.2, SIM, 'accepted', trajectory_id=3),
                                  status(101.2, SIM, 'executing', stamp=1.2, trajectory_id=3,
                                         trajectory_digest='a')]
    assert feed(segmenter, events) == []
    (move,) = segmenter.check_silence(101.2 + 2.1)
    assert (move.trajectory_id, move.interrupted, move.start, move.end) == ('3', True, 1.2, 1.2)
    wrench = WrenchSeries.from_rows([(receive, stamp, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
                                     for _, receive, stamp in samples(1.0, 1.2)])
    joints = JointSeries(wrench.receive_time, wrench.stamp,
                         np.tile(plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.start, 0.1)
                                 .joint_positions[0], (len(wrench.stamp), 1)))
    figures = evaluate_move(robot, move, wrench, joints).figures()
    assert (figures['samples'], figures['duration'], figures['interrupted']) == (0, 0.0, True)
    assert figures['predicted_peak_force'] == 1513.5
    assert [key for key, value in figures.items() if value is None] == \
        ['peak_force', 'rms_force', 'peak_moment', 'rms_moment', 'frame_residual_amplitude',
         'frame_worst_residual_amplitude', 'frame_settling_time',
         'frame_mode_residual_amplitudes']
    assert not any(isinstance(value, float) and math.isnan(value) for value in figures.values())


def test_a_gap_in_recorded_samples_interrupts_the_move_offline():
    events = (samples(1.0, 1.2) + [status(101.2, SIM, 'executing', stamp=1.2, trajectory_id=7)]
              + samples(1.201, 1.25) + samples(1.26, 1.3, receive_offset=103.0)
              + [status(104.3, SIM, 'done', stamp=1.3, trajectory_id=7)])
    (move,) = offline(events)
    assert move.interrupted and move.end == pytest.approx(1.25)


def test_a_restarted_sim_interrupts_the_move_and_starts_a_new_time_line():
    events = (samples(1.0, 1.2) + [status(101.2, SIM, 'executing', stamp=1.2, trajectory_id=3)]
              + samples(1.201, 1.25) + samples(0.0, 0.2, receive_offset=101.3)
              + [status(101.5, SIM, 'accepted', trajectory_id=1),
                 status(101.5, SIM, 'executing', stamp=0.2, trajectory_id=1)]
              + samples(0.201, 0.3, receive_offset=101.3)
              + [status(101.6, SIM, 'done', stamp=0.3, trajectory_id=1)])
    interrupted, after = feed(MoveSegmenter(), events)
    assert interrupted.trajectory_id == '3' and interrupted.interrupted
    assert interrupted.end == pytest.approx(1.25)
    assert not after.interrupted and after.epoch == pytest.approx(101.3)
    assert after.rest_start == -math.inf
    assert offline(events) == [interrupted, after]


def test_another_trajectory_or_the_end_of_data_interrupts_the_move():
    segmenter = MoveSegmenter()
    events = (samples(1.0, 1.1) + [status(101.1, SIM, 'executing', stamp=1.1, trajectory_id=4)]
              + samples(1.101, 1.15)
              + [status(101.15, SIM, 'executing', stamp=1.15, trajectory_id=5)])
    (first,) = feed(segmenter, events)
    assert (first.trajectory_id, first.interrupted) == ('4', True)
    (second,) = segmenter.finish()
    assert (second.trajectory_id, second.interrupted, second.start) == ('5', True, 1.15)


def test_the_sample_buffer_keeps_the_latest_rows_in_order():
    buffer = SampleBuffer(width=2, capacity=4)
    assert np.isnan(buffer.latest).all() and len(buffer.rows()) == 0
    for value in range(3):
        buffer.append((value, -value))
    np.testing.assert_array_equal(buffer.rows(), [[0, 0], [1, -1], [2, -2]])
    for value in range(3, 7):
        buffer.append((value, -value))
    np.testing.assert_array_equal(buffer.rows()[:, 0], [3, 4, 5, 6])
    assert buffer.latest[0] == 6 and buffer.oldest[0] == 3


def test_a_new_payload_starts_the_rest_window_again():
    events = (samples(1.0, 1.2) + [status(101.15, SIM, 'carrying', stamp=1.15, payload=4.0),
                                   status(101.2, SIM, 'executing', stamp=1.2, trajectory_id=1)]
              + samples(1.201, 1.3) + [status(101.3, SIM, 'done', stamp=1.3, trajectory_id=1)])
    (move,) = feed(MoveSegmenter(), events)
    assert move.rest_start == 1.15  # the tare takes no sample at the old weight
    assert offline(events) == [move]


def test_a_move_that_picks_off_a_belt_takes_the_sims_pick_errors_and_a_miss():
    """The gripper's errors come in the sim's carrying (or missed) status during the move."""
    for message, missed in (('carrying', False), ('missed', True)):
        events = (samples(1.0, 1.5)
                  + [plan_status(101.5, 'com_arch', 0.0, 1000.0, 'a'),
                     status(101.6, SIM, 'executing', stamp=1.6, trajectory_id=1,
                            trajectory_digest='a')]
                  + samples(1.501, 1.7)
                  + [status(101.7, SIM, message, stamp=1.7, payload=2.0, object_mass=2.0,
                            pick_position_error=2.5e-4, pick_velocity_error=1e-4)]
                  + samples(1.701, 1.9)
                  + [status(101.9, SIM, 'done', stamp=1.9, trajectory_id=1,
                            trajectory_digest='a')])
        move, = feed(MoveSegmenter(), events)
        assert (move.pick_position_error, move.pick_velocity_error, move.missed) == \
            (2.5e-4, 1e-4, missed)
        assert offline(events) == [move]
    at_rest, = feed(MoveSegmenter(), events[:len(samples(1.0, 1.5)) + 2] + [
        status(101.9, SIM, 'done', stamp=1.9, trajectory_id=1, trajectory_digest='a')])
    assert math.isnan(at_rest.pick_position_error) and not at_rest.missed


def test_a_belt_moves_plan_gives_it_the_time_its_tool_meets_the_object():
    events = (samples(1.0, 1.5) + [plan_status(101.5, 'com_arch', 0.0, 1000.0, 'a',
                                               pick_time=0.123),
                                   status(101.6, SIM, 'executing', stamp=1.6, trajectory_id=1,
                                          trajectory_digest='a')]
              + samples(1.501, 1.9)
              + [status(101.9, SIM, 'done', stamp=1.9, trajectory_id=1, trajectory_digest='a')])
    move, = feed(MoveSegmenter(), events)
    assert move.pick_time == 0.123 and offline(events) == [move]
    at_rest, = feed(MoveSegmenter(), [plan_status(101.5, 'com_arch', 0.0, 1000.0, 'a')]
                    + events[len(samples(1.0, 1.5)) + 1:])
    assert math.isnan(at_rest.pick_time)


def test_the_frames_residual_at_a_pick_is_the_free_amplitude_of_its_state_then():
    """
    A constant force F on one mode from rest, and at t_p the closed form of its step response.

    x = F/k (1 - e^(-zeta w t) (cos w_d t + zeta w / w_d sin w_d t)), x' = F/k w^2 / w_d
    e^(-zeta w t) sin w_d t; what comes after t_p does not count.
    """
    omega, damping, mass, force = 2.0 * math.pi * 20.0, 0.02, 400.0, 300.0
    frame = Frame((FrameMode(np.array([1.0, 0.0, 0.0]), omega / (2.0 * math.pi), damping,
                             mass),), 0.0, 5e-5, 5e-5)
    t = np.linspace(0.0, 0.5, 2001)
    pick_time = t[987]
    load = np.zeros((len(t), 3))
    load[:, 0] = np.where(t <= pick_time, force, -5.0 * force)
    damped, static = omega * math.sqrt(1.0 - damping ** 2), force / (mass * omega ** 2)
    decay = math.exp(-damping * omega * pick_time)
    x = static * (1.0 - decay * (math.cos(damped * pick_time)
                                 + damping * omega / damped * math.sin(damped * pick_time)))
    v = static * omega ** 2 / damped * decay * math.sin(damped * pick_time)
    expected = math.hypot(x, (v + damping * omega * x) / damped)
    assert frame_residual_at(frame, t, load, pick_time) == pytest.approx(expected, rel=1e-9)
    keys = frame_keys(frame, t, load, pick_time)
    assert keys[Key.FRAME_RESIDUAL_AT_PICK] == pytest.approx(expected, rel=1e-9)
    assert keys[Key.FRAME_RESIDUAL_AMPLITUDE] != pytest.approx(expected, rel=1e-3)
    assert Key.FRAME_RESIDUAL_AT_PICK not in frame_keys(frame, t, load)
    assert frame_residual_at(frame, t, load, -1.0) is None
