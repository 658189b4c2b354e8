"""
What a viewer sees: the sim's markers, the monitor's tared shaking wrench, and their bag.

The markers and the shaking wrench are checked over DDS with the real nodes in this process
(the rigs of ros_helpers); the shaking of a known force plate comes
from the planner, the one of the simulated robot from its own base wrench and the metrics.
"""

from dataclasses import replace
import json
import math

from builtin_interfaces.msg import Time
from delta_balance import plan_move, protocol
from delta_balance.analysis import bags
from delta_balance.analysis.records import ExecutedMove
from delta_balance.analysis.shaking import evaluate_move
from delta_balance.analysis.shaking_stream import ShakingStream
from delta_balance.model.description import default_robot_path, GRAVITY
from delta_balance.model.mass_model import PointMasses
from delta_balance.nodes import support
from delta_balance.nodes.markers import marker_array
from delta_balance.nodes.monitor_node import MonitorNode
from delta_balance.planning.paper import BASELINE, PAPER_MOVE
from delta_balance.planning.trajectory import make_trajectory
from delta_balance.sim import scene
from geometry_msgs.msg import WrenchStamped
from helpers import force_plate, OFFSET_FORCE, START
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import metrics_of, plan_message, Rig
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import Marker, MarkerArray

pytestmark = pytest.mark.integration

NANOSECONDS = 1_000_000_000
SLOW_MOVE = 0.5  # s
PARTS = {'base', 'upper_arms', 'rods', 'platform', 'com', 'com_path', 'shaking_force',
         'shaking_force_label', 'objects'}
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def plan(robot):
    return plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                     profile=BASELINE)


def seconds(stamp):
    return stamp.sec + stamp.nanosec / NANOSECONDS


def wrench_arrays(messages):
    """Stamps (N,), forces and moments (N, 3) of WrenchStamped messages."""
    stamps = np.array([seconds(message.header.stamp) for message in messages])
    force = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in messages])
    moment = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]
                       for m in messages])
    return stamps, force.reshape(-1, 3), moment.reshape(-1, 3)


def test_the_topic_names_agree_with_what_the_bag_reader_skips():
    assert protocol.SHAKING_WRENCH == bags.SHAKING_WRENCH
    assert (protocol.MARKERS, protocol.BASE_FRAME) == ('markers', 'delta_base')


def layout_panels(node):
    """Yield the panel ids of a Foxglove layout tree (a panel id, or a split of two)."""
    if isinstance(node, str):
        yield node
    else:
        assert node['direction'] in ('row', 'column')
        yield from layout_panels(node['first'])
        yield from layout_panels(node['second'])


def test_the_foxglove_layout_shows_the_markers_the_shaking_and_the_metrics():
    layout = json.loads((default_robot_path().parent / 'foxglove_layout.json').read_text(
        encoding='utf-8'))
    panels = layout['configById']
    assert sorted(layout_panels(layout['layout'])) == sorted(panels)
    kinds = {}
    for panel_id, config in panels.items():
        kinds.setdefault(panel_id.split('!')[0], []).append(config)

    def topic(name):
        return f'{protocol.NAMESPACE}/{name}'

    (three_d,) = kinds['3D']
    assert three_d['followTf'] == protocol.BASE_FRAME
    assert three_d['topics'] == {topic(protocol.MARKERS): {'visible': True}}
    plotted = {path['value'] for plot in kinds['Plot'] for path in plot['paths']
               if path['enabled']}
    assert plotted == {f'{topic(protocol.SHAKING_WRENCH)}.wrench.{vector}.{axis}'
                       for vector in ('force', 'torque') for axis in 'xyz'}
    (table,) = kinds['Table']
    assert table['topicPath'].split('.')[0] == topic(protocol.MONITOR_METRICS)


def test_each_part_becomes_one_marker_where_the_scene_puts_it(robot, plan):
    parts = scene.robot_scene(robot, plan.joint_positions[60], PointMasses.of(robot),
                              plan.com_positions, plan.shaking_force[60])
    array = marker_array(parts, Time(sec=3, nanosec=5))
    assert [marker.ns for marker in array.markers] == [part.name for part in parts]
    types = {marker.ns: marker.type for marker in array.markers}
    assert types == {'base': Marker.CYLINDER, 'upper_arms': Marker.LINE_LIST,
                     'rods': Marker.LINE_LIST, 'platform': Marker.LINE_STRIP,
                     'com': Marker.SPHERE, 'com_path': Marker.LINE_STRIP,
                     'shaking_force': Marker.ARROW, 'shaking_force_label':
                     Marker.TEXT_VIEW_FACING}
    for marker, part in zip(array.markers, parts):
        assert (marker.header.frame_id, marker.header.stamp.sec) == ('delta_base', 3)
        assert (marker.action, marker.pose.orientation.w) == (Marker.ADD, 1.0)
        if marker.type in (Marker.SPHERE, Marker.CYLINDER, Marker.TEXT_VIEW_FACING):
            position = marker.pose.position
            assert [position.x, position.y, position.z] == pytest.approx(part.points[0])
        else:
            assert np.array([[p.x, p.y, p.z] for p in marker.points]) == pytest.approx(
                part.points)
        assert (marker.scale.x, marker.scale.y, marker.scale.z) == pytest.approx(part.scale)
        assert marker.color.a == pytest.approx(part.colour[3])
    assert 'kN' in array.markers[-1].text


def feed(stream, wrench, joints, indices, receive_time):
    for index in indices:
        stream.add_joints((joints.stamp[index], *joints.positions[index]))
        stream.add_wrench(receive_time, (wrench.stamp[index], *wrench.force[index],
                                         *wrench.moment[index]))


def test_the_stream_tares_the_rest_to_zero_and_leaves_the_move_s_shaking(robot, plan):
    """
    A force plate of weight, offsets and the planner's shaking: the stream gives the shaking.

    The move's status comes late, after samples of the move: they must not stay in the tare.
    Samples wait for ``lag`` s of receive time, for such statuses.
    """
    wrench, joints = force_plate(plan)
    stream = ShakingStream(robot, lag=0.05)
    rest = np.flatnonzero(wrench.stamp < START)
    feed(stream, wrench, joints, rest, receive_time=0.0)
    assert len(stream.take(now=0.04)[0]) == 0  # still waiting for late statuses
    stamps, force, moment = stream.take(now=0.06)
    assert stamps == pytest.approx(wrench.stamp[rest])
    # The first rest samples are tared by themselves; from TARE_WINDOW on, by a full window.
    assert np.abs(force).max() < 1e-9 and np.abs(moment).max() < 1e-9
    early = np.flatnonzero(wrench.stamp >= START)[:30]
    feed(stream, wrench, joints, early, receive_time=1.0)
    stream.take(now=1.06)  # taken as rest: the executing status is late
    move = ExecutedMove(trajectory_id='1', start=START, end=math.nan)
    stream.moving(move)
    later = np.flatnonzero(wrench.stamp >= START)[30:]
    feed(stream, wrench, joints, later, receive_time=2.0)
    stamps, force, moment = stream.take(now=2.06)
    assert stamps == pytest.approx(wrench.stamp[later])
    np.testing.assert_allclose(force, plan.shaking_force[30:], atol=1e-6)
    np.testing.assert_allclose(moment, plan.shaking_moment[30:], atol=1e-6)
    # The move's tare is its metrics': the same samples, to the last digits.
    metrics = evaluate_move(robot, replace(move, end=START + plan.duration), wrench, joints)
    np.testing.assert_allclose(force, metrics.force[30:], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(moment, metrics.moment[30:], rtol=0.0, atol=1e-9)
    # Without the tare, the offsets and the weight show: the subtraction is not idle.
    assert np.abs(wrench.force[later] - plan.shaking_force[30:] - OFFSET_FORCE).max() > 100.0


def test_the_stream_s_tare_leaves_out_the_sample_at_the_start_of_the_rest(robot, plan):
    """As evaluate_move: the sample at the move before's done or an object change is no rest."""
    wrench, joints = force_plate(plan)
    rest = np.flatnonzero(wrench.stamp < START)
    wrench.force[rest[-20]] += [0.0, 0.0, 500.0]
    stream = ShakingStream(robot, lag=0.0)
    feed(stream, wrench, joints, rest, receive_time=0.0)
    stream.take(now=0.0)
    move = ExecutedMove(trajectory_id='1', start=START, end=math.nan,
                        rest_start=wrench.stamp[rest[-20]])
    stream.moving(move)
    during = np.flatnonzero(wrench.stamp >= START)
    feed(stream, wrench, joints, during, receive_time=1.0)
    _, force, _ = stream.take(now=1.0)
    np.testing.assert_allclose(force, plan.shaking_force, atol=1e-6)


def test_a_new_payload_starts_the_tare_again(robot, plan):
    """
    Rest with 0 kg, then 4 kg: no step of 39 N of weight shows as shaking.

    The samples waiting are taken with the old payload; the simulator takes the new one a
    little later (10 ms here): those 10 samples are left out.
    """
    empty, joints = force_plate(plan)
    loaded = force_plate(replace(plan, payload=4.0))[0]
    rest = np.flatnonzero(empty.stamp < START)
    stream = ShakingStream(robot)
    feed(stream, empty, joints, rest[:100], receive_time=0.0)
    assert np.abs(stream.take(now=1.0)[1]).max() < 1e-9
    feed(stream, empty, joints, rest[100:110], receive_time=1.0)  # waiting for the lag
    stamps, force, moment = stream.carry(4.0)
    assert stamps == pytest.approx(empty.stamp[rest[100:110]])
    assert np.abs(force).max() < 1e-9 and np.abs(moment).max() < 1e-9
    feed(stream, empty, joints, rest[110:120], receive_time=1.0)
    feed(stream, loaded, joints, rest[120:], receive_time=1.0)
    stamps, force, moment = stream.take(now=2.0)
    assert stamps == pytest.approx(loaded.stamp[rest[120:]])
    assert np.abs(force).max() < 1e-9 and np.abs(moment).max() < 1e-9


def test_the_monitor_publishes_the_tared_shaking_and_records_it_with_the_markers(
        rclpy_context, tmp_path, robot, plan):
    rig = Rig(rclpy_context, robot)
    try:
        monitor = MonitorNode(context=rclpy_context, parameter_overrides=[
            Parameter('bag_path', value=str(tmp_path / 'bag'))])
        rig.spinner.add_node(monitor)
        shaking = []
        rig.create_subscription(WrenchStamped, protocol.SHAKING_WRENCH, shaking.append, DEEP)
        markers = rig.create_publisher(MarkerArray, protocol.MARKERS, support.RELIABLE)
        rig.wait_for_monitor()
        rig.spin_until(lambda: markers.get_subscription_count() > 0, 'the monitor on markers')
        rig.payload.publish(Float64(data=0.0))
        wrench, joints = force_plate(plan)
        rig.play_move(plan, 1, wrench, joints)
        parts = scene.robot_scene(robot, plan.joint_positions[-1], PointMasses.of(robot))
        markers.publish(marker_array(parts, Time(sec=int(START + 1.0))))
        rig.spin_until(lambda: rig.metrics, 'the metrics of the move')
        rig.spin_until(lambda: shaking and seconds(shaking[-1].header.stamp) >= wrench.stamp[-1],
                       'the shaking wrench up to the end of the move')
        rig.spin_until(lambda: monitor.received['/delta/markers'] == 1, 'the markers')
        stamps, force, moment = wrench_arrays(shaking)
        assert {message.header.frame_id for message in shaking} == {'delta_base'}
        assert np.all(np.diff(stamps) > 0.0)
        resting = stamps < START
        assert resting.sum() > 50
        # At rest: weight, its moment and the plate's offsets removed.
        assert np.abs(force[resting]).max() < 1e-6 and np.abs(moment[resting]).max() < 1e-6
        # During the move: the planner's shaking, at the same stamps, every sample of it.
        assert stamps[~resting] == pytest.approx(START + plan.t, abs=1e-7)
        np.testing.assert_allclose(force[~resting], plan.shaking_force, atol=1e-6)
        np.testing.assert_allclose(moment[~resting], plan.shaking_moment, atol=1e-6)
        peak = float(metrics_of(rig.metrics[0])['peak_force'])
        assert np.linalg.norm(force[~resting], axis=1).max() == pytest.approx(peak, rel=1e-9)
        rig.spinner.remove_node(monitor)
        monitor.destroy_node()
        received = dict(monitor.received)
    finally:
        for other in rig.spinner.get_nodes():
            other.destroy_node()
        rig.spinner.shutdown()

    contents = bags.read_bag(tmp_path / 'bag', robot.joint_names)  # not ambiguous
    assert contents.counts['/delta/markers'] == 1
    assert contents.counts['/delta/monitor/shaking_wrench'] == \
        received['/delta/monitor/shaking_wrench'] >= len(shaking) - 20
    assert len(contents.wrench.stamp) == received['/delta/base_wrench']
    with Reader(tmp_path / 'bag') as reader:
        chosen = [c for c in reader.connections
                  if c.topic in ('/delta/monitor/shaking_wrench', '/delta/markers')]
        recorded = {'/delta/monitor/shaking_wrench': [], '/delta/markers': []}
        for connection, _, data in reader.messages(connections=chosen):
            recorded[connection.topic].append(data)
    rows = np.array([bags.wrench_row(data) for data in recorded['/delta/monitor/shaking_wrench']])
    assert rows[:, 0] == pytest.approx(stamps[:len(rows)], abs=1e-9)
    assert rows[:, 1:4] == pytest.approx(force[:len(rows)], abs=1e-9)
    (data,) = recorded['/delta/markers']
    array = bags.TYPESTORE.deserialize_cdr(data, 'visualization_msgs/msg/MarkerArray')
    assert [marker.ns for marker in array.markers] == [part.name for part in parts]


def test_the_sim_draws_every_part_at_a_viewer_s_rate(make_probe, robot):
    """
    30 Hz of markers, each the robot at one step's joint state, its arrow that step's wrench.

    The sim runs in real time; the paper's move, in SLOW_MOVE s so that a physics thread
    catching up late steps cannot run it between two arrays.  Its bang-bang keeps |F|
    at the planner's bound, 4 M |dS| / T^2, all along.
    """
    plan = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, SLOW_MOVE)
    probe = make_probe(real_time=True)
    arrays = []
    probe.node.create_subscription(MarkerArray, protocol.MARKERS, arrays.append,
                                   support.RELIABLE)
    wrenches = probe.record(WrenchStamped, protocol.BASE_WRENCH)
    states = probe.record(JointState, protocol.JOINT_STATES)
    probe.spin_until(lambda: arrays, 'the first markers')
    assert {marker.ns for marker in arrays[-1].markers} == PARTS - {'com_path'}  # no move yet
    accepted = probe.send(plan_message(plan))
    executing = probe.status(accepted['trajectory_id'], 'executing')
    done = probe.status(accepted['trajectory_id'], 'done')
    count = len(arrays)
    probe.spin_until(lambda: len(arrays) >= count + 45, '45 more marker arrays')
    stamps = np.array([seconds(array.markers[0].header.stamp) for array in arrays[count:]])
    rate = (len(stamps) - 1) / np.ptp(stamps)  # in sim time, which a loaded machine skews
    assert 15.0 <= rate <= 60.0, rate  # a viewer's rate, far from the physics' 1 kHz
    for array in arrays[count:]:
        assert {marker.ns for marker in array.markers} == PARTS
        assert {marker.header.frame_id for marker in array.markers} == {'delta_base'}

    trajectory = make_trajectory(robot, plan.joint_names, plan.t, plan.joint_positions,
                                 plan.joint_velocities, plan.joint_accelerations)
    path = scene.planned_com_path(robot, trajectory, PointMasses.of(robot))
    latest = {marker.ns: marker for marker in arrays[-1].markers}
    # The message's times are whole nanoseconds: the path agrees to well below a micrometre.
    assert np.array([[p.x, p.y, p.z] for p in latest['com_path'].points]) == pytest.approx(
        path, abs=1e-7)
    assert path[-1] == pytest.approx(plan.com_positions[-1], abs=1e-9)

    # Each array against the joint state of its stamp and the wrench of that step (stamped
    # with its start, one period earlier), where best effort delivered them.
    masses = PointMasses.of(robot)
    period = NANOSECONDS // 1000
    positions = {nanoseconds(state.header.stamp): state.position for state in states}
    forces = {nanoseconds(w.header.stamp) + period: [w.wrench.force.x, w.wrench.force.y,
                                                     w.wrench.force.z] for w in wrenches}
    checked, moving = 0, []
    for array in arrays:
        stamp = nanoseconds(array.markers[0].header.stamp)
        if stamp not in positions or stamp not in forces:
            continue
        markers = {marker.ns: marker for marker in array.markers}
        centre = markers['com'].pose.position
        assert [centre.x, centre.y, centre.z] == pytest.approx(
            scene.com_positions(robot, positions[stamp], masses), abs=1e-9)
        tip = markers['shaking_force'].points[1]
        shaking = np.array(forces[stamp]) - masses.weight * GRAVITY
        assert [tip.x, tip.y, tip.z] == pytest.approx(shaking / 5000.0, abs=1e-9)
        checked += 1
        if executing['stamp'] < stamp <= done['stamp']:
            moving.append(np.linalg.norm(shaking))
        else:
            assert np.linalg.norm(shaking) < 1.0  # at rest: the weight is removed
    # Of about 60: the first ones came before the streams matched, and this process's
    # executor, beside the physics thread, loses more of the streams on a slower machine.
    assert checked >= 10
    # The move's shaking shows (one step at T/2 is off the bound: the law switches there).
    assert len(moving) >= 3 and np.median(moving) == pytest.approx(plan.peak_shaking_force,
                                                                   rel=0.01), moving


def nanoseconds(stamp):
    return stamp.sec * NANOSECONDS + stamp.nanosec
