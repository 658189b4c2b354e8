"""The frame: its description refused when wrong, its FOH response checked by other routes."""

import copy
import json
import math

from delta_balance.analysis.frame_plots import plot_residual_sweep
from delta_balance.cli import main
from delta_balance.model.description import (default_robot_path, load_robot, robot_from_dict,
                                             RobotDescriptionError)
from delta_balance.model.frame import Frame, frame_from_dict, FrameMode, highest_frequency
from delta_balance.model.frame_response import (band_count, band_frequencies, frame_figures,
                                                frame_reaction, free_vibration_peak,
                                                modal_response, oscillator_response,
                                                residual_amplitude, residual_spectrum,
                                                residual_weights, settling_time)
from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import PAPER_MOVE, summary
from delta_balance.planning.time_laws import TIME_LAWS
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import lsim
import yaml


@pytest.fixture(scope='module')
def paper_data():
    with open(default_robot_path(), encoding='utf-8') as stream:
        return yaml.safe_load(stream)


@pytest.fixture(scope='module')
def robot():
    return load_robot()


@pytest.fixture(scope='module')
def plans(robot):
    return {profile: plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                               profile=profile)
            for profile in ('com_bangbang', 'platform_quintic')}


def one_mode(frequency, damping=0.02, direction=(1.0, 0.0, 0.0), modal_mass=400.0,
             uncertainty=0.1, settle=5e-5):
    direction = np.asarray(direction, dtype=float)
    return Frame((FrameMode(direction / np.linalg.norm(direction), frequency, damping,
                            modal_mass),), uncertainty, 5e-5, settle)


def piecewise_solve_ivp(t, load, omega, damping, state=(0.0, 0.0)):
    """x, x' at every stamp, integrating each interval's linear load with DOP853."""
    states = [np.array(state, dtype=float)]
    for k in range(len(t) - 1):
        def rhs(time, y, k=k):
            g = load[k] + (load[k + 1] - load[k]) * (time - t[k]) / (t[k + 1] - t[k])
            return [y[1], g - 2.0 * damping * omega * y[1] - omega ** 2 * y[0]]
        states.append(solve_ivp(rhs, (t[k], t[k + 1]), states[-1], method='DOP853',
                                rtol=1e-12, atol=1e-16).y[:, -1])
    return np.array(states)


# The description

def test_the_default_robot_has_the_assumed_portal_frame(robot):
    frame = robot.frame
    assert [mode.frequency for mode in frame.modes] == [20.0, 24.0, 60.0]
    assert np.array([mode.direction for mode in frame.modes]) == pytest.approx(np.eye(3))
    assert {mode.damping for mode in frame.modes} == {0.02}
    assert {mode.modal_mass for mode in frame.modes} == {400.0}
    assert (frame.frequency_uncertainty, frame.residual_tolerance,
            frame.settle_tolerance) == (0.1, 5e-5, 5e-5)
    assert highest_frequency(frame) == pytest.approx(66.0)
    assert frame.modes[0].omega == pytest.approx(40 * math.pi)
    assert frame.modes[0].damped_omega == pytest.approx(40 * math.pi * math.sqrt(1 - 4e-4))


def test_without_a_frame_section_the_frame_is_rigid_and_has_no_figures(paper_data, plans):
    data = copy.deepcopy(paper_data)
    del data['frame']
    rigid = robot_from_dict(data)
    assert rigid.frame is None
    assert not any(key.startswith('frame') for key in summary(plans['com_bangbang'], rigid))


def test_a_direction_is_normalised(paper_data):
    data = copy.deepcopy(paper_data['frame'])
    data['modes'] = [{'direction': [3, 4, 0], 'frequency': 20.0, 'damping': 0.02,
                      'modal_mass': 400.0}]
    assert frame_from_dict(data).modes[0].direction == pytest.approx([0.6, 0.8, 0.0])


def _set(path, value):
    def change(frame):
        *parents, last = path
        for key in parents:
            frame = frame[key]
        frame[last] = value
    return change


def _add_mode(frame):
    frame['modes'].append({'direction': [1, 1, 1], 'frequency': 90.0, 'damping': 0.02,
                           'modal_mass': 400.0})


@pytest.mark.parametrize('change, expected', [
    (_set(('modes', 1, 'frequency'), -2.0), 'frame.modes[1].frequency = -2.0 must be > 0'),
    (_set(('modes', 0, 'frequency'), 0.0), 'frame.modes[0].frequency = 0.0 must be > 0'),
    (_set(('modes', 2, 'damping'), 1.0), 'frame.modes[2].damping = 1.0 must be in [0, 1)'),
    (_set(('modes', 0, 'damping'), -0.01), 'frame.modes[0].damping = -0.01 must be in'),
    (_set(('modes', 1, 'modal_mass'), 0.0), 'frame.modes[1].modal_mass = 0.0 must be > 0'),
    (_set(('modes', 0, 'direction'), [0, 0, 0]),
     'frame.modes[0].direction = [0, 0, 0] must be of non-zero length'),
    (_set(('modes', 0, 'direction'), [1, 0]), 'frame.modes[0].direction = [1, 0] must be 3'),
    (_set(('modes', 1, 'direction'), [1, 1, 0]),
     'frame.modes[0].direction = [1, 0, 0] must be orthogonal to frame.modes[1].direction = '
     '[1, 1, 0]'),
    (_add_mode, 'must be a list of 1 to 3 modes'),
    (_set(('modes',), []), 'frame.modes = [] must be a list of 1 to 3 modes'),
    (_set(('modes', 0, 'stiffness'), 1e6), 'unknown key frame.modes[0].stiffness = 1000000.0'),
    (_set(('shape',), 'portal'), "unknown key frame.shape = 'portal'"),
    (_set(('residual_tolerance',), 0.0), 'frame.residual_tolerance = 0.0 must be > 0'),
    (_set(('settle_tolerance',), -1e-5), 'frame.settle_tolerance = -1e-05 must be > 0'),
    (_set(('frequency_uncertainty',), 1.0), 'frame.frequency_uncertainty = 1.0 must be in'),
    (_set(('frequency_uncertainty',), -0.1), 'frame.frequency_uncertainty = -0.1 must be in'),
    (_set(('modes', 0, 'frequency'), 'high'), "frame.modes[0].frequency = 'high' must be a"),
])
def test_a_bad_frame_is_refused_naming_key_and_value(paper_data, change, expected):
    data = copy.deepcopy(paper_data)
    change(data['frame'])
    with pytest.raises(RobotDescriptionError) as error:
        robot_from_dict(data)
    assert expected in str(error.value)


def test_a_missing_frame_key_is_refused(paper_data):
    data = copy.deepcopy(paper_data)
    del data['frame']['modes'][0]['modal_mass']
    with pytest.raises(RobotDescriptionError, match=r'missing key frame.modes\[0\].modal_mass'):
        robot_from_dict(data)


def test_the_band_spans_f_plus_minus_u_and_holds_f(robot):
    frequency, uncertainty = robot.frame.modes[2].frequency, robot.frame.frequency_uncertainty
    count = band_count(frequency, uncertainty, PAPER_MOVE.duration)
    frequencies = band_frequencies(frequency, uncertainty, count)
    assert count % 2 == 1 and frequencies[count // 2] == pytest.approx(60.0)
    assert (frequencies[0], frequencies[-1]) == pytest.approx((54.0, 66.0))
    assert np.diff(frequencies).max() <= 0.09 / PAPER_MOVE.duration
    assert band_frequencies(frequency, uncertainty, 1) == pytest.approx([60.0])
    # an LP's band: ``density`` frequencies per 1 / T of band width, the ends included
    for density in (1.0, 3.0):
        lp = band_frequencies(frequency, uncertainty,
                              band_count(frequency, uncertainty, PAPER_MOVE.duration, density))
        assert (lp[0], lp[-1]) == pytest.approx((54.0, 66.0))
        assert np.diff(lp).max() <= 1.0 / (density * PAPER_MOVE.duration)
        assert np.diff(lp).max() > 1.0 / (density * PAPER_MOVE.duration) / 2


# The response against independent routes

def test_response_to_a_piecewise_linear_force_on_uneven_stamps_matches_solve_ivp():
    rng = np.random.default_rng(7)
    t = np.sort(np.concatenate(([0.0, 0.25], rng.uniform(0.0, 0.25, 40))))
    force = rng.normal(scale=300.0, size=(len(t), 3))
    frame = Frame((FrameMode(np.array([0.6, 0.8, 0.0]), 20.0, 0.02, 400.0),
                   FrameMode(np.array([0.0, 0.0, 1.0]), 7.0, 0.3, 150.0)), 0.1, 5e-5, 5e-5)
    response = modal_response(frame, t, force)
    for index, mode in enumerate(frame.modes):
        reference = piecewise_solve_ivp(t, force @ mode.direction / mode.modal_mass,
                                        mode.omega, mode.damping)
        scale = np.abs(reference).max(axis=0)
        assert np.abs(response.displacements[:, index] - reference[:, 0]).max() \
            <= 1e-9 * scale[0]
        assert np.abs(response.velocities[:, index] - reference[:, 1]).max() <= 1e-9 * scale[1]


def test_response_to_a_quintic_force_matches_solve_ivp_on_the_smooth_force():
    duration, peak, mode = 0.15, 1000.0, one_mode(24.0).modes[0]

    def load(time):
        return peak * TIME_LAWS['quintic'].evaluate(np.clip(time / duration, 0.0, 1.0))[2] \
            / mode.modal_mass

    reference = solve_ivp(lambda time, y: [y[1], load(time) - 2 * mode.damping * mode.omega
                                           * y[1] - mode.omega ** 2 * y[0]],
                          (0.0, duration), [0.0, 0.0], method='DOP853', rtol=1e-12,
                          atol=1e-16, dense_output=True)
    t = np.linspace(0.0, duration, 3001)  # 20 kHz: the hold's error is (h / T)^2 small
    x, v = oscillator_response(t, load(t)[:, None], np.array([mode.omega]),
                               np.array([mode.damping]))
    exact_x, exact_v = reference.sol(t)
    assert np.abs(x[:, 0] - exact_x).max() <= 1e-5 * np.abs(exact_x).max()
    assert np.abs(v[:, 0] - exact_v).max() <= 1e-5 * np.abs(exact_v).max()


def test_a_long_heavily_damped_series_matches_lsim_across_blocks():
    t = np.linspace(0.0, 2.5, 2501)  # zeta w (t - t0) = 1410: three blocks
    load = np.sin(2 * math.pi * 3.0 * t) * (t < 2.0) + 0.3 * np.cos(2 * math.pi * 41.0 * t)
    omega, damping = 2 * math.pi * 100.0, 0.9
    x, v = oscillator_response(t, load[:, None], np.array([omega]), np.array([damping]))
    system = ([[0.0, 1.0], [-omega ** 2, -2 * damping * omega]], [[0.0], [1.0]], np.eye(2),
              np.zeros((2, 1)))
    _, _, states = lsim(system, load, t, interp=True)
    assert np.all(np.isfinite(x))
    assert np.abs(x[:, 0] - states[:, 0]).max() <= 1e-9 * np.abs(states[:, 0]).max()
    assert np.abs(v[:, 0] - states[:, 1]).max() <= 1e-9 * np.abs(states[:, 1]).max()
    end = residual_spectrum(t, load[:, None], np.array([omega]), np.array([damping]))
    assert end == pytest.approx(residual_amplitude(x[-1], v[-1], omega, damping), rel=1e-9)


def test_the_residual_weights_give_the_end_state_of_uneven_stamps_as_solve_ivp_does():
    rng = np.random.default_rng(11)
    t = np.sort(np.concatenate(([0.0, 0.2], rng.uniform(0.0, 0.2, 30))))
    load = rng.normal(scale=5.0, size=len(t))  # m/s^2, linear between the stamps
    omega, damping = 2 * math.pi * np.array([12.0, 31.0]), np.array([0.05, 0.4])
    residuals = residual_weights(t, omega, damping) @ load
    for residual, w, zeta in zip(residuals, omega, damping):
        x, v = piecewise_solve_ivp(t, load, w, zeta)[-1]
        damped = w * math.sqrt(1 - zeta ** 2)
        assert residual == pytest.approx(complex((v + zeta * w * x) / damped, x), rel=1e-9)
    spectrum = residual_spectrum(t, np.repeat(load[:, None], 2, axis=1), omega, damping)
    assert np.abs(residuals) == pytest.approx(spectrum, rel=1e-12)


def test_more_stamps_on_the_same_linear_pieces_change_nothing():
    coarse = np.array([0.0, 0.01, 0.013, 0.05, 0.051, 0.09])
    force = np.array([0.0, 800.0, -200.0, 300.0, 900.0, 0.0])
    fine = np.unique(np.concatenate([coarse, np.linspace(0.0, 0.09, 97)]))
    frame = one_mode(33.0, damping=0.05)
    coarse_x = modal_response(frame, coarse, np.outer(force, [1, 0, 0])).displacements
    fine_x = modal_response(frame, fine, np.outer(np.interp(fine, coarse, force),
                                                  [1, 0, 0])).displacements
    assert fine_x[np.searchsorted(fine, coarse)] == pytest.approx(coarse_x, rel=1e-10,
                                                                  abs=1e-18)


def test_an_impulse_leaves_the_textbook_free_vibration():
    frame = one_mode(10.0, damping=0.05, modal_mass=200.0)
    mode = frame.modes[0]
    width, impulse = 1e-4, 2.0  # N s, a triangle of 2 width at t = width
    t = np.concatenate(([0.0, width, 2 * width], np.linspace(3 * width, 1.0, 10000)))
    force = np.zeros((len(t), 3))
    force[1, 0] = impulse / width
    response = modal_response(frame, t, force)
    after = t > 2 * width
    lag = t[after] - width
    expected = impulse / (mode.modal_mass * mode.damped_omega) * np.exp(
        -mode.damping * mode.omega * lag) * np.sin(mode.damped_omega * lag)
    x = response.displacements[after, 0]
    assert np.abs(x - expected).max() <= 1e-5 * np.abs(expected).max()
    amplitude = residual_amplitude(response.displacements[2, 0], response.velocities[2, 0],
                                   mode.omega, mode.damping)
    assert amplitude == pytest.approx(impulse / (mode.modal_mass * mode.damped_omega)
                                      * math.exp(-mode.damping * mode.omega * width), rel=2e-5)
    rising = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    assert np.diff(t[after][rising]).mean() == pytest.approx(2 * math.pi / mode.damped_omega,
                                                             rel=1e-4)
    crests = [x[start:end].max() for start, end in zip(rising[:-1], rising[1:])]
    assert np.array(crests[1:]) / crests[:-1] == pytest.approx(
        math.exp(-2 * math.pi * mode.damping / math.sqrt(1 - mode.damping ** 2)), rel=1e-4)


def test_settling_time_and_peak_after_match_a_simulated_free_vibration(plans):
    mode = one_mode(20.0).modes[0]
    plan = plans['com_bangbang']
    response = modal_response(one_mode(20.0), plan.t, plan.shaking_force)
    start = (response.end_displacements[0], response.end_velocities[0])
    amplitude = residual_amplitude(*start, mode.omega, mode.damping)
    tolerance = 5e-5
    settle = settling_time(amplitude, mode.omega, mode.damping, tolerance)
    free = solve_ivp(lambda time, y: [y[1], -2 * mode.damping * mode.omega * y[1]
                                      - mode.omega ** 2 * y[0]],
                     (0.0, 2.0 * settle), start, method='DOP853', rtol=1e-11, atol=1e-16,
                     t_eval=np.linspace(0.0, 2.0 * settle, 200001))
    last_above = free.t[np.abs(free.y[0]) > tolerance][-1]
    period = 2 * math.pi / mode.damped_omega
    assert settle - period <= last_above <= settle
    assert free_vibration_peak(*start, mode.omega, mode.damping) == pytest.approx(
        np.abs(free.y[0]).max(), rel=1e-6)


@pytest.mark.parametrize('start', [(1e-3, 0.0), (1e-3, -0.05), (1e-3, 0.3), (-2e-4, 0.4),
                                   (0.0, -0.1)])
def test_the_peak_after_is_the_largest_of_the_textbook_free_vibration(start):
    omega, damping = 2 * math.pi * 15.0, 0.2
    damped, decay = omega * math.sqrt(1 - damping ** 2), damping * omega
    t = np.linspace(0.0, 1.0, 400001)
    x0, v0 = start
    free = np.exp(-decay * t) * (x0 * np.cos(damped * t)
                                 + (v0 + decay * x0) / damped * np.sin(damped * t))
    assert free_vibration_peak(x0, v0, omega, damping) == pytest.approx(np.abs(free).max(),
                                                                        rel=1e-8)
    envelope = residual_amplitude(x0, v0, omega, damping) * np.exp(-decay * t)
    assert (np.abs(free) / envelope).max() == pytest.approx(1.0, abs=1e-6)  # touches, never over


def test_settling_time_edge_cases():
    assert settling_time(1e-5, 100.0, 0.02, 5e-5) == 0.0
    assert settling_time(1e-4, 100.0, 0.0, 5e-5) == math.inf
    assert settling_time(1e-4, 100.0, 0.02, 1e-4 / math.e) == pytest.approx(0.5)


def test_the_peak_during_the_move_is_found_between_samples(plans):
    plan = plans['platform_quintic']
    frame = one_mode(60.0, direction=(0.0, 0.0, 1.0))
    fine = np.linspace(0.0, plan.duration, 40 * (len(plan.t) - 1) + 1)
    force = np.stack([np.interp(fine, plan.t, column) for column in plan.shaking_force.T], 1)
    exact = np.abs(modal_response(frame, fine, force).displacements).max()
    sampled = np.abs(modal_response(frame, plan.t, plan.shaking_force).displacements).max()
    during = frame_figures(frame, plan.t, plan.shaking_force)['frame'][0][
        'peak_displacement_during']
    assert during == pytest.approx(exact, rel=1e-4)
    assert sampled < during  # the peak falls between two samples


def test_a_bad_series_is_refused():
    frame = one_mode(20.0)
    with pytest.raises(ValueError, match=r't\[2\] = 0.001 s follows t\[1\] = 0.001 s'):
        modal_response(frame, [0.0, 0.001, 0.001], np.zeros((3, 3)))
    with pytest.raises(ValueError, match='force'):
        modal_response(frame, [0.0, 0.001], np.zeros((2, 2)))


# The figures

def test_the_worst_residual_over_the_band_is_found_within_one_percent(robot, plans):
    frame = robot.frame
    for plan in plans.values():
        figures = frame_figures(frame, plan.t, plan.shaking_force)
        for mode, entry in zip(frame.modes, figures['frame']):
            dense = band_frequencies(mode.frequency, frame.frequency_uncertainty, 2001)
            load = plan.shaking_force @ mode.direction / mode.modal_mass
            truth = residual_spectrum(plan.t, np.repeat(load[:, None], len(dense), axis=1),
                                      2 * math.pi * dense, np.full(len(dense), mode.damping))
            assert truth.max() * 0.99 <= entry['worst_residual_amplitude'] <= truth.max()
            assert entry['worst_residual_amplitude'] >= entry['residual_amplitude']


def test_bangbang_against_quintic_residual_ratios_on_the_papers_move(plans):
    displacement = plans['com_bangbang'].com_positions[-1] - \
        plans['com_bangbang'].com_positions[0]
    horizontal = (displacement[0], displacement[1], 0.0)
    ratios = {}
    for frequency in (10.0, 20.0, 40.0):
        frame = one_mode(frequency, direction=horizontal)
        residual = {profile: frame_figures(frame, plan.t, plan.shaking_force)[
            'frame_residual_amplitude'] for profile, plan in plans.items()}
        ratios[frequency] = residual['com_bangbang'] / residual['platform_quintic']
    assert 0.7 <= ratios[10.0] <= 0.9
    assert 1.15 <= ratios[20.0] <= 1.4
    assert 7.0 <= ratios[40.0] <= 11.0


def test_the_figures_are_json_ready_and_worst_over_modes(robot, plans):
    figures = frame_figures(robot.frame, plans['com_bangbang'].t,
                            plans['com_bangbang'].shaking_force)
    assert json.loads(json.dumps(figures)) == figures
    assert [entry['frequency'] for entry in figures['frame']] == [20.0, 24.0, 60.0]
    for entry in figures['frame']:
        assert entry['peak_displacement'] == max(entry['peak_displacement_during'],
                                                 entry['peak_displacement_after'])
    for key in ('residual_amplitude', 'worst_residual_amplitude', 'settling_time'):
        assert figures[f'frame_{key}'] == max(entry[key] for entry in figures['frame'])


def test_plan_json_and_text_carry_the_frame_figures(capsys, plans, tmp_path, paper_data):
    argv = ['plan', '--start', '0,0,-1', '--goal', '0.3,0.2,-0.9', '--duration', '0.1264']
    assert main(argv + ['--json']) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures['frame_residual_amplitude'] == pytest.approx(frame_figures(
        load_robot().frame, plans['com_bangbang'].t,
        plans['com_bangbang'].shaking_force)['frame_residual_amplitude'])
    assert main(argv) == 0
    assert 'frame settling time' in capsys.readouterr().out
    data = copy.deepcopy(paper_data)
    del data['frame']
    rigid = tmp_path / 'rigid.yaml'
    rigid.write_text(yaml.safe_dump(data))
    assert main(argv + ['--json', '--robot', str(rigid)]) == 0
    assert 'frame' not in json.loads(capsys.readouterr().out)


def test_the_residual_sweep_figure_is_written(robot, tmp_path):
    path = tmp_path / 'sweep.png'
    plot_residual_sweep(robot, path, frequencies=np.linspace(8.0, 60.0, 27))
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_the_force_on_a_frame_under_a_constant_push_is_the_closed_form():
    """Undamped mode, force F from rest: x'' = (F/m) cos(w t), so the push is F - M x''."""
    frame = one_mode(20.0, damping=0.0, direction=(0.6, 0.8, 0.0))
    t = np.linspace(0.0, 0.3, 3001)
    force = np.tile([120.0, -40.0, 25.0], (len(t), 1))
    pushed = frame_reaction(frame, t, force, 30.0)
    direction = np.array([0.6, 0.8, 0.0])
    acceleration = (force[0] @ direction) / 400.0 * np.cos(2.0 * math.pi * 20.0 * t)
    expected = force - 30.0 * acceleration[:, None] * direction
    assert np.abs(pushed - expected).max() < 1e-9 * np.abs(force).max()
    # a moving mass that changes (a payload put on) scales the reaction sample by sample
    masses = np.where(t < 0.1, 30.0, 32.0)
    assert frame_reaction(frame, t, force, masses)[t >= 0.1] == pytest.approx(
        (force - 32.0 * acceleration[:, None] * direction)[t >= 0.1], abs=1e-9)
