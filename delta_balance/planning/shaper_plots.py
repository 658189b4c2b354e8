"""
The shapers' robustness figure: the 20 Hz mode's residual against its frequency error.

It is shown in doc/frame-and-shaping.md.

On the paper's move: com_shaped (its LP holds the tolerance over f (1 +- u)), and Ruckig
(jerk unbounded, timed to the move's duration) convolved with the EI and with the ZV shaper
designed from the frame for the modes it excites; the unshaped Ruckig for scale.  Each
plan's force is fixed; only the mode's true frequency moves, and its residual comes from the
exact response (model/frame_response.residual_spectrum).
"""

from delta_balance.model.frame_response import residual_spectrum
from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import PAPER_MOVE, SHAPED
from delta_balance.planning.shaped_rows import line_plan, shaped_move
import numpy as np

ERRORS = np.linspace(-0.3, 0.3, 121)  # relative errors of the mode's frequency
SHAPED_RUCKIG = ('ei', 'zv')


def mode_residuals(plan, mode, errors):
    """Residual (m) that ``plan``'s force leaves on ``mode`` at frequency f (1 + errors)."""
    load = np.repeat((plan.shaking_force @ mode.direction / mode.modal_mass)[:, None],
                     len(errors), axis=1)
    return residual_spectrum(plan.t, load, mode.omega * (1.0 + np.asarray(errors)),
                             np.full(len(errors), mode.damping))


def robustness(robot, payload=0.0, move=PAPER_MOVE, errors=ERRORS, rate=1000.0):
    """
    Residual on ``robot``'s first frame mode against its frequency error, per plan.

    Returns {'errors', 'mode' (FrameMode), 'tolerance' (m), 'uncertainty', 'plans' (name ->
    Plan) and 'residuals' (name -> (E,) m)} for com_shaped, ruckig and each shaped Ruckig.
    """
    frame = robot.frame
    plans = {SHAPED: plan_move(robot, move.start, move.goal, move.duration, payload=payload,
                               profile=SHAPED, rate=rate),
             'ruckig': line_plan(robot, move.start, move.goal, move.duration, 'ruckig',
                                 payload, rate)}
    for kind in SHAPED_RUCKIG:
        plans[f'ruckig_{kind}'] = shaped_move(robot, move.start, move.goal, move.duration,
                                              'ruckig', kind, payload, rate)
    mode = frame.modes[0]
    return {'errors': np.asarray(errors), 'mode': mode, 'tolerance': frame.residual_tolerance,
            'uncertainty': frame.frequency_uncertainty, 'plans': plans,
            'residuals': {name: mode_residuals(plan, mode, errors)
                          for name, plan in plans.items()}}


def plot_robustness(curve, path):
    """Write the figure of a :func:`robustness` curve to ``path`` (PNG)."""
    from matplotlib.figure import Figure  # matplotlib is slow to import; only when plotting

    figure = Figure(figsize=(7.5, 4.8), layout='constrained')
    axis = figure.subplots()
    errors, mode = 100.0 * curve['errors'], curve['mode']
    styles = {SHAPED: ('C0', '-'), 'ruckig_ei': ('C1', '-'), 'ruckig_zv': ('C2', '-'),
              'ruckig': ('0.5', ':')}
    for name, residual in curve['residuals'].items():
        plan = curve['plans'][name]
        colour, line = styles[name]
        axis.plot(errors, 1e6 * residual, color=colour, linestyle=line,
                  label=f'{name if name != "ruckig" else "ruckig, unshaped"}: '
                        f'{plan.duration:.4f} s, {plan.peak_shaking_force:.0f} N')
        shaper = getattr(plan, 'shaper', None)
        if shaper is not None:  # where the shaper keeps V <= 5 % on this mode
            low, high = shaper.insensitive_band(mode.frequency, mode.damping)
            for edge in (low, high):
                axis.axvline(100.0 * (edge / mode.frequency - 1.0), color=colour,
                             linestyle='--', linewidth=0.8)
    axis.axhline(1e6 * curve['tolerance'], color='k', linewidth=0.8,
                 label=f'residual_tolerance {1e6 * curve["tolerance"]:g} um')
    band = 100.0 * curve['uncertainty']
    axis.axvspan(-band, band, color='0.9', label=f'planned band +-{band:g} %')
    axis.set_xlim(errors[0], errors[-1])
    axis.set_yscale('log')
    axis.set_xlabel(f'error of the frequency of the {mode.frequency:g} Hz mode, %  '
                    '(dashed: where a shaper keeps V <= 5 %)')
    axis.set_ylabel('residual amplitude, um')
    axis.grid(True, which='both', alpha=0.3)
    axis.legend(fontsize='small', loc='lower right')
    figure.savefig(path, dpi=120)
