"""
The tared shaking wrench of a live stream of samples, one batch at a time (no ROS).

What monitor_node publishes as it measures: each wrench sample less the static wrench of
the configuration at its stamp (joint states interpolated, as
:func:`delta_balance.analysis.shaking.evaluate_move` does) and less a tare, the mean of that
difference over samples at rest (as ``measure_tare``): for a sample at rest, over the last
``tare_window`` s of them; for a sample of a move, over the window its metrics use.  So a
plot of the result shows the shaking force itself, and its peak is the move's.  A sample
waits ``lag`` s after it came before it is used: the status that starts its move, on another
topic, may come a little after it.
"""

from collections import deque
import math

from delta_balance.analysis.shaking import static_model_wrench, Tare, TARE_WINDOW
from delta_balance.model.description import GRAVITY
from delta_balance.model.mass_model import PointMasses
import numpy as np

PENDING_LIMIT = 2000  # samples kept waiting: wrench for a joint state, joints for a wrench
STATUS_LAG = 0.05  # s that a sample waits for the statuses received after it


class ShakingStream:
    """
    The tared shaking wrench of wrench and joint rows, as they come.

    Wrench rows (stamp, Fx, Fy, Fz, Mx, My, Mz) come with their receive time, joint rows are
    (stamp, q1, q2, q3); :meth:`take` returns the shaking wrench of each wrench row once a
    joint state at or after its stamp has come.

    Say when moves start and end (:meth:`moving`, :meth:`moved`, with the
    ExecutedMove of the MoveSegmenter) and what the robot carries (:meth:`carry`).  A stamp
    earlier than the previous one (the simulator restarted) drops what was kept of the old
    time line.
    """

    def __init__(self, robot, payload=0.0, tare_window=TARE_WINDOW, lag=STATUS_LAG):
        self.robot = robot
        self.payload = payload  # kg, in the static model
        self.tare_window, self.lag = tare_window, lag
        self._wrench = deque(maxlen=PENDING_LIMIT)  # (receive time, row), oldest first
        self._latest_stamp = -math.inf
        self._joints = []
        self._rest = np.empty((0, 7))  # stamp, force and moment less the static model's
        self._moves = {}  # start stamp -> [Move, its tare or None]: under way, latest ended
        self._readings = None  # force less the new static model, at rest: old and new payload

    def add_wrench(self, receive_time, row):
        if row[0] < self._latest_stamp:
            self._wrench.clear()
            self._rest = self._rest[:0]
        self._latest_stamp = row[0]
        self._wrench.append((receive_time, row))

    def add_joints(self, row):
        if self._joints and row[0] < self._joints[-1][0]:
            self._joints.clear()
        self._joints.append(row)
        if len(self._joints) > PENDING_LIMIT:  # no wrench comes to use them
            del self._joints[:-PENDING_LIMIT]

    def carry(self, payload):
        """
        Model ``payload`` kg from now on; return :meth:`take` of the samples waiting.

        Those were measured with the previous payload, and are taken with it at once.  The
        simulator takes the new one a little later than this is heard (before its next move
        starts): a sample at rest whose base force is nearer the old weight than the new one
        is left out, and the tare starts again from the first that is not.  A tare that
        mixed the two would show the step of weight as shaking.
        """
        taken = self.take(math.inf)
        if payload != self.payload:
            new = self._rest_tare(self._rest).force  # what a sample at rest differs by
            self._readings = (new + self._weight(self.payload) - self._weight(payload), new)
            self.payload = payload
            self._rest = self._rest[:0]
        return taken

    def moving(self, move):
        """Start ``move`` (its end unknown): its samples are not at rest."""
        if move.start not in self._moves:
            self._moves = {move.start: [move, None]} | {
                start: entry for start, entry in self._moves.items()
                if math.isfinite(entry[0].end)}

    def moved(self, move):
        """End ``move``: samples after its end are at rest; keep it and the one under way."""
        tare = self._moves.get(move.start, (None, None))[1]
        self._moves = {start: entry for start, entry in self._moves.items()
                       if not math.isfinite(entry[0].end) and start > move.start}
        self._moves[move.start] = [move, tare]

    def take(self, now):
        """
        Return stamps (N,), force (N, 3) and moment (N, 3) of the samples ready at ``now``.

        F_sh = F - W g - tare.force and M_sh = M - M_static(q) - tare.moment, with the tare
        of the move the sample belongs to, or else the rest tare (this batch's rest in it).
        """
        rows = self._ready(now)
        if not len(rows):
            return np.empty(0), np.empty((0, 3)), np.empty((0, 3))
        stamps = rows[:, 0]
        spans = [(start, entry[0].end if math.isfinite(entry[0].end) else math.inf)
                 for start, entry in self._moves.items()]
        during = np.array([(stamps >= start) & (stamps <= end)
                           for start, end in spans]).reshape(-1, len(stamps))
        # A move's last sample is at rest too: the next move's tare window starts there.
        rest = ~np.array([(stamps >= start) & (stamps < end)
                          for start, end in spans]).reshape(-1, len(stamps)).any(axis=0)
        moving = during.any(axis=0)
        kept = moving | ~self._old_payload(rows[:, 1:4])
        rows, rest, moving, during = rows[kept], rest[kept], moving[kept], during[:, kept]
        window = np.concatenate([self._rest, rows[rest]])
        tares = [self._move_tare(entry, window) if mask.any() else None
                 for mask, entry in zip(during, self._moves.values())]
        if len(window):
            window = window[window[:, 0] > window[-1, 0] - self.tare_window]
        self._rest = window
        shaking = np.empty((len(rows), 6))
        for mask, tare in zip([*during, ~moving], [*tares, self._rest_tare(window)]):
            if mask.any():
                shaking[mask] = rows[mask, 1:] - np.r_[tare.force, tare.moment]
        return rows[:, 0], shaking[:, :3], shaking[:, 3:]

    def _ready(self, now):
        """Rows (N, 7) ready at ``now``: stamp, force and moment less the static model's."""
        latest = self._joints[-1][0] if self._joints else -math.inf
        ready = []
        while self._wrench and self._wrench[0][1][0] <= latest \
                and self._wrench[0][0] <= now - self.lag:
            ready.append(self._wrench.popleft()[1])
        if not ready:
            return np.empty((0, 7))
        rows, joints = np.array(ready), np.array(self._joints)
        # Keep the last joint state at or before the newest sample taken: it bounds the next.
        self._joints = self._joints[max(0, int(np.searchsorted(joints[:, 0], rows[-1, 0],
                                                               side='right')) - 1):]
        positions = np.stack([np.interp(rows[:, 0], joints[:, 0], joints[:, k])
                              for k in range(1, 4)], axis=-1)
        rows[:, 1:] -= np.hstack(static_model_wrench(self.robot, self.payload, positions))
        return rows

    def _move_tare(self, entry, window):
        """Return the move's tare, from the rest before it, as ``evaluate_move`` does."""
        move, tare = entry
        if tare is None:
            entry[1] = tare = self._tare(window[move.rest_before(window[:, 0],
                                                                 self.tare_window)])
        return tare

    def _rest_tare(self, window):
        """
        Return the tare of samples at rest: over the window, after the latest move's end.

        That end sample is in the next move's window (as in its metrics) but it is not at
        rest; until a sample after it comes, the move's own tare stands.
        """
        ended = [entry for entry in self._moves.values() if math.isfinite(entry[0].end)]
        if not ended:
            return self._tare(window)
        after = window[window[:, 0] > ended[-1][0].end]
        if len(after) or ended[-1][1] is None:
            return self._tare(after if len(after) else window)
        return ended[-1][1]

    def _old_payload(self, force):
        """Flag, by their force less the model's, samples from before the new payload, (N,)."""
        if self._readings is None:
            return np.zeros(len(force), bool)
        old, new = self._readings
        stale = np.linalg.norm(force - old, axis=1) < np.linalg.norm(force - new, axis=1)
        if not stale.all():  # the new payload is in: from now on every sample has it
            self._readings = None
            stale[np.argmin(stale):] = False
        return stale

    def _weight(self, payload):
        return PointMasses.of(self.robot, payload).weight * GRAVITY

    def _tare(self, rows):
        """Return the tare of rows of differences from the static model (none: no tare)."""
        if not len(rows):
            return Tare(np.zeros(3), np.zeros(3), 0)
        return Tare(rows[:, 1:4].mean(axis=0), rows[:, 4:7].mean(axis=0), len(rows))
