"""The shaped CoM time law: reductions, residuals by solve_ivp, failures, cache, planner use."""

from dataclasses import dataclass

from delta_balance import load_robot, plan_move, PlanningError, RobotDescriptionError
from delta_balance.model.frame_response import frame_figures, residual_weights
from delta_balance.planning.paper import PAPER_MOVE
from delta_balance.planning.sampling import sample_times
from delta_balance.planning.shaped import band_amplitudes, DURATION_TOLERANCE, shaped_law
from delta_balance.planning.shaped_plots import plot_tradeoff, tradeoff
from delta_balance.planning.time_laws import TIME_LAWS
import numpy as np
import pytest
from scipy.integrate import solve_ivp

RATE = 1000.0
UNCERTAINTY = 0.10
TOLERANCE = 5e-5


@dataclass(frozen=True)
class Mode:
    """A frame mode with the attributes of model/frame.FrameMode."""

    direction: tuple
    frequency: float
    damping: float
    modal_mass: float


FRAME = (Mode((1.0, 0.0, 0.0), 20.0, 0.02, 400.0), Mode((0.0, 1.0, 0.0), 24.0, 0.02, 400.0),
         Mode((0.0, 0.0, 1.0), 60.0, 0.02, 400.0))


@pytest.fixture(scope='module')
def move():
    """Return the moving mass (kg) and CoM displacement (m) of the paper's move, empty."""
    plan = plan_move(load_robot(), PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration)
    return plan.moving_mass, plan.com_positions[-1] - plan.com_positions[0]


def ivp_residuals(force, duration, mode, frequencies):
    """
    Free amplitudes after ``duration`` of the mode at each frequency, by solve_ivp.

    ``force(t)`` (3,) is the force on the frame; every frequency is integrated at once.
    """
    omega = 2 * np.pi * np.asarray(frequencies)
    damped = omega * np.sqrt(1 - mode.damping ** 2)

    def rates(t, state):
        x, v = state.reshape(2, -1)
        modal = force(t) @ np.asarray(mode.direction) / mode.modal_mass
        return np.concatenate([v, modal - 2 * mode.damping * omega * v - omega ** 2 * x])

    end = solve_ivp(rates, (0, duration), np.zeros(2 * len(omega)), method='DOP853',
                    rtol=1e-10, atol=1e-13, max_step=duration / 500).y[:, -1]
    x, v = end.reshape(2, -1)
    return np.abs(x + 1j * (v + mode.damping * omega * x) / damped)


def law_force(law, moving_mass, displacement, duration):
    return lambda t: -moving_mass * law.evaluate(t / duration)[2] * displacement / duration ** 2


def test_residual_weights_match_solve_ivp_and_the_free_vibration():
    t = np.linspace(0.0, 0.1, 41)
    modal = np.sin(40 * t) + 30 * t  # m/s^2, linear between the samples
    mode = Mode((1.0, 0.0, 0.0), 15.0, 0.3, 1.0)
    frequencies = np.array([9.0, 15.0, 31.0])
    amplitude = np.abs(residual_weights(t, 2 * np.pi * frequencies, mode.damping) @ modal)
    expected = ivp_residuals(lambda s: np.array([np.interp(s, t, modal), 0, 0]), t[-1], mode,
                             frequencies)
    assert amplitude == pytest.approx(expected, rel=1e-7)
    # After the move the mode rings freely: x(t) = A e^(-zeta w s) sin(w_d s + phi), from
    # z = (x' + zeta w x) / w_d + i x.
    omega = 2 * np.pi * frequencies[1]
    z = residual_weights(t, [omega], mode.damping)[0] @ modal
    state = [z.imag, omega * np.sqrt(1 - mode.damping ** 2) * z.real - mode.damping * omega
             * z.imag]
    s = np.linspace(0, 2 / frequencies[1], 2001)
    free = solve_ivp(lambda _, y: [y[1], -2 * mode.damping * omega * y[1] - omega ** 2 * y[0]],
                     (0, s[-1]), state, t_eval=s, rtol=1e-11, atol=1e-14).y[0]
    envelope = np.abs(free) * np.exp(mode.damping * omega * s)
    assert envelope.max() == pytest.approx(abs(z), rel=1e-4)


def test_without_frame_or_jerk_the_law_is_the_bangbang(move):
    law = shaped_law(PAPER_MOVE.duration, RATE, *move, (), UNCERTAINTY, TOLERANCE)
    assert law.peak_acceleration == pytest.approx(4.0, rel=1e-3)
    assert law.lp_gap == pytest.approx(0.0, abs=1e-9)
    tau = np.linspace(0, 1, 2001)
    sigma = law.evaluate(tau)[0]
    assert np.abs(sigma - TIME_LAWS['bangbang'].evaluate(tau)[0]).max() < 1e-4


@pytest.mark.parametrize('jerk_max', [5000.0, 20000.0])
def test_a_jerk_bound_alone_gives_the_trapezoid(move, jerk_max):
    mass, displacement = move
    length, duration = np.linalg.norm(displacement), PAPER_MOVE.duration
    law = shaped_law(duration, RATE, mass, displacement, (), UNCERTAINTY, TOLERANCE, jerk_max)
    trapezoid = jerk_max * duration / 4 * (1 - np.sqrt(1 - 32 * length
                                                       / (jerk_max * duration ** 3)))
    assert law.peak_acceleration * length / duration ** 2 == pytest.approx(trapezoid, rel=5e-3)
    jerk = np.diff(law.accelerations) / np.diff(law.nodes) * length / duration ** 3
    assert np.abs(jerk).max() <= jerk_max * (1 + 1e-6)
    assert law.evaluate([0.0, 1.0])[2] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_the_law_is_exact_at_the_plan_samples_and_goes_rest_to_rest(move):
    law = shaped_law(PAPER_MOVE.duration, RATE, *move, FRAME, UNCERTAINTY, TOLERANCE)
    tau = sample_times(PAPER_MOVE.duration, RATE) / PAPER_MOVE.duration
    assert np.array_equal(law.nodes, tau)
    assert np.array_equal(law.evaluate(tau)[2], law.accelerations)
    sigma, rate, _ = law.evaluate(np.array([0.0, 1.0]))
    assert sigma == pytest.approx([0.0, 1.0], abs=1e-12)
    assert rate == pytest.approx([0.0, 0.0], abs=1e-12)
    fine = np.linspace(0, 1, 100001)
    sigma, rate, accel = law.evaluate(fine)
    step = fine[1] - fine[0]
    assert np.abs(np.gradient(sigma, step) - rate)[1:-1].max() < 1e-6
    off_nodes = np.abs(fine[:, None] - tau).min(axis=1) > 2 * step  # sigma''' steps at nodes
    assert np.abs(np.gradient(rate, step) - accel)[off_nodes].max() < 1e-6
    assert law.name == 'shaped'
    assert law.peak_acceleration == pytest.approx(law.lp_peak, rel=1e-9)
    assert law.bangbang_ratio == pytest.approx(law.peak_acceleration / 4)


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_every_band_residual_is_within_tolerance_by_solve_ivp(payload):
    robot = load_robot()
    plans = {profile: plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                                payload=payload, profile=profile)
             for profile in ('com_bangbang', 'platform_quintic')}
    mass, com = plans['com_bangbang'].moving_mass, plans['com_bangbang'].com_positions
    displacement = com[-1] - com[0]
    duration = PAPER_MOVE.duration
    law = shaped_law(duration, RATE, mass, displacement, FRAME, UNCERTAINTY, TOLERANCE)
    force = law_force(law, mass, displacement, duration)
    bangbang = law_force(TIME_LAWS['bangbang'], mass, displacement, duration)
    for index, mode in enumerate(FRAME):
        band = mode.frequency * (1 + UNCERTAINTY * np.linspace(-1, 1, 41))
        worst = ivp_residuals(force, duration, mode, band).max()
        assert worst <= TOLERANCE * 1.01
        assert worst == pytest.approx(law.band_residuals[index], rel=0.02)
    # The test can fail: the bang-bang leaves far more than the tolerance on the 20 Hz band.
    assert ivp_residuals(bangbang, duration, FRAME[0], [18.0, 20.0, 22.0]).max() > 5 * TOLERANCE
    shaped_peak = mass * np.linalg.norm(displacement) * law.peak_acceleration / duration ** 2
    assert shaped_peak <= 0.88 * plans['platform_quintic'].peak_shaking_force


def test_band_amplitudes_of_sampled_forces_match_solve_ivp():
    plan = plan_move(load_robot(), PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                     profile='platform_quintic')
    force = -plan.moving_mass * plan.com_accelerations  # on the frame, varying direction
    bands, amplitudes = band_amplitudes(plan.t, force, FRAME, UNCERTAINTY, count=5)
    for mode, band, amplitude in zip(FRAME, bands, amplitudes):
        expected = ivp_residuals(lambda s: np.array([np.interp(s, plan.t, column)
                                                     for column in force.T]),
                                 plan.duration, mode, band)
        assert amplitude == pytest.approx(expected, rel=1e-6)


def test_a_frame_and_a_jerk_bound_together(move):
    mass, displacement = move
    length, duration = np.linalg.norm(displacement), PAPER_MOVE.duration
    law = shaped_law(duration, RATE, mass, displacement, FRAME, UNCERTAINTY, TOLERANCE, 8000.0)
    jerk = np.diff(law.accelerations) / np.diff(law.nodes) * length / duration ** 3
    assert np.abs(jerk).max() <= 8000.0 * (1 + 1e-6)
    assert max(law.band_residuals) <= TOLERANCE * (1 + 1e-6)
    free = shaped_law(duration, RATE, mass, displacement, FRAME, UNCERTAINTY, TOLERANCE)
    assert law.peak_acceleration > free.peak_acceleration


def test_a_move_too_short_gives_the_shortest_duration_that_passes(move):
    frame = FRAME[:1]
    with pytest.raises(PlanningError, match=r'mode 0 \(direction \[1.0, 0.0, 0.0\], 20 Hz') \
            as error:
        shaped_law(0.05, RATE, *move, frame, UNCERTAINTY, 5e-6)
    shortest = error.value.shortest_duration
    assert f'the shortest duration that passes is {shortest:.4f} s' in str(error.value)
    assert max(shaped_law(shortest, RATE, *move, frame, UNCERTAINTY, 5e-6).band_residuals) \
        <= 5e-6 * (1 + 1e-6)
    with pytest.raises(PlanningError) as below:
        shaped_law(shortest - 2 * DURATION_TOLERANCE, RATE, *move, frame, UNCERTAINTY, 5e-6)
    assert below.value.shortest_duration == pytest.approx(shortest, abs=DURATION_TOLERANCE)


def test_the_error_names_the_mode_that_binds(move):
    frame = (Mode((0.0, 0.0, 1.0), 60.0, 0.02, 4000.0), FRAME[0])  # mode 0 barely moves
    with pytest.raises(PlanningError, match=r'mode 1 \(direction \[1.0, 0.0, 0.0\], 20 Hz'):
        shaped_law(0.05, RATE, *move, frame, UNCERTAINTY, 5e-6)


def test_an_impossible_jerk_bound_names_the_jerk_and_the_shortest_duration(move):
    mass, displacement = move
    with pytest.raises(PlanningError, match='jerk_max = 2000 m/s') as error:
        shaped_law(PAPER_MOVE.duration, RATE, mass, displacement, (), UNCERTAINTY, TOLERANCE,
                   2000.0)
    trapezoid = (32 * np.linalg.norm(displacement) / 2000.0) ** (1 / 3)  # 1 - 32 D / (J T^3) = 0
    assert error.value.shortest_duration == pytest.approx(trapezoid, abs=2e-3)


def test_identical_requests_share_one_law(move):
    law = shaped_law(PAPER_MOVE.duration, RATE, *move, FRAME, UNCERTAINTY, TOLERANCE)
    same = shaped_law(PAPER_MOVE.duration, RATE, move[0], move[1].tolist(), list(FRAME),
                      UNCERTAINTY, TOLERANCE)
    assert same is law
    assert shaped_law(PAPER_MOVE.duration, RATE, *move, FRAME, UNCERTAINTY, 2 * TOLERANCE) \
        is not law
    with pytest.raises(ValueError):
        law.nodes[0] = 0.5  # read-only: a caller cannot change the cached law


@pytest.mark.parametrize('change, error, name', [
    ({'moving_mass': 0.0}, PlanningError, 'moving_mass'),
    ({'displacement': (0.0, 0.0, 0.0)}, PlanningError, 'displacement'),
    ({'duration': -1.0}, PlanningError, 'duration'),
    ({'jerk_max': 0.0}, PlanningError, 'jerk_max'),
    ({'frequency_uncertainty': 1.0}, RobotDescriptionError, 'frequency_uncertainty'),
    ({'residual_tolerance': float('nan')}, RobotDescriptionError, 'residual_tolerance'),
    ({'modes': (Mode((1.0, 0.0, 0.0), 20.0, 1.0, 400.0),)}, RobotDescriptionError,
     r'modes\[0\].damping'),
    ({'modes': (Mode((1.0, 1.0, 0.0), 20.0, 0.02, 400.0),)}, RobotDescriptionError,
     r'modes\[0\].direction'),
    ({'modes': (Mode((1.0, 0.0, 0.0), -20.0, 0.02, 400.0),)}, RobotDescriptionError,
     r'modes\[0\].frequency'),
])
def test_bad_inputs_are_refused_with_their_name(move, change, error, name):
    request = {'duration': PAPER_MOVE.duration, 'rate': RATE, 'moving_mass': move[0],
               'displacement': move[1], 'modes': FRAME, 'frequency_uncertainty': UNCERTAINTY,
               'residual_tolerance': TOLERANCE}
    with pytest.raises(error, match=name):
        shaped_law(**{**request, **change})


def test_com_shaped_plans_the_law_of_the_move_against_the_robot_frame(move):
    robot = load_robot()
    frame = robot.frame
    plan = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                     profile='com_shaped')
    law = shaped_law(PAPER_MOVE.duration, RATE, *move, frame.modes,
                     frame.frequency_uncertainty, frame.residual_tolerance)
    mass, displacement = move
    expected = mass * np.linalg.norm(displacement) * law.peak_acceleration \
        / PAPER_MOVE.duration ** 2
    assert plan.peak_shaking_force == pytest.approx(expected, rel=1e-9)
    assert plan.max_com_path_deviation < 1e-9
    # The plan's own frame figures, by the exact first-order-hold response of its samples
    # (model/frame_response.py, another route than the LP's kernel), meet the tolerance.
    figures = frame_figures(frame, plan.t, plan.shaking_force)
    assert figures['frame_worst_residual_amplitude'] <= frame.residual_tolerance * 1.01
    quintic = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                        profile='platform_quintic')
    assert plan.peak_shaking_force <= 0.88 * quintic.peak_shaking_force


def test_the_tradeoff_falls_to_the_bangbang_once_it_is_tolerated(tmp_path):
    tolerances = np.array([20e-6, 100e-6, 600e-6])  # the last above the bang-bang's residual
    curve = tradeoff(load_robot(), tolerances=tolerances)
    assert np.all(np.diff(curve['peak_force']) <= 0)  # a looser tolerance never costs force
    residual, force = curve['bangbang']
    assert residual < tolerances[-1]
    assert curve['peak_force'][-1] == pytest.approx(force, rel=1e-3)
    assert curve['quintic'][1] > curve['peak_force'][0]
    plot_tradeoff([curve], tmp_path / 'tradeoff.png')
    assert (tmp_path / 'tradeoff.png').stat().st_size > 0
