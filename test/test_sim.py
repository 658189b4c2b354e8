"""
The PyBullet simulator against physics: weight at rest, Newton and Euler in motion, the model.

The paper's five cases (two profiles at 0 and 4 kg, and the balanced profile planned for
0 kg carrying 4 kg) are simulated once per test session at 1 kHz and shared.
"""

import json

from delta_balance import load_robot, plan_move
from delta_balance.cli import main
from delta_balance.model.description import default_robot_path, GRAVITY, robot_from_dict
from delta_balance.model.description import RobotDescriptionError
from delta_balance.model.dynamics import static_wrench
from delta_balance.model.kinematics import inverse_kinematics
from delta_balance.model.mass_model import centre_of_mass, PointMasses
from delta_balance.planning.paper import BALANCED, BASELINE, PAPER_MOVE
from delta_balance.sim import DeltaSim, simulate
from delta_balance.sim.compare import case_table, simulate_paper_cases
import numpy as np
import pytest
import yaml

ROBOT = load_robot()


@pytest.fixture(scope='module')
def cases():
    return simulate_paper_cases(ROBOT)


@pytest.fixture(scope='module')
def table(cases):
    return case_table(cases)


def row_of(table, profile, payload, planned_payload=None):
    planned = payload if planned_payload is None else planned_payload
    return next(row for row in table if (row['profile'], row['payload'],
                                         row['planned_payload']) == (profile, payload, planned))


def held_still(payload, position, steps=20):
    """Hold the robot still at platform ``position``; return its last step."""
    with DeltaSim(ROBOT, payload=payload) as sim:
        alpha = inverse_kinematics(ROBOT, position)
        sim.reset(alpha)
        for _ in range(steps):
            state = sim.step(alpha, np.zeros(3))
        return state


@pytest.mark.parametrize('payload', [0.0, 4.0])
@pytest.mark.parametrize('position', [ROBOT.home, (0.3, 0.2, -0.9), (-0.25, 0.1, -1.1)])
def test_at_rest_the_base_carries_the_weight_and_its_moment(payload, position):
    state = held_still(payload, position)
    masses = PointMasses.of(ROBOT, payload)
    force, moment = static_wrench(ROBOT, masses, centre_of_mass(ROBOT, position, masses))
    weight = masses.weight * np.linalg.norm(GRAVITY)
    assert np.linalg.norm(state.base_force - force) < 0.002 * weight
    # The simulator's links have the model's masses and centres of mass: same moment.
    assert np.linalg.norm(state.base_moment - moment) < 0.002 * weight * ROBOT.base_radius


def test_set_payload_takes_effect_at_once_and_is_checked():
    with DeltaSim(ROBOT) as sim:
        alpha = inverse_kinematics(ROBOT, ROBOT.home)
        empty = sim.step(alpha, np.zeros(3))
        sim.set_payload(4.0)
        loaded = sim.step(alpha, np.zeros(3))
        added = loaded.base_force - empty.base_force
        assert added == pytest.approx(4.0 * GRAVITY, rel=0.002, abs=1e-6)
        for bad in (-1.0, ROBOT.payload_max + 1.0, float('nan')):
            with pytest.raises(RobotDescriptionError, match='payload'):
                sim.set_payload(bad)
        assert sim.payload == 4.0


def test_step_follows_the_contract():
    rate = 2000.0
    with DeltaSim(ROBOT, rate=rate) as sim:
        alpha = inverse_kinematics(ROBOT, ROBOT.home)
        velocity = np.array([0.02, -0.01, 0.005])  # rad/s, reached in one step
        first = sim.step(alpha, velocity)
        second = sim.step(alpha + velocity / rate, velocity)
        assert (first.time, second.time) == (1.0 / rate, 2.0 / rate)
        assert second.joint_positions == pytest.approx(alpha + 2.0 * velocity / rate,
                                                       abs=1e-9)
        for name in ('joint_positions', 'joint_velocities', 'joint_torques', 'saturated',
                     'platform_position', 'base_force', 'base_moment'):
            assert getattr(second, name).shape == (3,), name
        assert second.platform_orientation.shape == (4,)
        assert not second.saturated.any()
        sim.reset()
        assert sim.time == 0.0
        with pytest.raises(ValueError, match='position_command'):
            sim.step([0.0, float('nan'), 0.0], np.zeros(3))
        with pytest.raises(ValueError, match='velocity_command'):
            sim.step(alpha, [0.0, 0.0])
    with pytest.raises(ValueError, match='rate'):
        DeltaSim(ROBOT, rate=0.0)


@pytest.mark.parametrize('profile', [BALANCED, BASELINE])
@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_in_motion_the_base_force_is_newtons_and_the_moment_eulers(table, profile, payload):
    row = row_of(table, profile, payload)
    assert row['newton_force_error'] < 0.005
    assert row['newton_euler_moment_error'] < 0.005


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_on_the_quintic_the_simulator_agrees_with_the_model(table, payload):
    row = row_of(table, BASELINE, payload)
    assert row['model_force_error'] < 0.02
    assert row['sim_peak_force'] == pytest.approx(row['model_peak_force'], rel=0.02)


def test_the_static_force_read_before_each_move_is_the_weight(table):
    for row in table:
        assert row['sim_static_force'] == pytest.approx(row['weight'], rel=0.002)


def test_loops_stay_closed_the_platform_level_and_the_joints_on_track(table):
    for row in table:
        assert row['max_loop_gap'] < 0.5e-3
        assert row['max_orientation_drift'] < 1e-3
        assert row['max_joint_tracking_error'] < 0.03e-3
        assert row['saturated_steps'] == 0


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_the_balanced_profile_cuts_the_measured_peak_force_by_30_percent(table, payload):
    row = row_of(table, BALANCED, payload)
    assert row['sim_force_reduction'] >= 0.30
    assert 0.0 < row['sim_moment_reduction'] < row['sim_force_reduction']
    # how close the measurement gets to the bound 4 M |dS| / T^2
    assert row['sim_peak_force'] == pytest.approx(row['force_lower_bound'], rel=0.005)


def test_the_wrong_payload_case_carries_the_payload_and_is_reported(table):
    wrong = row_of(table, BALANCED, 4.0, planned_payload=0.0)
    assert wrong['sim_static_force'] == pytest.approx(row_of(table, BALANCED, 4.0)['weight'],
                                                      rel=0.002)
    assert wrong['model_force_degradation'] > 0.0
    assert wrong['sim_force_degradation'] is not None
    assert row_of(table, BALANCED, 4.0)['sim_force_degradation'] is None


def test_a_weak_servo_saturates_and_says_so():
    data = yaml.safe_load(default_robot_path().read_text())
    data['joints']['torque_max'] = 700.0
    weak = robot_from_dict(data)
    plan = plan_move(ROBOT, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                     profile=BASELINE)
    result = simulate(weak, plan)
    assert result.saturated_steps > 0
    assert np.abs(result.joint_torques).max() <= weak.torque_max * (1.0 + 1e-9)
    assert result.max_tracking_error > 1e-3  # it falls behind, visibly


def test_compare_sim_json_is_pure_json_with_the_figures(capfd, tmp_path):
    figure = tmp_path / 'shaking.png'
    assert main(['compare', '--sim', '--json', '--plot', str(figure)]) == 0
    rows = json.loads(capfd.readouterr().out)
    # three profiles at 0 and 4 kg, and the balanced one planned for 0 kg carrying 4 kg
    assert [(row['profile'], row['payload'], row['planned_payload']) for row in rows] == [
        (profile, payload, payload) for payload in (0.0, 4.0)
        for profile in ('com_bangbang', 'platform_quintic', 'com_shaped')] + [
        ('com_bangbang', 4.0, 0.0)]
    for key in ('profile', 'payload', 'model_peak_force', 'sim_peak_force',
                'model_peak_moment', 'sim_peak_moment', 'sim_static_force', 'weight',
                'max_joint_tracking_error', 'model_frame_residual_amplitude',
                'wrench_frame_residual_amplitude'):
        assert all(key in row for row in rows), key
    assert figure.read_bytes().startswith(b'\x89PNG')


def test_render_writes_three_views(capfd, tmp_path):
    image = tmp_path / 'move.png'
    assert main(['render', '--output', str(image), '--size', '64']) == 0
    assert str(image) in capfd.readouterr().out
    header = image.read_bytes()[:24]
    assert header.startswith(b'\x89PNG')
    width, height = int.from_bytes(header[16:20], 'big'), int.from_bytes(header[20:24], 'big')
    assert (width, height > 64) == (3 * 64, True)  # start, middle and end, and the titles


def test_a_belt_s_object_rides_its_belt_then_the_platform_and_stays_where_let_go():
    """
    The object's body moves at its belt's velocity, then with the platform, then not at all.

    At p0 + v n h after n steps on its belt; with the platform that holds it; put once let
    go.  It has no mass and no collision shape: the base's wrench is that of a sim without
    it, to the last digit, even as it sits inside the platform.
    """
    velocity, steps = np.array([0.0, 0.3, 0.0]), 50
    with DeltaSim(ROBOT) as sim, DeltaSim(ROBOT) as bare:
        alpha = inverse_kinematics(ROBOT, ROBOT.home)
        start = sim.step(alpha, np.zeros(3)).platform_position
        bare.step(alpha, np.zeros(3))
        coming = sim.objects.put(start - steps * velocity / sim.rate, velocity)
        inside = sim.objects.put(start, np.zeros(3))
        sim.objects.take(inside)
        move = np.array([0.1, -0.05, 0.08])  # rad/s: the platform moves
        for step in range(1, steps + 1):
            state = sim.step(alpha + step * move / sim.rate, move)
            alone = bare.step(alpha + step * move / sim.rate, move)
            assert np.array_equal(state.base_force, alone.base_force)
            assert np.array_equal(state.base_moment, alone.base_moment)
            assert np.array_equal(sim.objects.state(inside)[0], state.platform_position)
        position, riding = sim.objects.state(coming)
        assert position == pytest.approx(start, abs=1e-12)
        assert np.array_equal(riding, velocity) and sim.objects.state(inside)[1] is None
        assert np.linalg.norm(state.platform_position - start) > 1e-3  # it went with the tool
        sim.objects.let_go(inside)
        for step in range(10):
            sim.step(alpha, np.zeros(3))
        assert np.array_equal(sim.objects.state(inside)[0], state.platform_position)
        assert sim.objects.positions() == pytest.approx(np.array(
            [start + 10 * velocity / sim.rate, state.platform_position]), abs=1e-12)
        sim.objects.remove(coming)
        assert sim.objects.handles == (inside,)
