"""
Figures of the frame: a move's residual against a mode's frequency; measured displacements.

The sweep: one mode along x, with the damping and modal mass of the robot's first frame
mode, swept in frequency under the paper's move (doc/frame-and-shaping.md).
"""

import math

from delta_balance.model.description import RobotDescriptionError
from delta_balance.model.frame_response import modal_response, residual_spectrum
from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import BALANCED, BASELINE, PAPER_MOVE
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


FREE_VIBRATION = 1.0  # s of free vibration drawn after each move


def plot_frame_displacements(measured, frame, folder, names=None):
    """
    Write one figure per payload of each mode's displacement against time; return the paths.

    The displacement is the frame's response to each measured move's tared shaking force,
    then its free vibration for FREE_VIBRATION s; one panel per mode, every move overlaid,
    the settle tolerance dashed.  ``names`` as in commands.analyze.plot_moves.
    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot

    names = names or {}
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for payload in sorted({metrics.move.payload for metrics in measured}):
        figure, axes = pyplot.subplots(len(frame.modes), 1, sharex=True, squeeze=False,
                                       figsize=(7.0, 2.2 * len(frame.modes) + 0.8))
        for metrics in measured:
            move = metrics.move
            if move.payload != payload or metrics.samples < 2:
                continue
            step = float(np.median(np.diff(metrics.time)))
            tail = metrics.time[-1] + step * np.arange(1, round(FREE_VIBRATION / step))
            t = np.concatenate([metrics.time, tail])
            response = modal_response(frame, t, np.vstack([metrics.force,
                                                           np.zeros((len(tail), 3))]))
            name = names.get(move.trajectory_id, f'move {move.trajectory_id}')
            for axis, displacement in zip(axes[:, 0], response.displacements.T):
                axis.plot(t, 1e6 * displacement, linewidth=1.0, label=f'{move.profile} ({name})')
        for axis, mode in zip(axes[:, 0], frame.modes):
            for sign in (1.0, -1.0):
                axis.axhline(sign * 1e6 * frame.settle_tolerance, color='0.5', linestyle='--',
                             linewidth=0.8)
            axis.set_ylabel(f'{mode.frequency:g} Hz along {np.round(mode.direction, 2).tolist()}'
                            '\ndisplacement (um)', fontsize='small')
            axis.grid(True, alpha=0.3)
        axes[0, 0].set_title(f'Frame displacement, payload {payload:g} kg '
                             '(dashed: settle tolerance)')
        axes[0, 0].legend(fontsize='x-small')
        axes[-1, 0].set_xlabel('time from the start of the move (s)')
        figure.tight_layout()
        path = folder / f'frame_payload_{payload:g}kg.png'
        figure.savefig(path, dpi=120)
        pyplot.close(figure)
        paths.append(path)
    return paths
