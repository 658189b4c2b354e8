"""Rest-to-rest time laws: boundary conditions, derivatives, peaks, and adding a law."""

from delta_balance import load_robot, plan_move
from delta_balance.planning.time_laws import TIME_LAWS
import numpy as np
import pytest

TAU = np.linspace(0.0, 1.0, 200001)


@pytest.mark.parametrize('law', TIME_LAWS.values(), ids=TIME_LAWS.keys())
def test_law_goes_from_rest_to_rest(law):
    sigma, rate, _ = law.evaluate(np.array([0.0, 1.0]))
    assert sigma == pytest.approx([0.0, 1.0], abs=1e-15)
    assert rate == pytest.approx([0.0, 0.0], abs=1e-15)


@pytest.mark.parametrize('law', TIME_LAWS.values(), ids=TIME_LAWS.keys())
def test_derivatives_and_peak_acceleration(law):
    sigma, rate, accel = law.evaluate(TAU)
    step = TAU[1] - TAU[0]
    interior = (np.abs(TAU - 0.5) > 1e-3) & (TAU > 0) & (TAU < 1)  # off the bang-bang step
    assert np.abs(np.gradient(sigma, step) - rate)[interior].max() < 1e-6
    assert np.abs(np.gradient(rate, step) - accel)[interior].max() < 1e-4
    assert np.abs(accel).max() == pytest.approx(law.peak_acceleration, rel=1e-6)


def test_bangbang_has_the_smallest_peak_and_the_papers_ratio():
    ratio = 1 - TIME_LAWS['bangbang'].peak_acceleration / TIME_LAWS['quintic'].peak_acceleration
    assert ratio == pytest.approx(0.307, abs=5e-4)


class Cycloidal:
    """sigma = tau - sin(2 pi tau) / (2 pi): a law the planner has never heard of."""

    name = 'cycloidal'
    peak_acceleration = 2 * np.pi

    def evaluate(self, tau):
        tau = np.asarray(tau, dtype=float)
        return (tau - np.sin(2 * np.pi * tau) / (2 * np.pi), 1 - np.cos(2 * np.pi * tau),
                2 * np.pi * np.sin(2 * np.pi * tau))


def test_a_new_law_joins_every_profile_without_touching_the_planner(monkeypatch):
    monkeypatch.setitem(TIME_LAWS, 'cycloidal', Cycloidal())
    plan = plan_move(load_robot(), (0, 0, -1), (0.3, 0.2, -0.9), 0.2, profile='platform_cycloidal')
    peak = np.linalg.norm(plan.platform_accelerations, axis=1).max()
    expected = 2 * np.pi * np.linalg.norm([0.3, 0.2, 0.1]) / 0.2 ** 2
    assert peak == pytest.approx(expected, rel=1e-3)
