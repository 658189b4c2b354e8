"""
The simulator's compliant frame against the modal model: free vibration, residuals, refusals.

The frame is the default one of issue 10 (20 Hz along x, 24 Hz along y, 60 Hz along z, 2 %
damping, 400 kg).  The residual a move leaves on each mode is predicted independently: each
mode integrated by solve_ivp, driven by the shaking force measured on the pinned force plate.
"""

from dataclasses import replace
import json
import math

from delta_balance import load_robot
from delta_balance.cli import main
from delta_balance.commands import compare as compare_command
from delta_balance.model.description import GRAVITY, RobotDescriptionError
from delta_balance.model.dynamics import peak_magnitude
from delta_balance.model.frame import Frame, FrameMode
from delta_balance.model.frame_response import frame_reaction
from delta_balance.model.kinematics import inverse_kinematics
from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import BALANCED, BASELINE, PAPER_MOVE, SHAPED
from delta_balance.sim import DeltaSim, simulate
import numpy as np
import pytest
from scipy.integrate import solve_ivp

ROBOT = load_robot()
RIDING_MASS = 51.0  # kg on the frame with no payload: base 25.5, links and platform 25.5


FRAME = ROBOT.frame  # 20 Hz x, 24 Hz y, 60 Hz z, 2 % damping, 400 kg, u = 10 %
MODES = FRAME.modes


def mode_of(direction, frequency, damping, modal_mass):
    return FrameMode(np.array(direction, dtype=float), frequency, damping, modal_mass)


def frame_of(modes, uncertainty):
    return Frame(tuple(modes), uncertainty, FRAME.residual_tolerance, FRAME.settle_tolerance)


def free_vibration(rate, payload, steps):
    """Displacements (steps, modes) of the frame let go from 0.1 mm, the robot held still."""
    with DeltaSim(ROBOT, rate=rate, frame=FRAME) as sim:
        sim.set_payload(payload)
        alpha = inverse_kinematics(ROBOT, ROBOT.home)
        sim.reset(alpha, frame_displacements=[1e-4] * len(MODES))
        return np.array([sim.step(alpha, np.zeros(3)).frame_displacement
                         for _ in range(steps)])


def measured_frequency_and_decrement(x, rate):
    """
    Measure the frequency and the logarithmic decrement of a sampled free vibration.

    The frequency from the zero crossings (linear interpolation), the decrement from the
    positive peaks (a parabola through three samples each).
    """
    index = np.flatnonzero(np.sign(x[:-1]) != np.sign(x[1:]))
    crossings = (index + x[index] / (x[index] - x[index + 1])) / rate
    frequency = (len(crossings) - 1) / (2.0 * (crossings[-1] - crossings[0]))
    peaks = 1 + np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0.0))
    y0, y1, y2 = x[peaks - 1], x[peaks], x[peaks + 1]
    heights = y1 - (y0 - y2) ** 2 / (8.0 * (y0 - 2.0 * y1 + y2))
    return frequency, np.log(heights[0] / heights[-1]) / (len(peaks) - 1)


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_free_vibration_has_the_described_frequency_and_decrement(payload):
    rate = 1000.0
    x = free_vibration(rate, payload, steps=500)
    for mode, column in zip(MODES, x.T):
        frequency, decrement = measured_frequency_and_decrement(column, rate)
        damped = mode.frequency * np.sqrt(1.0 - mode.damping ** 2)
        # The issue asks for 1 %; the discrete oscillator's eigenvalues are exact, 60 Hz too.
        assert frequency == pytest.approx(damped, rel=2e-3), mode
        assert decrement == pytest.approx(2.0 * np.pi * mode.damping
                                          / np.sqrt(1.0 - mode.damping ** 2), rel=2e-3), mode


def test_at_rest_the_frame_carries_the_weight_without_moving():
    with DeltaSim(ROBOT, frame=FRAME) as sim:
        alpha = inverse_kinematics(ROBOT, (0.3, 0.2, -0.9))
        sim.reset(alpha)
        for _ in range(50):
            state = sim.step(alpha, np.zeros(3))
        weight = sim.link_masses.sum() * GRAVITY
    assert np.abs(state.frame_displacement).max() < 1e-9
    assert state.base_force == pytest.approx(weight, abs=0.002 * np.linalg.norm(weight))


def predicted_residuals(result, move_end):
    """
    Residual amplitude per mode left by ``result.shaking_force`` (linear between rows).

    x'' + 2 zeta w x' + w^2 x = (f . d) / m by solve_ivp from rest to a few steps after the
    move, then A = sqrt(x^2 + ((x' + zeta w x) / w_d)^2) carried back to the move's end.
    """
    stop = move_end + 5.0 / result.rate
    amplitudes = []
    for mode in MODES:
        force = result.shaking_force @ np.array(mode.direction) / mode.modal_mass
        omega = 2.0 * np.pi * mode.frequency
        zeta, damped = mode.damping, omega * np.sqrt(1.0 - mode.damping ** 2)
        solution = solve_ivp(
            lambda t, y: [y[1], np.interp(t, result.t, force) - 2.0 * zeta * omega * y[1]
                          - omega ** 2 * y[0]],
            (0.0, stop), [0.0, 0.0], rtol=1e-10, atol=1e-14, max_step=0.5 / result.rate)
        x, velocity = solution.y[:, -1]
        amplitudes.append(np.hypot(x, (velocity + zeta * omega * x) / damped)
                          * np.exp(zeta * omega * (stop - move_end)))
    return np.array(amplitudes)


@pytest.fixture(scope='module')
def runs():
    """Simulate the paper's move, empty, per profile: (plan, pinned, compliant result)."""
    cases = {}
    for profile in (BALANCED, BASELINE, SHAPED):
        plan = plan_move(ROBOT, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                         profile=profile)
        cases[profile] = plan, simulate(ROBOT, plan), simulate(ROBOT, plan, frame=FRAME)
    return cases


@pytest.mark.parametrize('profile', [BALANCED, BASELINE])
def test_the_residuals_are_those_of_the_modes_driven_by_the_pinned_force(runs, profile):
    plan, pinned, compliant = runs[profile]
    measured = compliant.frame.residual_amplitudes
    # Within 5 %: the discrete mode takes a step's impulse w_d h exp(zeta w h) / sin(w_d h)
    # times too strongly (3.2 % at 60 Hz and 1 kHz), the linear force ~(w h)^2 / 12 too weakly.
    assert measured == pytest.approx(predicted_residuals(pinned, plan.duration), rel=0.05)
    # the end state and the envelope of the free vibration after it agree
    assert compliant.frame.envelope_amplitudes == pytest.approx(measured, rel=0.005)


@pytest.mark.parametrize('profile', [BALANCED, BASELINE, SHAPED])
def test_the_force_on_the_frame_is_the_plans_less_the_riding_mass_times_the_frames(
        runs, profile):
    """
    frame_reaction against the simulator's push on its compliant base.

    Sample by sample from the pinned run's force, which the servo's step transients are in;
    the peak from the plan's too.
    """
    plan, pinned, compliant = runs[profile]
    rows = len(pinned.t)
    through_model = frame_reaction(FRAME, pinned.t, pinned.shaking_force, plan.moving_mass)
    measured = compliant.shaking_force[:rows]
    assert np.abs(through_model - measured).max() < 0.01 * peak_magnitude(measured)
    predicted = frame_reaction(FRAME, plan.t, plan.shaking_force, plan.moving_mass)
    assert peak_magnitude(predicted) == pytest.approx(peak_magnitude(measured), rel=0.01)
    # not the rigid base's: the frame's motion changes the peak by more than that
    assert abs(peak_magnitude(measured) / plan.peak_shaking_force - 1.0) > 0.02


@pytest.mark.parametrize('profile', [BALANCED, BASELINE])
def test_the_frame_moves_the_robot_but_not_its_servoed_motion(runs, profile):
    plan, pinned, compliant = runs[profile]
    rows = len(pinned.t)
    offsets = compliant.frame.offsets
    base_acceleration = np.diff(np.concatenate([offsets[:1], offsets]), n=2, axis=0) \
        * compliant.rate ** 2
    # The force on the frame minus the riding robot's inertia is -M S'' relative to the
    # base: that of the pinned run, since the servo holds the joints to the plan.
    relative = compliant.shaking_force[:rows] + compliant.link_masses.sum() \
        * base_acceleration[:rows]
    assert np.abs(relative - pinned.shaking_force).max() < 1e-6 * pinned.peak_shaking_force
    # the measured wrench is still Newton's and Euler's, in the world
    assert np.abs(compliant.shaking_force - compliant.newton_force).max() \
        < 0.005 * compliant.peak_shaking_force
    assert np.abs(compliant.shaking_moment - compliant.newton_euler_moment).max() \
        < 0.005 * compliant.peak_shaking_moment
    # The platform, held by the robot after the move, vibrates with the frame: at least as
    # far as the largest mode within half a period (its envelope falls by exp(-pi zeta)).
    amplitudes = compliant.frame.residual_amplitudes
    assert amplitudes.max() * np.exp(-np.pi * 0.02) < compliant.frame.platform_residual \
        < np.linalg.norm(amplitudes) * 1.001
    assert compliant.max_loop_gap < 0.5e-3
    assert compliant.saturated_steps == 0


def test_a_modal_mass_not_above_what_rides_on_the_frame_is_refused():
    light = frame_of((mode_of((1.0, 0.0, 0.0), 20.0, 0.02, 20.0),), 0.1)
    with pytest.raises(RobotDescriptionError, match=r'frame\.modes\[0\]\.modal_mass = 20\.0 kg '
                       r'must exceed the 51\.0 kg that ride on the frame'):
        DeltaSim(ROBOT, frame=light)
    barely = frame_of((mode_of((0.0, 0.0, 1.0), 20.0, 0.02, RIDING_MASS + 2.0),), 0.1)
    with DeltaSim(ROBOT, frame=barely) as sim:
        with pytest.raises(RobotDescriptionError, match=r'modal_mass = 53\.0 kg must exceed '
                           r'the 55\.0 kg'):
            sim.set_payload(4.0)
        assert sim.payload == 0.0


@pytest.mark.parametrize('rate, uncertainty', [(500.0, 0.1), (1000.0, 0.7)])
def test_a_mode_too_fast_for_the_step_is_refused(rate, uncertainty):
    with pytest.raises(RobotDescriptionError, match=rf'frame\.modes\[2\]\.frequency = 60\.0 Hz '
                       rf'is too fast for the simulator at {rate:g} Hz'):
        DeltaSim(ROBOT, rate=rate, frame=frame_of(MODES, uncertainty))
    DeltaSim(ROBOT, rate=rate, frame=frame_of(MODES[:2], uncertainty)).close()  # 24 Hz is not


def test_directions_that_are_not_orthogonal_and_misplaced_displacements_are_refused():
    skew = (MODES[0], mode_of((0.6, 0.8, 0.0), 24.0, 0.02, 400.0))
    with pytest.raises(RobotDescriptionError, match='mutually orthogonal'):
        DeltaSim(ROBOT, frame=skew)
    with DeltaSim(ROBOT) as sim:
        with pytest.raises(ValueError, match='compliant frame'):
            sim.reset(frame_displacements=[1e-4])
    with DeltaSim(ROBOT, frame=MODES) as sim:  # a plain sequence of modes will do
        with pytest.raises(ValueError, match='3 finite numbers'):
            sim.reset(frame_displacements=[1e-4, 0.0])


def test_compare_sim_frame_adds_the_compliant_figures(capfd, monkeypatch):
    assert main(['compare', '--frame', '--payload', '0', '--json']) == 0
    rows = json.loads(capfd.readouterr().out)
    assert [row['profile'] for row in rows] == [BALANCED, BASELINE, SHAPED, f'{BASELINE}_zvd',
                                                f'{BASELINE}_ei']
    for row in rows[:3]:
        assert 1e-5 < row['sim_frame_residual_amplitude'] < 1e-3
        assert 1e-5 < row['sim_platform_residual'] < 2e-3
        assert row['sim_frame_peak_force'] > row['sim_peak_force']
    # the quintic shaped against the modes it excites above the tolerance: 20 and 24 Hz
    quintic, zvd, ei = rows[1], rows[3], rows[4]
    damped = math.sqrt(1.0 - 0.02 ** 2)
    assert zvd['added_duration'] == pytest.approx((1 / 20 + 1 / 24) / damped, rel=1e-9)
    assert ei['added_duration'] == pytest.approx(1 / 22.2 / damped, rel=1e-9)
    for shaped, ratio in ((zvd, 0.01), (ei, 0.05)):  # the shapers' V on the nominal modes
        residuals, plain = (np.array(row['sim_frame_mode_residuals']) for row in (shaped,
                                                                                  quintic))
        assert np.all(residuals[:2] <= ratio * plain[:2]), residuals
        assert residuals == pytest.approx(shaped['model_frame_mode_residuals'], rel=0.1,
                                          abs=5e-7)  # the compliant sim agrees with the plan
        assert shaped['sim_frame_peak_force'] < quintic['sim_frame_peak_force']
    assert PAPER_MOVE.duration < ei['duration_at_shaped_force'] < PAPER_MOVE.duration \
        + ei['added_duration']
    monkeypatch.setattr(compare_command, 'load_robot', lambda path: replace(ROBOT, frame=None))
    with pytest.raises(SystemExit):
        main(['compare', '--frame', '--payload', '0'])
    assert 'has no frame section' in capfd.readouterr().err


def test_com_shaped_leaves_the_compliant_frame_and_the_tool_still(runs):
    measured = {profile: (result.peak_shaking_force, compliant.frame.residual_amplitudes,
                          compliant.frame.platform_residual)
                for profile, (_, result, compliant) in runs.items()}
    force, residuals, platform = measured[SHAPED]
    assert np.all(residuals <= 1.5 * FRAME.residual_tolerance), residuals
    for other in (BALANCED, BASELINE):
        other_force, other_residuals, other_platform = measured[other]
        assert residuals.max() <= 0.25 * other_residuals.max()
        assert platform <= 0.25 * other_platform  # the tool at the place point, in the world
    assert force <= 0.9 * measured[BASELINE][0]
