"""
Bags written and read with rosbags (no DDS), and ``delta-balance analyze`` on them.

The messages are serialised by rosbags' typestore, as DDS would put them on the wire.
"""

import json
from pathlib import Path
import re

from delta_balance.analysis.bags import BagError, BagRecorder, read_bag, TYPESTORE
from delta_balance.analysis.shaking import static_model_wrench
from delta_balance.cli import main
from delta_balance.model.description import GRAVITY
from delta_balance.model.mass_model import PointMasses
from delta_balance.protocol import Source
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
import yaml

PLANNER, SIM = Source.PLANNER, Source.SIM

T = TYPESTORE.types
WRENCH, JOINTS, DIAGNOSTICS = ('geometry_msgs/msg/WrenchStamped', 'sensor_msgs/msg/JointState',
                               'diagnostic_msgs/msg/DiagnosticArray')
RATE = 1000.0
AMPLITUDES = {'com_bangbang': 1500.0, 'platform_quintic': 2200.0}  # N (and N m) of each move


def header(stamp):
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=int(stamp), nanosec=round(stamp % 1 * 1e9)),
        frame_id='delta_base')


def wrench_cdr(stamp, force, moment):
    vector = T['geometry_msgs/msg/Vector3']
    message = T[WRENCH](header=header(stamp), wrench=T['geometry_msgs/msg/Wrench'](
        force=vector(*force), torque=vector(*moment)))
    return TYPESTORE.serialize_cdr(message, WRENCH)


def joints_cdr(stamp, names, positions):
    message = T[JOINTS](header=header(stamp), name=list(names),
                        position=np.array(positions, dtype=float),
                        velocity=np.zeros(len(names)), effort=np.zeros(len(names)))
    return TYPESTORE.serialize_cdr(message, JOINTS)


def status_cdr(stamp, name, message, level=0, **values):
    status = T['diagnostic_msgs/msg/DiagnosticStatus'](
        level=level, name=name, message=message, hardware_id='',
        values=[T['diagnostic_msgs/msg/KeyValue'](key=key, value=str(value))
                for key, value in values.items()])
    return TYPESTORE.serialize_cdr(T[DIAGNOSTICS](header=header(stamp), status=[status]),
                                   DIAGNOSTICS)


def record_moves(path, robot, moves, storage='mcap'):
    """
    Record a robot at rest at home whose base feels a half-sine shaking in each move.

    ``moves`` are (profile, payload); each lasts 0.101 s after 0.2 s of rest.  The planner's
    status of each comes after the sim's ``executing`` (it follows its trajectory, which the
    sim may answer first).  Joint states are listed in reverse order, as nothing obliges a
    publisher to use ours.
    """
    home = np.array([-0.9128653, -0.9128653, -0.9128653])
    names = robot.joint_names[::-1]
    stamp, receive_ns, count = 10.0, 1_800_000_000_000_000_000, 0
    with BagRecorder(path, storage) as recorder:
        def write(topic, msgtype, data):
            nonlocal receive_ns
            receive_ns += 1000
            recorder.write(topic, msgtype, data, receive_ns)

        for number, (profile, payload) in enumerate(moves, start=1):
            weight = PointMasses.of(robot, payload).weight * GRAVITY
            _, static_moment = static_model_wrench(robot, payload, home)
            digest = f'{number:016x}'  # each move's trajectory, as trajectory_digest names it
            write('/delta/sim/status', DIAGNOSTICS, status_cdr(
                stamp, SIM, 'accepted', trajectory_id=number, trajectory_digest=digest))
            for k in range(301):
                t = stamp + k / RATE
                phase = (k - 200) / 100.0  # 0 .. 1 during the move
                shaking = AMPLITUDES[profile] * np.sin(np.pi * phase) if 0 <= phase <= 1 else 0.0
                if k == 200:
                    write('/delta/sim/status', DIAGNOSTICS, status_cdr(
                        t, SIM, 'executing', trajectory_id=number, trajectory_digest=digest))
                    write('/delta/planner/status', DIAGNOSTICS, status_cdr(
                        t, PLANNER, 'planned', profile=profile, payload=payload,
                        predicted_peak_force=AMPLITUDES[profile] + 1.0,
                        predicted_peak_moment=AMPLITUDES[profile] + 2.0,
                        trajectory_digest=digest))
                write('/delta/base_wrench', WRENCH, wrench_cdr(
                    t, weight + [shaking, 0.0, 0.0], static_moment + [0.0, shaking, 0.0]))
                write('/delta/joint_states', JOINTS, joints_cdr(t, names, home))
                count += 1
            write('/delta/sim/status', DIAGNOSTICS, status_cdr(
                stamp + 0.3, SIM, 'done', trajectory_id=number))
            stamp += 0.5
        write('/delta/payload_mass', 'std_msgs/msg/Float64',
              TYPESTORE.serialize_cdr(T['std_msgs/msg/Float64'](data=4.0),
                                      'std_msgs/msg/Float64'))
    return recorder, count


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_recorded_bag_reads_back_with_its_series_and_counts(tmp_path, robot, storage):
    recorder, samples = record_moves(tmp_path / 'bag', robot, [('com_bangbang', 0.0)],
                                     storage)
    assert recorder.closed and recorder.path == tmp_path / 'bag'
    contents = read_bag(tmp_path / 'bag', robot.joint_names)
    assert contents.counts == {'/delta/planner/status': 1, '/delta/sim/status': 3,
                               '/delta/base_wrench': samples, '/delta/joint_states': samples,
                               '/delta/payload_mass': 1}
    assert contents.counts == recorder.counts
    assert len(contents.wrench.stamp) == len(contents.joints.stamp) == samples
    np.testing.assert_allclose(np.diff(contents.wrench.stamp), 1 / RATE, atol=1e-9)
    assert np.all(np.diff(contents.wrench.receive_time) > 0)
    np.testing.assert_allclose(contents.joints.positions, -0.9128653)
    assert contents.wrench.force[250, 0] == pytest.approx(AMPLITUDES['com_bangbang'])
    assert [(s.name, s.message) for s in contents.statuses] == [
        (SIM, 'accepted'), (SIM, 'executing'), (PLANNER, 'planned'), (SIM, 'done')]
    assert contents.statuses[2].values['profile'] == 'com_bangbang'
    with Reader(tmp_path / 'bag') as reader:  # plain rosbags: types and definitions stored
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types['/delta/base_wrench'] == WRENCH
        assert all(c.msgdef.data and c.digest.startswith('RIHS01_')
                   for c in reader.connections)
    metadata = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    assert metadata['rosbag2_bagfile_information']['storage_identifier'] == storage


def test_an_existing_path_is_never_overwritten(tmp_path, robot):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'precious.txt').write_text('keep me')
    first = BagRecorder(tmp_path / 'bag')
    second = BagRecorder(tmp_path / 'bag')
    assert (first.path, second.path) == (tmp_path / 'bag_1', tmp_path / 'bag_2')
    assert first.requested_path == tmp_path / 'bag'
    first.close()
    second.close()
    assert (tmp_path / 'bag' / 'precious.txt').read_text() == 'keep me'
    assert read_bag(first.path, robot.joint_names).counts == {}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_destination_the_disk_refuses_is_a_bag_error_naming_it(tmp_path, storage):
    (tmp_path / 'file').write_text('')
    # sysfs refuses a new folder to root too; a file cannot hold one.
    for path, reason in ((Path('/sys/delta_balance_test_bag'), 'Operation not permitted'
                          '|Permission denied'), (tmp_path / 'file' / 'bag', 'Not a directory')):
        with pytest.raises(BagError, match=f'cannot create the bag {re.escape(str(path))}: '
                                           f'({reason})$'):
            BagRecorder(path, storage)


def test_a_bag_of_other_topics_only_has_empty_series(tmp_path, robot):
    with BagRecorder(tmp_path / 'bag') as recorder:
        recorder.write('/delta/payload_mass', 'std_msgs/msg/Float64', TYPESTORE.serialize_cdr(
            T['std_msgs/msg/Float64'](data=4.0), 'std_msgs/msg/Float64'), 1)
    contents = read_bag(tmp_path / 'bag', robot.joint_names)
    assert contents.counts == {'/delta/payload_mass': 1}
    assert (len(contents.wrench.stamp), len(contents.joints.stamp), contents.statuses) == \
        (0, 0, [])


def test_a_bag_is_readable_only_once_closed(tmp_path, robot):
    recorder = BagRecorder(tmp_path / 'bag')
    recorder.write('/delta/base_wrench', WRENCH, wrench_cdr(1.0, [0, 0, 1], [0, 0, 0]), 1)
    with pytest.raises(BagError, match='not a readable rosbag2 bag'):
        read_bag(tmp_path / 'bag', robot.joint_names)
    recorder.close()
    recorder.close()  # closing twice is harmless
    assert read_bag(tmp_path / 'bag', robot.joint_names).counts == {'/delta/base_wrench': 1}


def test_unknown_storage_and_ambiguous_or_incomplete_data_are_refused(tmp_path, robot):
    with pytest.raises(BagError, match='storage'):
        BagRecorder(tmp_path / 'bag', storage='rosbag1')
    with BagRecorder(tmp_path / 'two') as recorder:
        for topic in ('/delta/base_wrench', '/other/base_wrench'):
            recorder.write(topic, WRENCH, wrench_cdr(1.0, [0, 0, 1], [0, 0, 0]), 1)
    with pytest.raises(BagError, match='ambiguous'):
        read_bag(tmp_path / 'two', robot.joint_names)
    with BagRecorder(tmp_path / 'names') as recorder:
        recorder.write('/delta/joint_states', JOINTS,
                       joints_cdr(1.0, ['joint_1', 'joint_2'], [0.0, 0.0]), 1)
    with pytest.raises(BagError, match='joint_3'):
        read_bag(tmp_path / 'names', robot.joint_names)


MOVES = [('com_bangbang', 0.0), ('platform_quintic', 0.0), ('com_bangbang', 4.0)]


def test_analyze_measures_each_move_and_plots_one_figure_per_payload(tmp_path, robot, capsys):
    record_moves(tmp_path / 'bag', robot, MOVES)
    assert main(['analyze', str(tmp_path / 'bag'), '--json',
                 '--plot', str(tmp_path / 'figures')]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [(move['profile'], move['payload']) for move in report['moves']] == MOVES
    for move in report['moves']:
        amplitude = AMPLITUDES[move['profile']]
        assert move['samples'] == 101 and not move['interrupted']
        assert move['duration'] == pytest.approx(0.1)
        assert move['peak_force'] == pytest.approx(amplitude, rel=1e-9)
        assert move['peak_moment'] == pytest.approx(amplitude, rel=1e-9)
        # RMS of a half sine sampled at 101 points, ends included
        expected_rms = amplitude * np.sqrt(np.mean(np.sin(np.linspace(0, np.pi, 101)) ** 2))
        assert move['rms_force'] == pytest.approx(expected_rms, rel=1e-9)
        assert move['predicted_peak_force'] == amplitude + 1.0
    assert sorted(report['figures']) == [str(tmp_path / 'figures' / name) for name in
                                         ('shaking_payload_0kg.png', 'shaking_payload_4kg.png')]
    for figure in report['figures']:
        with open(figure, 'rb') as stream:
            assert stream.read(8) == b'\x89PNG\r\n\x1a\n'


def test_analyze_prints_a_table_and_where_the_figures_are(tmp_path, robot, capsys):
    record_moves(tmp_path / 'bag', robot, MOVES[:2])
    assert main(['analyze', str(tmp_path / 'bag'), '--plot', str(tmp_path / 'out')]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert '2 moves' in lines[0] and 'peak F N' in lines[1]
    assert lines[2].split()[:3] == ['1', 'com_bangbang', '0.00']
    assert lines[3].split()[4] == '2200.0'
    assert lines[-1] == f'wrote {tmp_path / "out" / "shaking_payload_0kg.png"}'


@pytest.mark.parametrize('make, message', [
    (lambda path: None, 'no such bag'),
    (lambda path: path.mkdir(), 'not a readable rosbag2 bag'),
    (lambda path: path.write_text('not a bag'), 'not a readable rosbag2 bag'),
])
def test_analyze_refuses_what_is_not_a_bag_in_one_line(tmp_path, capsys, make, message):
    make(tmp_path / 'bag')
    with pytest.raises(SystemExit) as exit_info:
        main(['analyze', str(tmp_path / 'bag')])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and message in error and error.startswith('delta-balance')
