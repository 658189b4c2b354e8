"""
The shaking wrench measured on the base, cut into moves: tare, peaks and RMS (no ROS).

The same code runs live in ``monitor_node`` and offline in ``delta-balance analyze``, fed the
same samples in the same order, so that the metrics a monitor published and those
recomputed from its bag agree.

What the force plate reads is the robot's weight plus the shaking wrench (dynamics.py):

    F = W g + F_sh,        M_O = (M S + m_A sum A_i) x g + M_sh .

The weight's force does not depend on the configuration: a tare at rest removes it.  Its
moment about O does: when the CoM S moves by dS, it changes by M dS x g, which for the
paper's move (M = 25.5 kg, dS = 0.24 m, 0.23 m of it horizontal) is 57 N m, 3 % of the
peak shaking moment, without any acceleration.  So the shaking moment is the measured
moment minus the static moment of the current configuration, ``dynamics.static_wrench(
robot, masses, centre_of_mass(forward_kinematics(q)))``, minus a constant offset: what
that model misses at rest (a frame mount, a mass the description lacks), measured in the
rest window before each move.  The force gets the same treatment, its model being the
constant weight.

Moves come from the simulator's statuses (:class:`MoveSegmenter`): a move runs from
``executing`` to ``done``; it is *interrupted* when the simulator goes silent (no wrench for
:data:`SILENCE_TIMEOUT`), restarts (its time stamps jump back, or it starts another
trajectory), or the data end first.  Each move takes the profile, payload and predictions of
the latest planner OK status received before the simulator accepted it.
"""

from dataclasses import dataclass, replace
import itertools
import math

from delta_balance.dynamics import static_wrench
from delta_balance.kinematics import forward_kinematics
from delta_balance.mass_model import centre_of_mass, PointMasses
import numpy as np

TARE_WINDOW = 0.1  # s of rest before a move whose mean wrench is the tare
SILENCE_TIMEOUT = 2.0  # s without a wrench sample during a move: the simulator is gone
PLANNER, SIM = 'delta_balance/planner', 'delta_balance/sim'
OK = 0  # diagnostic_msgs/DiagnosticStatus level


@dataclass(frozen=True)
class Status:
    """One DiagnosticStatus as received: times in s, ``values`` its key/value strings."""

    receive_time: float
    stamp: float
    name: str
    level: int
    message: str
    values: dict


@dataclass(frozen=True)
class WrenchSeries:
    """Base wrench samples: receive time and header stamp (s), force (N) and moment (N m)."""

    receive_time: np.ndarray
    stamp: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    WIDTH = 8

    @classmethod
    def from_rows(cls, rows):
        """Read rows of (receive time, stamp, Fx, Fy, Fz, Mx, My, Mz)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, cls.WIDTH)
        return cls(rows[:, 0], rows[:, 1], rows[:, 2:5], rows[:, 5:8])


@dataclass(frozen=True)
class JointSeries:
    """Joint state samples: receive time and header stamp (s), positions in robot order."""

    receive_time: np.ndarray
    stamp: np.ndarray
    positions: np.ndarray

    WIDTH = 5

    @classmethod
    def from_rows(cls, rows):
        """Read rows of (receive time, stamp, q1, q2, q3)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, cls.WIDTH)
        return cls(rows[:, 0], rows[:, 1], rows[:, 2:5])


class SampleBuffer:
    """
    The latest ``capacity`` rows of a series, for the monitor to cut moves out of live.

    Rows are stored in a preallocated ring, so appending at 1 kHz allocates nothing.
    """

    def __init__(self, width, capacity):
        self._rows = np.full((capacity, width), np.nan)
        self._next = 0
        self._full = False

    def append(self, row):
        self._rows[self._next] = row
        self._next = (self._next + 1) % len(self._rows)
        self._full = self._full or self._next == 0

    @property
    def latest(self):
        """Return the last row appended (NaN before the first)."""
        return self._rows[self._next - 1]

    @property
    def oldest(self):
        """Return the oldest row still held (NaN before the first)."""
        return self._rows[self._next if self._full else 0]

    def rows(self):
        """Return every row held, oldest first (a copy)."""
        if not self._full:
            return self._rows[:self._next].copy()
        return np.concatenate([self._rows[self._next:], self._rows[:self._next]])


@dataclass(frozen=True)
class Move:
    """
    One executed trajectory: stamps of its start and end, and what the planner said.

    Samples received before ``epoch`` belong to an earlier run of the simulator; the tare
    window does not reach back before ``rest_start``, the end of the previous move.
    """

    trajectory_id: str
    start: float
    end: float
    rest_start: float = -math.inf
    epoch: float = -math.inf
    profile: str = 'unknown'
    payload: float = 0.0
    predicted_peak_force: float = math.nan
    predicted_peak_moment: float = math.nan
    interrupted: bool = False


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
    shaking wrench at those samples, (N, 3).
    """

    move: Move
    tare: Tare
    time: np.ndarray
    force: np.ndarray
    moment: np.ndarray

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
        """Return the move's figures by name: the keys of monitor/metrics and of analyze."""
        move = self.move
        return {'trajectory_id': move.trajectory_id, 'profile': move.profile,
                'payload': move.payload, 'duration': self.duration,
                'peak_force': self.peak_force, 'rms_force': self.rms_force,
                'peak_moment': self.peak_moment, 'rms_moment': self.rms_moment,
                'predicted_peak_force': move.predicted_peak_force,
                'predicted_peak_moment': move.predicted_peak_moment,
                'samples': self.samples, 'interrupted': move.interrupted}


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
    nearby = _select(joints, move.epoch, tare_start - TARE_WINDOW, move.end + TARE_WINDOW,
                     include_end=True)
    if nearby.any():
        rest = _select(wrench, move.epoch, tare_start, move.start, include_end=False)
        during = _select(wrench, move.epoch, move.start, move.end, include_end=True)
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
                       force=force, moment=moment)


class MoveSegmenter:
    """
    Cuts the stream of statuses and wrench samples into :class:`Move` objects.

    Feed it in arrival order: :meth:`on_status`, :meth:`on_sample` (receive time and stamp
    of each wrench sample), :meth:`check_silence` on a timer, :meth:`finish` at the end of
    the data.  Each returns the moves that just ended (a list, usually empty).
    """

    def __init__(self, silence_timeout=SILENCE_TIMEOUT):
        self.silence_timeout = silence_timeout
        self._plan = {}  # values of the latest planner OK status
        self._accepted = {}  # trajectory id -> the plan it was accepted with
        self._active = None  # the Move being executed, its end still unknown
        self._started = -math.inf  # when its executing status came
        self._last_receive = self._last_stamp = -math.inf
        self._epoch = self._rest_start = -math.inf

    @property
    def active(self):
        """Return the move under way (its ``end`` not known yet), or None."""
        return self._active

    def on_status(self, status):
        ended = self.check_silence(status.receive_time)
        if status.name == PLANNER and status.level == OK:
            self._plan = status.values
        if status.name != SIM:
            return ended
        trajectory = status.values.get('trajectory_id', '')
        stamp = status.stamp if status.stamp > 0.0 else self._last_stamp
        if status.message in ('accepted', 'executing') and self._active is not None \
                and self._active.trajectory_id != trajectory:
            ended += self._interrupt()
        if status.message == 'accepted':
            self._accepted[trajectory] = self._plan
        elif status.message == 'rejected':
            self._accepted.pop(trajectory, None)
        elif status.message == 'executing' and self._active is None:
            plan = self._accepted.pop(trajectory, self._plan)
            self._started = status.receive_time
            self._active = Move(
                trajectory_id=trajectory, start=stamp, end=math.nan, rest_start=self._rest_start,
                epoch=self._epoch, profile=plan.get('profile', 'unknown'),
                payload=_number(plan.get('payload'), 0.0),
                predicted_peak_force=_number(plan.get('predicted_peak_force')),
                predicted_peak_moment=_number(plan.get('predicted_peak_moment')))
        elif status.message == 'done' and self._active is not None:
            ended.append(self._close(stamp, interrupted=False))
        return ended

    def on_sample(self, receive_time, stamp):
        """Take note of a wrench sample: a gap or a jump back in time ends the move."""
        ended = []
        jumped_back = stamp < self._last_stamp
        if self._active is not None and (jumped_back or self._silent(receive_time)):
            ended = self._interrupt()
        if jumped_back:  # the simulator restarted: a new time line
            self._epoch, self._rest_start = receive_time, -math.inf
        self._last_receive, self._last_stamp = receive_time, stamp
        return ended

    def check_silence(self, now):
        """End the move if no sample came for ``silence_timeout`` s before ``now``."""
        if self._active is not None and self._silent(now):
            return self._interrupt()
        return []

    def _silent(self, now):
        """No sample for ``silence_timeout`` s, counting from the move's start at most."""
        return now - max(self._last_receive, self._started) > self.silence_timeout

    def finish(self):
        """End the data: a move still running is interrupted."""
        return self._interrupt() if self._active is not None else []

    def _interrupt(self):
        return [self._close(max(self._last_stamp, self._active.start), interrupted=True)]

    def _close(self, stamp, interrupted):
        move = replace(self._active, end=stamp, interrupted=interrupted)
        self._active = None
        self._rest_start = stamp
        return move


def segment_moves(statuses, wrench):
    """All the moves in recorded data, as :class:`MoveSegmenter` saw them arrive."""
    segmenter = MoveSegmenter()
    samples = ((receive_time, 0, stamp) for receive_time, stamp in
               zip(wrench.receive_time.tolist(), wrench.stamp.tolist()))
    events = ((status.receive_time, 1, status) for status in statuses)
    moves = []
    for receive_time, kind, event in sorted(itertools.chain(samples, events),
                                            key=lambda item: item[:2]):
        moves += segmenter.on_sample(receive_time, event) if kind == 0 else \
            segmenter.on_status(event)
    return moves + segmenter.finish()


def _select(series, epoch, start, end, include_end):
    upper = series.stamp <= end if include_end else series.stamp < end
    return (series.receive_time >= epoch) & (series.stamp >= start) & upper


def _number(text, default=math.nan):
    try:
        return float(text)
    except (TypeError, ValueError):
        return default


def _peak(vectors):
    return float(np.linalg.norm(vectors, axis=1).max()) if len(vectors) else math.nan


def _rms(vectors):
    return float(np.sqrt(np.mean(np.sum(vectors ** 2, axis=1)))) if len(vectors) else math.nan
