"""
The residual vibration a move leaves on the frame, against the frequency of one mode.

One mode along x, with the damping and modal mass of the robot's first frame mode, swept in
frequency under the paper's move: the figure behind the README's frame section.
"""

import math

from delta_balance.model.description import RobotDescriptionError
from delta_balance.model.frame_response import residual_spectrum
from delta_balance.planning.paper import BALANCED, BASELINE, PAPER_MOVE
from delta_balance.planning.planner import plan_move
import numpy as np

SWEEP_DIRECTION = np.array([1.0, 0.0, 0.0])
SWEEP_FREQUENCIES = np.linspace(8.0, 60.0, 521)  # Hz


def residual_sweep(robot, frequencies=SWEEP_FREQUENCIES, payload=0.0,
                   profiles=(BALANCED, BASELINE), move=PAPER_MOVE):
    """
    Residual amplitude (F,) m of one x mode at each frequency (F,) Hz, per profile.

    The mode has the damping ratio and modal mass of ``robot.frame.modes[0]``.
    """
    if robot.frame is None:
        raise RobotDescriptionError(f'{robot.name} ({robot.source}) has no frame section')
    mode = robot.frame.modes[0]
    omega = 2.0 * math.pi * np.asarray(frequencies, dtype=float)
    damping = np.full_like(omega, mode.damping)
    sweep = {}
    for profile in profiles:
        plan = plan_move(robot, move.start, move.goal, move.duration, payload=payload,
                         profile=profile)
        load = plan.shaking_force @ SWEEP_DIRECTION / mode.modal_mass
        sweep[profile] = residual_spectrum(
            plan.t, np.repeat(load[:, None], len(omega), axis=1), omega, damping)
    return sweep


def plot_residual_sweep(robot, path, frequencies=SWEEP_FREQUENCIES):
    """Write the figure of the residual of each profile against the x mode's frequency."""
    from matplotlib.figure import Figure  # matplotlib is slow to import; only when plotting

    sweep = residual_sweep(robot, frequencies)
    frame, mode = robot.frame, robot.frame.modes[0]
    figure = Figure(figsize=(7.0, 4.2), layout='constrained')
    axis = figure.subplots()
    for profile, residual in sweep.items():
        axis.semilogy(frequencies, 1e3 * residual, label=profile)
    axis.axhline(1e3 * frame.residual_tolerance, color='k', linestyle='--', linewidth=0.8,
                 label=f'residual tolerance {1e3 * frame.residual_tolerance:g} mm')
    for other in frame.modes:
        axis.axvspan(other.frequency * (1.0 - frame.frequency_uncertainty),
                     other.frequency * (1.0 + frame.frequency_uncertainty), color='0.8',
                     alpha=0.5, zorder=0)
        axis.axvline(other.frequency, color='0.5', linestyle=':', linewidth=0.8)
        axis.annotate(f'frame mode {other.frequency:g} Hz', (other.frequency, 1.0),
                      xycoords=('data', 'axes fraction'), xytext=(-2, -4),
                      textcoords='offset points', rotation=90, ha='right', va='top',
                      fontsize='x-small', color='0.3')
    axis.set_xlim(frequencies[0], frequencies[-1])
    axis.set_xlabel("frequency of the mode, Hz (grey: the robot's frame modes, "
                    f'f (1 $\\pm$ {frame.frequency_uncertainty:g}))')
    axis.set_ylabel('residual amplitude, mm')
    axis.set_title(f"paper's move, {PAPER_MOVE.duration:g} s, empty; one mode along x, "
                   f'$\\zeta$ = {mode.damping:g}, modal mass {mode.modal_mass:g} kg',
                   fontsize='medium')
    axis.grid(True, which='both', alpha=0.3)
    axis.legend(fontsize='small', loc='upper center', bbox_to_anchor=(0.6, 1.0))
    figure.savefig(path, dpi=120)
