"""
Cut the stream of statuses and wrench samples into executed moves (no ROS).

A move runs from the simulator's ``executing`` status to its ``done``; it is *interrupted*
when the simulator goes silent (no wrench for :data:`SILENCE_TIMEOUT`), restarts (its time
stamps jump back, or it starts another trajectory), or the data end first.  Each move takes
the profile, payload and predictions of the planner ``planned`` status of its trajectory,
the one with the trajectory digest that the simulator's ``executing`` carries: the latest
received before the move ends, since the planner publishes a trajectory, then its status,
and the simulator answers the trajectory meanwhile.  A move with no such status is
``unknown``.  A bag from before digests: the latest planned status before the move.
The monitor feeds it live, ``segment_moves`` from a bag, in the same order.
"""

from dataclasses import replace
import itertools
import math

from delta_balance.analysis.records import ExecutedMove
from delta_balance.protocol import Event, Key, Source

SILENCE_TIMEOUT = 2.0  # s without a wrench sample during a move: the simulator is gone
# Planner statuses kept until their trajectory executes, the oldest dropped first: as many
# as the planner keeps for a monitor that matched late (and for moves the sim rejected).
PLANS_KEPT = 100


class MoveSegmenter:
    """
    Cuts the stream of statuses and wrench samples into :class:`ExecutedMove` objects.

    Feed it in arrival order: :meth:`on_status`, :meth:`on_sample` (receive time and stamp
    of each wrench sample), :meth:`check_silence` on a timer, :meth:`finish` at the end of
    the data.  Each returns the moves that just ended (a list, usually empty).
    """

    def __init__(self, silence_timeout=SILENCE_TIMEOUT):
        self.silence_timeout = silence_timeout
        self._plans = {}  # trajectory digest -> values of its planned status, not yet executed
        self._active = None  # the ExecutedMove being executed, its end still unknown
        self._active_digest = None  # its trajectory's digest
        self._started = -math.inf  # when its executing status came
        self._last_receive = self._last_stamp = -math.inf
        self._epoch = self._rest_start = -math.inf

    @property
    def active(self):
        """Return the move under way (its ``end`` not known yet), or None."""
        return self._active

    def on_status(self, status):
        ended = self.check_silence(status.receive_time)
        if status.name == Source.PLANNER and status.message == Event.PLANNED:
            self._take_plan(status.values)
        if status.name != Source.SIM:
            return ended
        trajectory = status.values.get(Key.TRAJECTORY_ID, '')
        stamp = status.stamp if status.stamp > 0.0 else self._last_stamp
        if status.message == Event.EXECUTING and self._active is not None \
                and self._active.trajectory_id != trajectory:
            ended += self._interrupt()
        if status.message == Event.EXECUTING and self._active is None:
            digest = status.values.get(Key.TRAJECTORY_DIGEST)
            self._started, self._active_digest = status.receive_time, digest
            self._active = ExecutedMove(
                trajectory_id=trajectory, start=stamp, end=math.nan, rest_start=self._rest_start,
                epoch=self._epoch, **_planned(self._plans.pop(digest, {})))
        elif status.message == Event.DONE and self._active is not None:
            ended.append(self._close(stamp, interrupted=False))
        elif status.message == Event.CARRYING and self._active is None:
            self._rest_start = max(self._rest_start, stamp)  # the old weight is no rest
        if status.message in (Event.CARRYING, Event.MISSED) and self._active is not None \
                and Key.PICK_POSITION_ERROR in status.values:  # a pick off a belt, moving
            self._active = replace(
                self._active, missed=status.message == Event.MISSED,
                pick_position_error=_number(status.values[Key.PICK_POSITION_ERROR]),
                pick_velocity_error=_number(status.values.get(Key.PICK_VELOCITY_ERROR)))
        return ended

    def _take_plan(self, values):
        """
        Give a planned status to the move under way if it is its plan, else keep it.

        A status without a digest (a bag from before digests) is kept as the plan of the next
        move without one, as such a planner published the status before the trajectory.
        """
        digest = values.get(Key.TRAJECTORY_DIGEST)
        if digest is not None and self._active is not None and digest == self._active_digest:
            self._active = replace(self._active, **_planned(values))
            return
        self._plans.pop(digest, None)  # the same trajectory again: its latest plan is kept
        self._plans[digest] = values
        if len(self._plans) > PLANS_KEPT:
            del self._plans[next(iter(self._plans))]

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
        self._active = self._active_digest = None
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


def _planned(values):
    """Return the fields of an ExecutedMove that the values of its planned status give."""
    return {'profile': values.get(Key.PROFILE, 'unknown'),
            'payload': _number(values.get(Key.PAYLOAD), 0.0),
            'predicted_peak_force': _number(values.get(Key.PREDICTED_PEAK_FORCE)),
            'predicted_peak_moment': _number(values.get(Key.PREDICTED_PEAK_MOMENT)),
            'pick_time': _number(values.get(Key.PICK_TIME))}


def _number(text, default=math.nan):
    try:
        return float(text)
    except (TypeError, ValueError):
        return default
