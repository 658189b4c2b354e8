"""
The shaking wrench measured on the base, cut into moves: tare, peaks and RMS (no ROS).

The same code runs live in ``monitor_node`` and offline in ``delta-balance analyze``, fed the
same samples in the same order, so that the metrics a monitor published and those
recomputed from its bag agree.

What the force plate reads is the robot's weight plus the shaking wrench (dynamics.py):

    F = W g + F_sh,        M_O = (M S + m_A sum A_i) x g + M_sh .

The weight's force does not depend on the configuration; its moment about O does (by
M dS x g as the CoM moves).  So the shaking wrench is the measured one minus the static
wrench of the current configuration, ``dynamics.static_wrench(robot, masses,
centre_of_mass(forward_kinematics(q)))``, minus a constant tare: what that model misses at
rest (a frame mount, a mass the description lacks), measured before each move.
"""

from dataclasses import dataclass
import math
from typing import Optional

from delta_balance.analysis.records import ExecutedMove, finite_or_none
from delta_balance.analysis.segmenter import segment_moves
from delta_balance.model.dynamics import peak_magnitude, static_wrench
from delta_balance.model.frame import Frame
from delta_balance.model.frame_response import frame_figures
from delta_balance.model.kinematics import forward_kinematics
from delta_balance.model.mass_model import centre_of_mass, PointMasses
from delta_balance.protocol import Key
import numpy as np

TARE_WINDOW = 0.1  # s of rest before a move whose mean wrench is the tare


@dataclass(frozen=True)
class Tare:
    """Mean measured minus modelled static wrench at rest, and how many samples gave it."""

    force: np.ndarray
    moment: np.ndarray
    samples: int


@dataclass(frozen=True)
class MoveMetrics:
    """
    The tared shaking wrench of one move and its figures (N, N m, s).

    ``time`` is each sample's stamp from the move's start; ``force`` and ``moment`` the
    shaking wrench at those samples, (N, 3).  With the robot's ``frame``, the figures hold
    the frame's response to that force too.
    """

    move: ExecutedMove
    tare: Tare
    time: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    frame: Optional[Frame] = None

    @property
    def samples(self):
        return len(self.time)

    @property
    def duration(self):
        return self.move.end - self.move.start

    @property
    def peak_force(self):
        return _peak(self.force)

    @property
    def rms_force(self):
        return _rms(self.force)

    @property
    def peak_moment(self):
        return _peak(self.moment)

    @property
    def rms_moment(self):
        return _rms(self.moment)

    def figures(self):
        """
        Return the move's figures by name: the keys of monitor/metrics and of analyze.

        A figure that has no value is None, never NaN: the peaks and RMS of a move without
        wrench samples (a sim that died before its first sample of the move arrived), the
        predictions of a move without a planner status.
        """
        move = self.move
        figures = {Key.TRAJECTORY_ID: move.trajectory_id, Key.PROFILE: move.profile,
                   Key.PAYLOAD: move.payload, Key.DURATION: self.duration,
                   Key.PEAK_FORCE: self.peak_force, Key.RMS_FORCE: self.rms_force,
                   Key.PEAK_MOMENT: self.peak_moment, Key.RMS_MOMENT: self.rms_moment,
                   Key.PREDICTED_PEAK_FORCE: move.predicted_peak_force,
                   Key.PREDICTED_PEAK_MOMENT: move.predicted_peak_moment,
                   Key.SAMPLES: self.samples, Key.INTERRUPTED: move.interrupted}
        if not math.isnan(move.pick_position_error):
            figures.update({Key.PICK_POSITION_ERROR: move.pick_position_error,
                            Key.PICK_VELOCITY_ERROR: move.pick_velocity_error,
                            Key.MISSED: move.missed})
        if self.frame is not None:
            figures.update(frame_keys(self.frame, self.time, self.force, move.pick_time))
        return {key: finite_or_none(value) for key, value in figures.items()}


def frame_keys(frame, t, force, pick_time=math.nan):
    """
    Return the frame's figures under ``force`` (N, 3) at ``t`` as status keys.

    With a ``pick_time`` (s, on the scale of ``t``), the move meets a belt's object then:
    the frame's residual amplitude at that instant, under the force until then, too.
    """
    keys = {}
    if not math.isnan(pick_time):
        keys[Key.FRAME_RESIDUAL_AT_PICK] = frame_residual_at(frame, t, force, pick_time)
    if len(t) < 2:
        return dict.fromkeys((Key.FRAME_RESIDUAL_AMPLITUDE, Key.FRAME_WORST_RESIDUAL_AMPLITUDE,
                              Key.FRAME_SETTLING_TIME, Key.FRAME_MODE_RESIDUALS)) | keys
    figures = frame_figures(frame, t, force)
    return {Key.FRAME_RESIDUAL_AMPLITUDE: figures['frame_residual_amplitude'],
            Key.FRAME_WORST_RESIDUAL_AMPLITUDE: figures['frame_worst_residual_amplitude'],
            Key.FRAME_SETTLING_TIME: figures['frame_settling_time'],
            Key.FRAME_MODE_RESIDUALS: [mode['residual_amplitude'] for mode in figures['frame']],
            **keys}


def frame_residual_at(frame, t, force, instant):
    """
    Return the worst mode's residual amplitude (m) at ``instant``, under ``force`` until then.

    The samples at ``t`` up to ``instant``; None with fewer than two of them.
    """
    until = np.asarray(t) <= instant
    if np.count_nonzero(until) < 2:
        return None
    return frame_figures(frame, np.asarray(t)[until],
                         np.asarray(force)[until])['frame_residual_amplitude']


def static_model_wrench(robot, payload, joint_positions):
    """
    Force and moment about O of the robot's weight at joint positions (N, 3), each (N, 3).

    The CoM comes from the point-mass model at the forward kinematics of the joints.
    """
    masses = PointMasses.of(robot, payload)
    com = centre_of_mass(robot, forward_kinematics(robot, joint_positions), masses)
    return static_wrench(robot, masses, com)


def measure_tare(robot, payload, force, moment, joint_positions):
    """Measure the constant part of what the static model misses, from samples at rest."""
    if len(force) == 0:
        return Tare(np.zeros(3), np.zeros(3), 0)
    model_force, model_moment = static_model_wrench(robot, payload, joint_positions)
    return Tare(np.mean(force - model_force, axis=0), np.mean(moment - model_moment, axis=0),
                len(force))


def shaking_wrench(robot, payload, tare, force, moment, joint_positions):
    """Measured wrench minus the static wrench of each configuration and the tare."""
    model_force, model_moment = static_model_wrench(robot, payload, joint_positions)
    return force - model_force - tare.force, moment - model_moment - tare.moment


def evaluate_move(robot, move, wrench, joints):
    """
    Tare ``move`` on its rest window and return its shaking wrench and figures.

    Joint positions are interpolated at the wrench stamps.  A move without wrench samples,
    or without joint states to model its static wrench, has empty arrays and NaN figures.
    """
    tare_start = max(move.rest_start, move.start - TARE_WINDOW)
    nearby = _select(joints, move.epoch, tare_start - TARE_WINDOW, move.end + TARE_WINDOW)
    if nearby.any():
        rest = (wrench.receive_time >= move.epoch) & move.rest_before(wrench.stamp, TARE_WINDOW)
        during = _select(wrench, move.epoch, move.start, move.end)
    else:
        rest = during = np.zeros(len(wrench.stamp), dtype=bool)
    order = np.argsort(joints.stamp[nearby], kind='stable')
    known_stamps, known_positions = joints.stamp[nearby][order], joints.positions[nearby][order]

    def configuration(selected):
        if not selected.any():
            return np.empty((0, 3))
        return np.stack([np.interp(wrench.stamp[selected], known_stamps, known_positions[:, k])
                         for k in range(3)], axis=-1)

    tare = measure_tare(robot, move.payload, wrench.force[rest], wrench.moment[rest],
                        configuration(rest))
    force, moment = shaking_wrench(robot, move.payload, tare, wrench.force[during],
                                   wrench.moment[during], configuration(during))
    return MoveMetrics(move=move, tare=tare, time=wrench.stamp[during] - move.start,
                       force=force, moment=moment, frame=robot.frame)


def measure_moves(robot, statuses, wrench, joints):
    """Every move of recorded data, cut as the monitor cut it live, with its metrics."""
    return [evaluate_move(robot, move, wrench, joints)
            for move in segment_moves(statuses, wrench)]


def _select(series, epoch, start, end):
    return (series.receive_time >= epoch) & (series.stamp >= start) & (series.stamp <= end)


def _peak(vectors):
    return peak_magnitude(vectors) if len(vectors) else math.nan


def _rms(vectors):
    return float(np.sqrt(np.mean(np.sum(vectors ** 2, axis=1)))) if len(vectors) else math.nan
