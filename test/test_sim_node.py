"""
sim_node in-process: a private context, one executor spinning the sim and a probe node.

The probe plays the planner and the monitor: it sends trajectories and the payload, and
collects sim/status, joint states, wrenches and /clock.  Unless a test says otherwise the sim
does not run in real time, which makes the moves quick; every wait is on a condition.
"""

import math
import time
import xml.etree.ElementTree as ElementTree

from delta_balance import protocol
from delta_balance.model.description import config_directory, GRAVITY
from delta_balance.model.kinematics import forward_kinematics, inverse_kinematics
from delta_balance.model.mass_model import PointMasses
from delta_balance.nodes import support
from delta_balance.nodes.planner_node import object_schedule_message
from delta_balance.nodes.sim_node import SimNode
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from ros_helpers import hold_message, plan_message, trajectory_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

pytestmark = pytest.mark.integration

TIMEOUT = 60.0  # s of wall time for any one condition, generous for a loaded 2-core CI
NANOSECONDS = 1_000_000_000
FLOOD = 500  # trajectories in the burst of the flood test


def test_executes_a_planned_move_to_its_end(make_probe, paper_plan):
    probe = make_probe()
    message = plan_message(paper_plan)
    accepted = probe.send(message)
    assert (accepted['message'], accepted['level']) == ('accepted', DiagnosticStatus.OK)
    assert accepted['name'] == 'delta_balance/sim'
    assert float(accepted['duration']) == pytest.approx(paper_plan.duration)
    trajectory_id = accepted['trajectory_id']
    done = probe.status(trajectory_id, 'done')
    statuses = [status for status in probe.statuses if status['trajectory_id'] == trajectory_id]
    assert [status['message'] for status in statuses] == ['accepted', 'executing', 'done']
    # each names the trajectory as the planner's status of it does
    assert {status[protocol.Key.TRAJECTORY_DIGEST] for status in statuses} == \
        {protocol.trajectory_digest(message)}
    assert done['saturated'] == 'false'
    # The servo follows within a step unless its torque saturates, which it does not here.
    assert 0.0 <= float(done['max_tracking_error']) < 1e-6, done
    final = paper_plan.joint_positions[-1]
    probe.spin_until(lambda: np.abs(np.array(probe.joint_state.position) - final).max()
                     < 1e-3, f'the joints to settle at {final.tolist()}')
    assert list(probe.joint_state.name) == list(paper_plan.joint_names)


def test_future_stamp_starts_then(make_probe, robot):
    rate = 50  # Hz: 20 s of simulated time ahead is about a second of wall time
    probe = make_probe(rate=float(rate))
    start_ns = probe.sim.now_ns() + 20 * NANOSECONDS
    accepted = probe.send(hold_message(robot, probe.joint_state.position, stamp_ns=start_ns))
    executing = probe.status(accepted['trajectory_id'], 'executing')
    assert accepted['stamp'] < start_ns - NANOSECONDS // rate < executing['stamp'] <= start_ns


def bad_trajectories(robot, current):
    """(kind, message, a fragment of the reason), one per way a trajectory is refused."""
    names = robot.joint_names
    later = [0.1, 0.2]
    beyond = np.array(current)
    beyond[1] = robot.position_max + 0.1
    too_fast = np.full((2, 3), 2.0 * robot.velocity_max)
    jump = np.array(current) + [0.0, 0.0, 0.2]
    return [
        ('no points', trajectory_message(names, [], []), 'no points'),
        ('unknown joint', trajectory_message(names[:2] + ('elbow',), [0.1], [current]),
         "unknown joint 'elbow'"),
        ('missing joint', trajectory_message(names[:2], [0.1], [current[:2]]),
         f'{names[2]!r} is missing'),
        ('repeated joint', trajectory_message(names[:2] + names[:1], [0.1], [current]),
         'named twice'),
        ('wrong size', trajectory_message(names, [0.1], [current[:2]]), '2 positions'),
        ('non-increasing times', trajectory_message(names, [0.2, 0.2], [current, current]),
         'is not after'),
        ('NaN', trajectory_message(names, later, [current, [math.nan, 0.0, 0.0]]), 'nan'),
        ('inf', trajectory_message(names, later, [current, current],
                                   velocities=[[0.0] * 3, [0.0, math.inf, 0.0]]), 'inf'),
        ('position limit', trajectory_message(names, later, [current, beyond]),
         'joints.position_max'),
        ('velocity limit', trajectory_message(names, later, [current, current], too_fast),
         'joints.velocity_max'),
        ('jump', trajectory_message(names, later, [jump, jump]), 'a jump'),
    ]


def test_refuses_each_bad_trajectory_then_accepts_a_good_one(make_probe, robot):
    probe = make_probe()
    current = list(probe.joint_state.position)
    for kind, message, reason in bad_trajectories(robot, current):
        status = probe.send(message)
        assert (status['message'], status['level']) == ('rejected', DiagnosticStatus.ERROR), \
            (kind, status)
        assert reason in status['reason'], (kind, status['reason'])
        accepted = probe.send(hold_message(robot, current))
        assert accepted['message'] == 'accepted', (kind, accepted)
        probe.status(accepted['trajectory_id'], 'done')


def test_refuses_a_trajectory_while_busy(make_probe, robot):
    probe = make_probe(rate=200.0)  # the 2 s move lasts about a second of wall time
    current = list(probe.joint_state.position)
    first = probe.send(hold_message(robot, current, duration=2.0))
    assert first['message'] == 'accepted'
    second = probe.send(hold_message(robot, current))
    # 'busy: ...' whether the first has started yet or not
    assert second['message'] == 'rejected' and second['reason'].startswith('busy: '), second
    assert second['trajectory_id'] == first['trajectory_id'] + 1
    done = probe.status(first['trajectory_id'], 'done')
    assert done['stamp'] > second['stamp']  # the refusal came while the first one ran
    third = probe.send(hold_message(robot, current))
    assert third['message'] == 'accepted', third


def test_a_flood_of_trajectories_leaves_the_running_move_and_the_node_alone(make_probe, robot):
    """
    FLOOD trajectories, good and bad, in one burst while a move runs.

    Every trajectory the sim takes gets exactly one status (trajectory ids count them),
    here ``busy``; DDS keeps at most the subscription's depth of a burst waiting, and drops
    the older ones unanswered (the bound, in sim_node's docstring).
    """
    probe = make_probe(real_time=True, rate=100.0)  # the move lasts its duration
    current = list(probe.joint_state.position)
    running = probe.send(hold_message(robot, current, duration=5.0))
    probe.status(running['trajectory_id'], 'executing')
    bad = [message for _, message, _ in bad_trajectories(robot, current)]
    for index in range(FLOOD):
        probe.trajectories.publish(bad[index // 2 % len(bad)] if index % 2
                                   else hold_message(robot, current))
    flood_end = probe.sim.now_ns()
    done = probe.status(running['trajectory_id'], 'done')
    assert flood_end < done['stamp'], 'the flood outlasted the move: nothing to show'
    assert done['saturated'] == 'false' and float(done['max_tracking_error']) < 1e-6
    probe.trajectories.publish(hold_message(robot, current, duration=0.25))
    after = probe.spin_until(lambda: next((status for status in probe.statuses
                                           if status.get('duration') == '0.25'), None),
                             'the answer to the trajectory after the flood')
    assert after['message'] == 'accepted', after
    probe.status(after['trajectory_id'], 'done')

    answers = {}
    for status in probe.statuses:
        answers.setdefault(status['trajectory_id'], []).append(status)
    assert sorted(answers) == list(range(1, after['trajectory_id'] + 1))
    flood = [answers[number] for number in range(running['trajectory_id'] + 1,
                                                 after['trajectory_id'])]
    assert support.RELIABLE.depth <= len(flood) <= FLOOD
    for (status, *more) in flood:
        assert not more and status['message'] == 'rejected' \
            and status['reason'].startswith('busy'), (status, more)
        assert status['stamp'] < done['stamp']


@pytest.mark.parametrize('real_time, rate', [(False, 500.0), (True, 1000.0)])
def test_publishes_the_wrench_at_the_rate_in_sim_time(make_probe, robot, real_time, rate):
    probe = make_probe(real_time=real_time, rate=rate)
    wrenches = probe.record(WrenchStamped, protocol.BASE_WRENCH)
    clock = probe.record(Clock, protocol.CLOCK)
    probe.spin_until(lambda: len(wrenches) > 500, '500 wrenches')
    assert {wrench.header.frame_id for wrench in wrenches} == {'delta_base'}
    stamps = np.array([wrench.header.stamp.sec * NANOSECONDS + wrench.header.stamp.nanosec
                       for wrench in wrenches])
    period = round(NANOSECONDS / rate)
    steps = np.diff(stamps)
    # Every state is one step of 1 / rate of simulated time after the last (best effort
    # may lose one, which shows as a multiple).
    assert np.all(steps % period == 0) and np.all(steps > 0), np.unique(steps)
    assert np.median(steps) == period
    force = np.array([[w.wrench.force.x, w.wrench.force.y, w.wrench.force.z]
                      for w in wrenches[-10:]])
    weight = PointMasses.of(robot).weight * GRAVITY
    np.testing.assert_allclose(force, np.broadcast_to(weight, force.shape),
                               atol=0.01 * np.linalg.norm(weight))
    assert bool(clock) != real_time


def test_a_default_and_a_sensor_data_subscriber_both_get_the_streams(make_probe):
    # The line everyone writes first, depth 10, and the sensor-data profile: both must match
    # the sim's reliable 1 kHz streams.  Taken in batches, so the executor keeps up.
    probe = make_probe(real_time=True, rate=1000.0)
    readers = [probe.node.create_subscription(message_type, topic, lambda _: None, qos,
                                              callback_group=support.ReadOnDemand())
               for message_type, topic in ((WrenchStamped, protocol.BASE_WRENCH),
                                           (JointState, protocol.JOINT_STATES))
               for qos in (10, qos_profile_sensor_data)]
    stamps = [[] for _ in readers]

    def take():
        for reader, received in zip(readers, stamps):
            received += [message.header.stamp.sec * NANOSECONDS + message.header.stamp.nanosec
                         for message, _ in support.take_all(reader)]
        return all(len(received) > 1500 for received in stamps)

    probe.spin_until(lambda: all(reader.get_publisher_count() for reader in readers),
                     'the streams to match')
    deadline = time.monotonic() + TIMEOUT
    while not take():  # every 1 ms at most: a depth-5 reader keeps what came meanwhile
        assert time.monotonic() < deadline, 'timed out waiting for 1.5 s of every stream'
        probe.executor.spin_once(timeout_sec=0.001)
    # At 1 kHz, in order.  How much a shallow reader loses while this process is busy (it
    # steps the physics too) is the machine's load, not the sim's: 50-90 % kept, seen here.
    for received in stamps:
        steps = np.diff(received[10:])
        assert np.all(steps > 0) and np.median(steps) == 1_000_000  # ns: one step


def test_carries_the_payload_it_is_told(make_probe, robot):
    probe = make_probe()
    wrenches = probe.record(WrenchStamped, protocol.BASE_WRENCH)
    loaded = PointMasses.of(robot, 4.0).weight * GRAVITY[2]
    probe.payload.publish(Float64(data=4.0))
    probe.spin_until(lambda: wrenches and abs(wrenches[-1].wrench.force.z - loaded) < 0.5,
                     f'the static base force to reach {loaded:.1f} N')
    accepted = probe.send(hold_message(robot, probe.joint_state.position))
    assert float(accepted['payload']) == 4.0


def test_validates_its_parameters(make_probe, rclpy_context):
    for name, value, reason in (('rate', 0.5, 'rate'),
                                ('robot_config', '/nonexistent/robot.yaml', 'cannot read')):
        with pytest.raises(InvalidParameterValueException, match=reason):
            SimNode(context=rclpy_context, parameter_overrides=[Parameter(name, value=value)])
    sim = make_probe().sim
    for name, value in (('start_tolerance', -0.1), ('start_tolerance', math.nan),
                        ('rate', 2000.0), ('real_time', True)):
        old = sim.get_parameter(name).value
        [result] = sim.set_parameters([Parameter(name, value=value)])
        assert not result.successful, (name, value)
        assert sim.get_parameter(name).value == old
    [result] = sim.set_parameters([Parameter('start_tolerance', value=0.1)])
    assert result.successful and sim.get_parameter('start_tolerance').value == 0.1


def test_a_compliant_frame_needs_a_frame_section_and_then_executes(make_probe, rclpy_context,
                                                                   robot):
    light = str(config_directory() / 'light_delta.yaml')  # a description without a frame
    with pytest.raises(InvalidParameterValueException, match='has no frame section'):
        SimNode(context=rclpy_context, parameter_overrides=[
            Parameter('robot_config', value=light), Parameter('compliant_frame', value=True)])
    probe = make_probe(compliant_frame=True)
    accepted = probe.send(hold_message(robot, probe.joint_state.position))
    assert accepted['message'] == 'accepted'
    done = probe.status(accepted['trajectory_id'], 'done')
    assert done['saturated'] == 'false'


def test_robot_description_carries_the_urdf_the_sim_builds(make_probe, robot):
    probe = make_probe()
    received = []
    probe.node.create_subscription(String, protocol.ROBOT_DESCRIPTION, received.append,
                                   support.LATCHED)  # as robot_state_publisher's readers
    probe.spin_until(lambda: received, 'the latched robot_description')
    urdf = ElementTree.fromstring(received[0].data)
    assert urdf.tag == 'robot' and urdf.get('name') == robot.name
    revolute = [joint.get('name') for joint in urdf.iter('joint')
                if joint.get('type') == 'revolute']
    assert revolute == list(robot.joint_names)


def test_the_next_move_of_a_chain_that_runs_late_is_queued_behind_it(make_probe, robot):
    """
    A move that reached the sim after its stamp starts late: the next one queues behind it.

    The next one is stamped at the first one's end by the plan; it starts when that ends.
    """
    probe = make_probe(real_time=True, rate=1000.0)
    current = list(probe.joint_state.position)
    late_ns = probe.sim.now_ns() - 100_000_000  # its stamp passed 0.1 s ago
    first = probe.send(hold_message(robot, current, duration=0.2, stamp_ns=late_ns))
    second = probe.send(hold_message(robot, current, duration=0.1,
                                     stamp_ns=late_ns + 200_000_000))
    assert first['message'] == 'accepted', first
    assert (second['message'], second['queued']) == ('accepted', 'true'), second
    done = probe.status(first['trajectory_id'], 'done')
    executing = probe.status(second['trajectory_id'], 'executing')
    assert 0 <= executing['stamp'] - done['stamp'] <= 1_000_000  # the step after, at most


def test_a_trajectory_stamped_after_the_one_queued_is_queued_and_starts_at_its_stamp(
        make_probe, robot):
    """
    The sim queues future-stamped moves back to back, and carries the scheduled object.

    Each starts at the step that holds its stamp; one stamped before the end of the
    last one queued is refused; the object goes on and comes off at its scheduled stamps.
    """
    probe = make_probe(real_time=True, rate=1000.0)
    schedule = probe.node.create_publisher(JointTrajectory, protocol.OBJECT_SCHEDULE,
                                           support.RELIABLE)
    probe.spin_until(lambda: schedule.get_subscription_count(), 'the object schedule reader')
    current = list(probe.joint_state.position)
    first_ns = probe.sim.now_ns() + 300_000_000
    second_ns = first_ns + 250_000_000  # 0.05 s after the first one ends
    attach_ns, release_ns = second_ns - 20_000_000, second_ns + 150_000_000
    schedule.publish(object_schedule_message(attach_ns, ((0.0, 2.0), (0.17, 0.0))))  # release
    first = probe.send(hold_message(robot, current, duration=0.2, stamp_ns=first_ns))
    second = probe.send(hold_message(robot, current, duration=0.1, stamp_ns=second_ns))
    overlapping = probe.send(hold_message(robot, current, duration=0.1,
                                          stamp_ns=first_ns + 100_000_000))
    assert (first['message'], first['queued']) == ('accepted', 'false')
    assert (second['message'], second['queued']) == ('accepted', 'true')
    assert overlapping['message'] == 'rejected' and overlapping['reason'].startswith('busy')
    step_ns = 1_000_000
    for answer, stamp_ns, payload in ((first, first_ns, 0.0), (second, second_ns, 2.0)):
        executing = probe.status(answer['trajectory_id'], 'executing')
        assert -step_ns < executing['stamp'] - stamp_ns <= 0
        assert float(executing['payload']) == payload

    def carrying():
        return [(status['stamp'], float(status['object_mass'])) for status in probe.statuses
                if status['message'] == 'carrying' and 'object_mass' in status]

    changes = probe.spin_until(lambda: len(carrying()) == 2 and carrying(),
                               'the object taken and let go')
    for (stamp, mass), (planned_ns, planned_mass) in zip(changes, ((attach_ns, 2.0),
                                                                   (release_ns, 0.0))):
        assert 0 <= stamp - planned_ns < step_ns and mass == planned_mass


def test_a_bad_object_schedule_is_refused_whole(make_probe, robot):
    probe = make_probe()
    schedule = probe.node.create_publisher(JointTrajectory, protocol.OBJECT_SCHEDULE,
                                           support.RELIABLE)
    probe.spin_until(lambda: schedule.get_subscription_count(), 'the object schedule reader')
    too_heavy = object_schedule_message(probe.sim.now_ns(), ((0.0, 1.0),
                                                             (0.01, robot.payload_max + 1)))
    schedule.publish(too_heavy)
    refused = probe.spin_until(lambda: next((status for status in probe.statuses
                                             if status['message'] == 'rejected'), None),
                               'the refusal of the schedule')
    assert refused['reason'].startswith('object schedule: payload')
    assert not any(status['message'] == 'carrying' for status in probe.statuses)


def test_the_gripper_takes_a_belt_s_object_within_pick_tolerance_and_misses_it_beyond(
        make_probe, robot):
    """
    An object on a belt is taken only where the tool is within pick_tolerance (2 mm) of it.

    The robot holds still: an object scheduled where forward kinematics of its joint state
    puts the tool, at rest, is taken with its errors; one 3 mm off, moving, rides on, a WARN
    missed.  The markers draw both: the one missed on its belt, the one taken at the tool.
    """
    probe = make_probe()
    markers = probe.record(MarkerArray, protocol.MARKERS)
    schedule = probe.node.create_publisher(JointTrajectory, protocol.OBJECT_SCHEDULE,
                                           support.RELIABLE)
    probe.spin_until(lambda: schedule.get_subscription_count(), 'the object schedule reader')
    tool = forward_kinematics(robot, np.array(probe.joint_state.position))
    belt, closings = np.array([0.0, 0.05, 0.0]), {}
    for offset, velocity, event in ((np.array([0.003, 0.0, 0.0]), belt, 'missed'),
                                    (np.zeros(3), np.zeros(3), 'carrying')):
        seen = len(probe.statuses)
        closings[event] = probe.sim.now_ns() + 20_000_000
        schedule.publish(object_schedule_message(closings[event], (
            (0.0, 2.0, tool + offset, velocity),)))
        answer = probe.spin_until(lambda: next((
            status for status in probe.statuses[seen:]
            if status['message'] in ('missed', 'carrying')), None), f'the gripper ({event})')
        assert answer['message'] == event
        assert float(answer['pick_position_error']) == pytest.approx(
            np.linalg.norm(offset), abs=1e-6)
        assert float(answer['pick_velocity_error']) == pytest.approx(np.linalg.norm(velocity),
                                                                     abs=1e-6)
        assert answer['level'] == (DiagnosticStatus.WARN if event == 'missed' else
                                   DiagnosticStatus.OK)
    assert float(answer['object_mass']) == 2.0
    count = len(markers)
    array = probe.spin_until(lambda: markers[count:] and markers[-1], 'markers after it')
    drawn, = (marker for marker in array.markers if marker.ns == 'objects')
    assert drawn.type == Marker.SPHERE_LIST
    since = support.stamp_nanoseconds(drawn.header.stamp) - closings['missed']
    assert np.array([[point.x, point.y, point.z] for point in drawn.points]) == pytest.approx(
        np.array([tool + [0.003, 0.0, 0.0] + since / 1e9 * belt, tool]), abs=1e-5)


def test_a_sim_started_after_a_trajectory_was_published_does_not_execute_it(
        rclpy_context, make_probe, robot):
    """The planner keeps its trajectories for a late recorder; the sim's reader takes none."""
    planner = Node('planner_node', context=rclpy_context)
    trajectories = planner.create_publisher(JointTrajectory, protocol.JOINT_TRAJECTORY,
                                            support.HISTORY)
    home = inverse_kinematics(robot, robot.home).tolist()
    trajectories.publish(hold_message(robot, home, duration=0.05))  # before the sim
    probe = make_probe()
    probe.executor.add_node(planner)
    probe.spin_until(lambda: trajectories.get_subscription_count(), "the sim's reader")
    trajectories.publish(hold_message(robot, home, duration=0.2))
    answer = probe.spin_until(lambda: probe.statuses and probe.statuses[0], "the sim's answer")
    # the one published after it matched is its first: the old one never came
    assert (answer['message'], answer['trajectory_id']) == ('accepted', 1), answer
    assert float(answer['duration']) == pytest.approx(0.2)
    planner.destroy_node()
