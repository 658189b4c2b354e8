"""Input shapers against their closed forms, a shaped command's residual, the shaped rows."""

import math

from delta_balance import PlanningError
from delta_balance.model.frame_response import residual_spectrum
from delta_balance.planning.arch import CornerPath, distance_to_polyline, make_arch
from delta_balance.planning.input_shaping import (DESIGNS, ei_shaper, frame_shaper,
                                                  shape_command, VIBRATION_LIMIT, zv_shaper)
from delta_balance.planning.paper import SHAPED
from delta_balance.planning.pick_place import plan_arch
from delta_balance.planning.shaped_rows import shaped_line_plan
from delta_balance.planning.shaper_plots import plot_robustness, robustness
from delta_balance.planning.time_laws import TIME_LAWS
import numpy as np
import pytest

FORCE, LIFT, OBJECT = 1000.0, 0.025, 2.0
V = VIBRATION_LIMIT
# Undamped: duration in periods and the band of V <= 5 % in units of the design frequency.
# ZV: V = |cos(pi r / 2)|; ZVD: cos^2; EI: |(1 - V) / 2 + (1 + V) / 2 cos(pi r)|.
CLOSED_FORMS = {
    'zv': (0.5, 2.0 / math.pi * math.acos(V)),
    'zvd': (1.0, 2.0 / math.pi * math.acos(math.sqrt(V))),
    'ei': (1.0, math.acos((3.0 * V - 1.0) / (1.0 + V)) / math.pi),
}


@pytest.mark.parametrize('kind', sorted(CLOSED_FORMS))
def test_an_undamped_shaper_s_duration_and_band_are_the_closed_forms(kind):
    periods, low = CLOSED_FORMS[kind]
    shaper = DESIGNS[kind](20.0, 0.0)
    assert shaper.duration == pytest.approx(periods / 20.0, rel=1e-12)
    assert shaper.amplitudes.sum() == pytest.approx(1.0, rel=1e-12)
    band = np.array(shaper.insensitive_band(20.0, 0.0)) / 20.0
    assert band == pytest.approx([low, 2.0 - low], abs=1e-9)


def test_the_band_widths_in_words():
    """ZV +-3.2 %, ZVD +-14.4 %, EI +-20 %: 17.6 to 26.4 Hz about 22 Hz, as the issue says."""
    widths = {kind: 1.0 - low for kind, (_, low) in CLOSED_FORMS.items()}
    assert widths == pytest.approx({'zv': 0.0318, 'zvd': 0.1436, 'ei': 0.1997}, abs=1e-4)
    low, high = ei_shaper(22.0, 0.0).insensitive_band(22.0, 0.0)
    assert (low, high) == pytest.approx((17.6, 26.4), abs=0.05)


@pytest.mark.parametrize('kind', ['zv', 'zvd'])
def test_a_damped_zero_vibration_shaper_leaves_nothing_at_its_frequency(kind):
    shaper = DESIGNS[kind](20.0, 0.02)
    assert shaper.residual_ratio(20.0, 0.02) < 1e-12
    assert shaper.duration == pytest.approx(CLOSED_FORMS[kind][0] / (20.0 * math.sqrt(
        1.0 - 0.02 ** 2)), rel=1e-12)
    assert shaper.residual_ratio(20.0 * 1.2, 0.02) > 0.05  # and something off it


def test_a_damped_ei_keeps_its_band_and_limit():
    shaper = ei_shaper(20.0, 0.02)
    assert shaper.residual_ratio(20.0, 0.02) <= V
    grid = np.linspace(*shaper.insensitive_band(20.0, 0.02), 2001)
    assert shaper.residual_ratio(grid, 0.02).max() <= V * (1 + 2e-9)
    assert np.array(shaper.insensitive_band(20.0, 0.02)) / 20.0 == pytest.approx(
        [CLOSED_FORMS['ei'][1], 2.0 - CLOSED_FORMS['ei'][1]], abs=0.01)


def test_a_convolved_shaper_multiplies_the_ratios():
    first, second = zv_shaper(20.0, 0.02), ei_shaper(60.0, 0.02)
    both = first.convolve(second)
    frequencies = np.linspace(5.0, 80.0, 151)
    assert both.residual_ratio(frequencies, 0.02) == pytest.approx(
        first.residual_ratio(frequencies, 0.02) * second.residual_ratio(frequencies, 0.02),
        rel=1e-9, abs=1e-15)
    assert both.duration == pytest.approx(first.duration + second.duration)
    assert len(both.times) == 6 and np.all(np.diff(both.times) >= 0.0)


def test_the_default_frame_s_ei_covers_20_and_24_hz_with_one_shaper(robot):
    frame = robot.frame
    shaper = frame_shaper(frame, 'ei', frame.modes)
    centre, top = shaper.frequencies
    assert top == 60.0  # 60 Hz is too far: its own EI
    assert centre == pytest.approx((20.0 * 0.9 + 24.0 * 1.1) / 2.0)
    low, high = ei_shaper(centre, 0.02).insensitive_band(centre, 0.02)
    assert low <= 18.0 and high >= 26.4
    assert len(frame_shaper(frame, 'zv', frame.modes).times) == 8  # three ZVs convolved
    assert frame_shaper(frame, 'zvd', ()) is None
    with pytest.raises(PlanningError, match="unknown shaper 'pid'"):
        frame_shaper(frame, 'pid', frame.modes)


@pytest.mark.parametrize('kind', sorted(DESIGNS))
def test_a_shaped_command_leaves_the_shaper_s_ratio_of_the_residual(kind):
    """The exact response of a mode to the shaped command against the closed-form ratio."""
    shaper = DESIGNS[kind](20.0, 0.02)
    law, duration, rate = TIME_LAWS['quintic'], 0.2, 2000.0

    def evaluate(t):
        sigma, velocity, acceleration = law.evaluate(t / duration)
        return np.array([sigma, velocity / duration, acceleration / duration ** 2])

    t, s, velocity, acceleration = shape_command(shaper, evaluate, duration, rate)
    assert t[-1] == pytest.approx(duration + shaper.duration)
    assert (s[0], s[-1]) == pytest.approx((0.0, 1.0), abs=1e-15)
    assert velocity[[0, -1]].tolist() == acceleration[[0, -1]].tolist() == [0.0, 0.0]
    assert np.gradient(s, t) == pytest.approx(velocity, abs=2e-3)
    frequencies = np.linspace(12.0, 30.0, 37)
    omega, damping = 2 * math.pi * frequencies, np.full(len(frequencies), 0.02)
    plain = np.linspace(0.0, duration, 401)
    unshaped = residual_spectrum(plain, np.repeat(evaluate(plain)[2][:, None], 37, 1), omega,
                                 damping)
    shaped = residual_spectrum(t, np.repeat(acceleration[:, None], 37, 1), omega, damping)
    # to the first-order hold of the samples, (w h)^2 / 12 ~ 3e-4 of the unshaped residual
    expected = shaper.residual_ratio(frequencies, 0.02) * unshaped
    assert np.abs(shaped - expected).max() <= 1e-3 * unshaped.max()
    assert np.all(np.abs(shaped - expected) <= 1e-3 * unshaped)


def test_a_shaped_segment_peaks_at_the_budget_and_says_what_it_shaped(robot):
    start, goal = robot.home + [-0.1525, 0, LIFT], robot.home + [0.1525, 0, LIFT]
    plan = shaped_line_plan(robot, start, goal, 'ruckig', 'zv', FORCE, OBJECT)
    assert plan.peak_shaking_force == pytest.approx(FORCE, rel=1e-6)
    assert [mode.frequency for mode in plan.shaped_modes] == [20.0]  # the move is along x
    assert plan.shaper.frequencies == (20.0,)
    assert plan.platform_positions[[0, -1]] == pytest.approx(np.array([start, goal]), abs=1e-12)
    assert plan.max_platform_path_deviation < 1e-12
    lift = shaped_line_plan(robot, start - [0, 0, LIFT], start, 'ruckig', 'zv', FORCE, OBJECT)
    assert lift.shaped_modes == () and lift.shaper is None  # a 25 mm lift excites none


def test_the_shaped_blended_arch_keeps_its_path(robot):
    ends = robot.home - [0.1525, 0, 0], robot.home + [0.1525, 0, 0]
    arch = make_arch(robot, *ends, LIFT)
    (plan,) = plan_arch(robot, arch, OBJECT, FORCE, 'blended_ei').plans
    (blended,) = plan_arch(robot, arch, OBJECT, FORCE, 'blended').plans
    path = CornerPath(arch.corners, 0.005)
    s = np.linspace(0.0, path.length, 20001)
    on_path = distance_to_polyline(plan.platform_positions, path(s))
    assert on_path.max() < 1e-6
    assert distance_to_polyline(plan.platform_positions, arch.corners).max() <= 0.005 + 1e-9
    assert plan.peak_shaking_force <= FORCE * (1 + 1e-6)
    assert [mode.frequency for mode in plan.shaped_modes] == [20.0]
    assert plan.duration > blended.duration


@pytest.fixture(scope='module')
def robustness_curve(robot):
    return robustness(robot, errors=np.linspace(-0.3, 0.3, 25))


def test_the_robustness_figure_s_numbers(robustness_curve, robot):
    curve = robustness_curve
    errors, residuals, mode = curve['errors'], curve['residuals'], curve['mode']
    unshaped = residuals['ruckig']
    for kind in ('ei', 'zv'):
        plan = curve['plans'][f'ruckig_{kind}']
        assert plan.shaper.frequencies == frame_shaper(robot.frame, kind,
                                                       robot.frame.modes[:2]).frequencies
        assert plan.duration == pytest.approx(0.1264 + plan.shaper.duration, abs=1e-12)
        # the shaper's closed-form ratio, to the CoM's remainder (the CoM is not linear in the
        # platform, so the force is not exactly the unshaped force convolved)
        expected = plan.shaper.residual_ratio(mode.frequency * (1 + errors), mode.damping) \
            * unshaped
        assert np.abs(residuals[f'ruckig_{kind}'] - expected).max() <= 0.04 * unshaped.max()
        assert residuals[f'ruckig_{kind}'].max() <= curve['tolerance'] * 1.2
    zero = np.argmin(np.abs(errors))
    assert residuals['ruckig_zv'][zero] <= 0.03 * unshaped[zero]  # ZV's V = 0 there
    within = np.abs(errors) <= curve['uncertainty'] + 1e-12
    assert residuals[SHAPED][within].max() <= curve['tolerance'] * 1.01  # its LP's band
    assert residuals[SHAPED][~within].max() > 2 * curve['tolerance']  # and only there


def test_the_robustness_figure_is_drawn(robustness_curve, tmp_path):
    plot_robustness(robustness_curve, tmp_path / 'robustness.png')
    assert (tmp_path / 'robustness.png').stat().st_size > 10_000


def test_a_command_onto_a_belt_rides_on_shaped_late_by_the_shapers_mean_delay():
    """
    Closed form: a copy goes on at the command's end velocity, so the shaped ride lags.

    Shaped, x(t) = v t on [0, T] (two axes, one still) is sum A_i v (t - t_i) = v (t - delay)
    once every copy has started, delay = sum A_i t_i, and its velocity v throughout.
    """
    shaper = ei_shaper(20.0, 0.02)
    velocity, duration = np.array([0.0, 0.3, 0.0]), 0.1

    def evaluate(t):
        return np.array([np.outer(t, velocity), np.tile(velocity, (len(t), 1)),
                         np.zeros((len(t), 3))])

    t, positions, velocities, accelerations = shape_command(shaper, evaluate, duration, 1000.0)
    delay = shaper.times @ shaper.amplitudes
    started = t >= shaper.duration
    assert positions[started] == pytest.approx(np.outer(t[started] - delay, velocity),
                                               abs=1e-15)
    assert velocities == pytest.approx(np.tile(velocity, (len(t), 1)), abs=1e-15)
    assert not accelerations.any()
    assert positions[0] == pytest.approx(-velocity * delay, abs=1e-15)  # it left early
