"""
The shaped law's trade-off: peak shaking force against the residual tolerance.

It is shown in doc/frame-and-shaping.md.

On the paper's move and the issue's example frame (three modes, +-10 % bands), with the
platform quintic's and the CoM bang-bang's own points (their peak and their worst residual).
"""

from dataclasses import dataclass

from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import PAPER_MOVE, PAPER_PAYLOADS
from delta_balance.planning.shaped import band_residuals, shaped_law
import numpy as np

TOLERANCES = np.geomspace(10e-6, 500e-6, 13)
"""m: the residual tolerances of the trade-off curve."""


@dataclass(frozen=True)
class ExampleMode:
    """A frame mode with the attributes of model/frame.FrameMode (direction unit, Hz, kg)."""

    direction: tuple
    frequency: float
    damping: float
    modal_mass: float


# The example frame of issue 11: three modes, bands of +-10 %, residual tolerance 50 um.
EXAMPLE_MODES = (ExampleMode((1.0, 0.0, 0.0), 20.0, 0.02, 400.0),
                 ExampleMode((0.0, 1.0, 0.0), 24.0, 0.02, 400.0),
                 ExampleMode((0.0, 0.0, 1.0), 60.0, 0.02, 400.0))
EXAMPLE_UNCERTAINTY = 0.10
EXAMPLE_TOLERANCE = 5e-5  # m


def tradeoff(robot, payload=0.0, move=PAPER_MOVE, modes=EXAMPLE_MODES,
             uncertainty=EXAMPLE_UNCERTAINTY, tolerances=TOLERANCES, rate=1000.0):
    """
    Peak shaking force (N) of the shaped law at each tolerance (m), and the reference points.

    Returns {'payload', 'tolerance' (T,), 'peak_force' (T,), 'quintic' and 'bangbang':
    (worst residual over every band in m, peak shaking force in N)}, the references from
    their plans' sampled CoM accelerations.
    """
    plans = {name: plan_move(robot, move.start, move.goal, move.duration, payload=payload,
                             profile=profile, rate=rate)
             for name, profile in (('bangbang', 'com_bangbang'),
                                   ('quintic', 'platform_quintic'))}
    com = plans['bangbang'].com_positions
    mass, displacement = plans['bangbang'].moving_mass, com[-1] - com[0]
    force_per_peak = mass * np.linalg.norm(displacement) / move.duration ** 2
    peaks = [shaped_law(move.duration, rate, mass, displacement, modes, uncertainty,
                        tolerance).peak_acceleration for tolerance in tolerances]
    curve = {'payload': payload, 'tolerance': np.asarray(tolerances),
             'peak_force': force_per_peak * np.array(peaks)}
    for name, plan in plans.items():
        worst = band_residuals(plan.t, -plan.moving_mass * plan.com_accelerations, modes,
                               uncertainty).max()
        curve[name] = (float(worst), plan.peak_shaking_force)
    return curve


def plot_tradeoff(curves, path):
    """Write the trade-off figure of :func:`tradeoff` curves (one per payload) to ``path``."""
    from matplotlib.figure import Figure  # matplotlib is slow to import; only when plotting

    figure = Figure(figsize=(7.0, 4.5), layout='constrained')
    axis = figure.subplots()
    for index, curve in enumerate(curves):
        colour = f'C{index}'
        axis.plot(1e6 * curve['tolerance'], curve['peak_force'], 'o-', color=colour,
                  label=f'com_shaped, {curve["payload"]:g} kg')
        for name, marker in (('quintic', 's'), ('bangbang', '^')):
            residual, force = curve[name]
            axis.plot(1e6 * residual, force, marker, color=colour, markersize=9,
                      markerfacecolor='none',
                      label=f'{"platform_quintic" if name == "quintic" else "com_bangbang"}, '
                            f'{curve["payload"]:g} kg')
    axis.set_xscale('log')
    axis.set_xlabel('residual vibration: tolerance (shaped) or worst over the bands, um')
    axis.set_ylabel('peak shaking force, N')
    axis.grid(True, which='both', alpha=0.3)
    axis.legend(fontsize='small')
    figure.savefig(path, dpi=120)


def paper_tradeoff(robot, path, payloads=PAPER_PAYLOADS):
    """Compute the trade-off on the paper's move for each payload and write its figure."""
    curves = [tradeoff(robot, payload) for payload in payloads]
    plot_tradeoff(curves, path)
    return curves
