"""
The paper's cases measured in the simulator against the point-mass model, and their plot.

Each case plans the paper's move with one profile for one payload, runs it on the simulated
robot carrying a payload (the planned one, or another to see what planning with the wrong
payload costs) and sets the measured shaking wrench beside the model's prediction for the
motion that was actually executed (the planned joint motion with the carried masses).  With
a compliant frame, each case is also run with the robot hanging from the frame's modes.
"""

from dataclasses import dataclass

from delta_balance.model.dynamics import (force_lower_bound, LinkMotion, peak_magnitude,
                                          point_mass_dynamics, PointMassDynamics)
from delta_balance.model.frame import Frame
from delta_balance.model.frame_response import frame_figures, settling_time
from delta_balance.model.kinematics import leg_geometry
from delta_balance.model.mass_model import PointMasses
from delta_balance.planning.move import plan_move
from delta_balance.planning.paper import (BALANCED, BASELINE, PAPER_MOVE, PAPER_PAYLOADS,
                                          reduction, SHAPED)
from delta_balance.planning.planner import Plan
from delta_balance.planning.shaped_rows import shaped_move
from delta_balance.sim.run import SimResult, simulate
import numpy as np

WRONG_PLANNED_PAYLOAD = 0.0  # kg the balanced profile is planned for in the wrong-payload case
SHAPERS = ('zvd', 'ei')  # the shapers of the quintic's cases on a compliant frame


@dataclass(frozen=True)
class SimCase:
    """
    One simulated move: the plan, the model's prediction and the measurement.

    ``model`` is the point-mass dynamics of the planned motion with the carried masses,
    ``moving_mass`` their total M; ``compliant`` the same move on a compliant frame, or None.
    """

    profile: str
    payload: float
    planned_payload: float
    moving_mass: float
    plan: Plan
    model: PointMassDynamics
    result: SimResult
    compliant: SimResult = None
    frame: Frame = None

    @property
    def force_lower_bound(self):
        """4 M |dS| / T^2 of the carried masses: no rest-to-rest law shakes less."""
        return force_lower_bound(self.moving_mass, self.model.com_positions, self.plan.duration)

    def figures(self):
        """Return the case's scalar figures, JSON-ready (forces N, moments N m, angles rad, m)."""
        result, model = self.result, self.model
        model_force = _on_times(self.plan.t, model.shaking_force, result.t)
        model_peak_force = peak_magnitude(model.shaking_force)
        figures = {
            'profile': self.profile,
            'payload': self.payload,
            'planned_payload': self.planned_payload,
            'duration': self.plan.duration,
            'rate': result.rate,
            'model_peak_force': model_peak_force,
            'sim_peak_force': result.peak_shaking_force,
            'model_peak_moment': peak_magnitude(model.shaking_moment),
            'sim_peak_moment': result.peak_shaking_moment,
            'force_lower_bound': self.force_lower_bound,
            'sim_static_force': float(np.linalg.norm(result.static_force)),
            'weight': result.weight,
            'newton_force_error': float(np.abs(result.shaking_force - result.newton_force)
                                        .max() / result.peak_shaking_force),
            'newton_euler_moment_error': float(
                np.abs(result.shaking_moment - result.newton_euler_moment).max()
                / result.peak_shaking_moment),
            'model_force_error': float(np.abs(result.shaking_force - model_force).max()
                                       / model_peak_force),
            'max_joint_tracking_error': result.max_tracking_error,
            'max_loop_gap': result.max_loop_gap,
            'max_orientation_drift': result.max_orientation_drift,
            'saturated_steps': result.saturated_steps,
            'peak_joint_torque': np.abs(result.joint_torques).max(axis=0).tolist(),
        }
        if self.frame is not None:
            figures.update(self._frame_figures())
        return figures

    def _frame_figures(self):
        """
        Give the frame's residual predicted from the plan, from the pinned wrench, measured.

        The pinned wrench is taken over the move only (the frame is still before it, and the
        shaking force is zero after it).  Worst over modes, and per mode; m and s.
        """
        in_move = self.result.t <= self.plan.duration + 0.5 / self.result.rate
        predicted = frame_figures(self.frame, self.plan.t, self.plan.shaking_force)
        pinned = frame_figures(self.frame, self.result.t[in_move],
                               self.result.shaking_force[in_move])
        figures = {
            'model_frame_residual_amplitude': predicted['frame_residual_amplitude'],
            'model_frame_worst_residual_amplitude': predicted['frame_worst_residual_amplitude'],
            'model_frame_settling_time': predicted['frame_settling_time'],
            'model_frame_mode_residuals': [mode['residual_amplitude']
                                           for mode in predicted['frame']],
            'model_frame_mode_worst_residuals': [mode['worst_residual_amplitude']
                                                 for mode in predicted['frame']],
            'model_frame_mode_settling_times': [mode['settling_time']
                                                for mode in predicted['frame']],
            'wrench_frame_residual_amplitude': pinned['frame_residual_amplitude'],
            'wrench_frame_mode_residuals': [mode['residual_amplitude']
                                            for mode in pinned['frame']],
        }
        if self.compliant is not None:
            motion = self.compliant.frame
            modes = self.frame.modes
            figures.update(
                sim_frame_residual_amplitude=motion.residual_amplitude,
                sim_frame_mode_residuals=np.asarray(motion.residual_amplitudes).tolist(),
                sim_frame_mode_settling_times=[
                    float(settling_time(amplitude, mode.omega, mode.damping,
                                        self.frame.settle_tolerance))
                    for amplitude, mode in zip(motion.residual_amplitudes, modes)],
                sim_platform_residual=motion.platform_residual,
                sim_frame_peak_force=self.compliant.peak_shaking_force)
        return figures


def simulate_paper_cases(robot, payloads=PAPER_PAYLOADS, rate=1000.0, move=PAPER_MOVE,
                         frame=None):
    """
    Simulate the paper's cases at ``rate``; plans are sampled at the same rate.

    Every profile for every payload, then the balanced profile planned for 0 kg while
    carrying each non-zero payload; each also on the compliant ``frame`` if one is given,
    and then the quintic of the same duration convolved with each of SHAPERS, designed
    from the robot's frame (planning/shaped_rows.shaped_move).
    """
    runs = [(profile, payload, payload) for payload in payloads
            for profile in (BALANCED, BASELINE, SHAPED)]
    runs += [(BALANCED, WRONG_PLANNED_PAYLOAD, payload) for payload in payloads
             if payload != WRONG_PLANNED_PAYLOAD]
    plans = [(plan_move(robot, move.start, move.goal, move.duration, payload=planned,
                        profile=profile, rate=rate), payload)
             for profile, planned, payload in runs]
    if frame is not None:
        plans += [(shaped_move(robot, move.start, move.goal, move.duration, 'quintic', kind,
                               payload, rate), payload)
                  for payload in payloads for kind in SHAPERS]
    return [simulate_case(robot, plan, payload, rate, frame) for plan, payload in plans]


def simulate_case(robot, plan, payload, rate=1000.0, frame=None):
    """Simulate ``plan`` carrying ``payload`` and predict the same motion with the model."""
    masses = PointMasses.of(robot, payload)
    motion = LinkMotion(plan.platform_positions, plan.platform_velocities,
                        plan.platform_accelerations, plan.joint_positions,
                        plan.joint_velocities, plan.joint_accelerations)
    model = point_mass_dynamics(robot, masses, motion,
                                leg_geometry(robot, plan.platform_positions,
                                             plan.joint_positions))
    return SimCase(profile=plan.profile, payload=float(payload),
                   planned_payload=plan.payload, moving_mass=masses.total, plan=plan, model=model,
                   result=simulate(robot, plan, payload=payload, rate=rate),
                   compliant=None if frame is None else simulate(robot, plan, payload=payload,
                                                                 rate=rate, frame=frame),
                   frame=robot.frame)


def case_table(cases):
    """
    Return every case's figures, with the reductions and degradations between cases.

    A balanced case gets its reductions against the baseline carrying the same payload; a
    case planned for the wrong payload gets the rise of its peaks over the same profile
    planned right.  Both are None where they do not apply.
    """
    rows = [case.figures() for case in cases]
    baselines = {row['payload']: row for row in rows if row['profile'] == BASELINE}
    planned_right = {(row['profile'], row['payload']): row for row in rows
                     if row['planned_payload'] == row['payload']}
    for row in rows:
        baseline = baselines.get(row['payload']) if row['profile'] != BASELINE else None
        right = planned_right.get((row['profile'], row['payload'])) \
            if row['planned_payload'] != row['payload'] else None
        for source in ('model', 'sim'):
            for quantity in ('force', 'moment'):
                key = f'{source}_peak_{quantity}'
                row[f'{source}_{quantity}_reduction'] = None if baseline is None else \
                    reduction(row[key], baseline[key])
                row[f'{source}_{quantity}_degradation'] = None if right is None else \
                    row[key] / right[key] - 1.0
    return rows


def plot_shaking(cases, path):
    """
    Write the figure of |shaking force| and |shaking moment| against time to ``path``.

    One column per payload, every profile overlaid: measured solid, model dashed (dotted
    and dash-dotted for a case planned for the wrong payload), as in the paper's Figs. 5
    to 7.
    """
    from matplotlib.figure import Figure  # matplotlib is slow to import; only when plotting

    payloads = sorted({case.payload for case in cases})
    figure = Figure(figsize=(6.0 * len(payloads), 7.0), layout='constrained')
    axes = figure.subplots(2, len(payloads), squeeze=False, sharex=True)
    colours = {}
    for case in cases:
        column = payloads.index(case.payload)
        planned_right = case.planned_payload == case.payload
        label = case.profile if planned_right else \
            f'{case.profile} planned for {case.planned_payload:g} kg'
        colour = colours.setdefault(label, f'C{len(colours)}')
        measured, predicted = ('-', '--') if planned_right else (':', '-.')
        for row, name, unit in ((0, 'force', 'N'), (1, 'moment', 'N m')):
            axis = axes[row, column]
            axis.plot(1e3 * case.result.t,
                      np.linalg.norm(getattr(case.result, f'shaking_{name}'), axis=1),
                      color=colour, linestyle=measured, label=f'{label}, simulated')
            axis.plot(1e3 * case.plan.t,
                      np.linalg.norm(getattr(case.model, f'shaking_{name}'), axis=1),
                      color=colour, linestyle=predicted, linewidth=1.0,
                      label=f'{label}, model')
            axis.set_ylabel(f'|shaking {name}|, {unit}')
            axis.grid(True, alpha=0.3)
            axis.set_title(f'payload {case.payload:g} kg')
    for axis in axes[-1]:
        axis.set_xlabel('time, ms')
    legend = {label: handle for axis in axes.ravel()
              for handle, label in zip(*axis.get_legend_handles_labels())}
    figure.legend(legend.values(), legend.keys(), loc='outside lower center', ncols=2,
                  fontsize='small')
    figure.savefig(path, dpi=120)


def _on_times(times, values, new_times):
    """Interpolate ``values`` (N, 3) from ``times`` to ``new_times``; zero (at rest) after."""
    return np.stack([np.interp(new_times, times, column, right=0.0) for column in values.T],
                    axis=1)
