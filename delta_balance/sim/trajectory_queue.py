"""
The sim's trajectory queue, without ROS: which trajectory runs at each step, and what waits.

As joint_trajectory_controller's rolling branch: a trajectory stamped zero or in the past
starts at the next step, one stamped ahead at the step that holds its stamp (the last at or
before it).  So it has ended by its stamped end, before what is scheduled then (the object's
mass at a pick, sim_node's object schedule) comes at the first step at or after it.  One
that comes while another runs is queued instead of replacing it, if it is stamped at or
after the end of the last one accepted (the next of the same chain, which starts when that
one ends even if it runs late); one that would cut into it is rejected, busy: nothing is
blended.  sim_node drives it from its two threads.
"""

from dataclasses import dataclass
import threading

from delta_balance.errors import DeltaBalanceError
from delta_balance.planning.trajectory import SampledTrajectory, TrajectoryError

NANOSECONDS = 1_000_000_000


class TrajectoryRejected(DeltaBalanceError):
    """A trajectory that will not be executed, with the id it was given."""

    def __init__(self, trajectory_id, reason):
        super().__init__(reason)
        self.trajectory_id = trajectory_id


@dataclass
class Execution:
    """A trajectory accepted by the sim, and what was measured while it ran."""

    trajectory_id: int
    trajectory: SampledTrajectory
    start_ns: int  # simulated time, ns; None until the first step that sees it
    payload: float  # kg carried when it was accepted, then when it started
    stamp_ns: int = None  # its header stamp, ns (None: start now)
    digest: str = ''  # its message's protocol.trajectory_digest, which its statuses carry
    started: bool = False
    max_tracking_error: float = 0.0
    saturated: bool = False
    late_steps: int = 0

    @property
    def chain_end_ns(self):
        """
        Return when it ends by its stamp (by its start if it has none), simulated ns.

        A trajectory stamped at or after it is the next of the same chain, queued behind it
        even if it runs late.  None while an unstamped one has not started.
        """
        origin = self.start_ns if self.stamp_ns is None else self.stamp_ns
        if origin is None:
            return None
        return origin + round(self.trajectory.duration * NANOSECONDS)


@dataclass
class Step:
    """What a physics step follows: a trajectory, its time into it, s; first and last step."""

    execution: Execution
    elapsed: float
    first: bool
    last: bool


class TrajectoryQueue:
    """
    The trajectory running and those queued behind it, by simulated time.

    :meth:`accept` is called from the executor's thread, :meth:`step` from the physics
    thread: a lock keeps them apart.  ``step_ns`` is the physics step.
    """

    def __init__(self, step_ns):
        self._step_ns = step_ns
        self._lock = threading.Lock()
        self._running = None
        self._queued = []  # accepted Executions that start when the one before has ended
        self._count = 0

    def accept(self, stamp_ns, now_ns, positions, payload, make, digest=''):
        """
        Take a trajectory stamped ``stamp_ns`` (0: now) at simulated ``now_ns``.

        ``make(start_positions)`` builds its SampledTrajectory, from the end of the last one
        accepted, else from ``positions``; it raises TrajectoryError for a bad one.  Return
        its Execution (with ``digest``), and whether it is queued behind another; raise
        TrajectoryRejected.
        """
        with self._lock:
            self._count += 1
            trajectory_id = self._count
            last = self._queued[-1] if self._queued else self._running
            last_end_ns = None if last is None else last.chain_end_ns
        if last is not None:
            positions = last.trajectory.final_positions
        # A step of slack: one stamped less than a step before the last one's end is the next
        # of its chain, and starts at the step after that one's last.
        if last is not None and (last_end_ns is None or stamp_ns + self._step_ns <= last_end_ns):
            raise TrajectoryRejected(trajectory_id, (
                'busy: the trajectory before has not started yet' if last_end_ns is None
                else f'busy: the trajectory before ends at {last_end_ns / NANOSECONDS:.4f} s; '
                     f'this one is stamped {stamp_ns / NANOSECONDS:.4f} s'))
        try:
            trajectory = make(positions)
        except TrajectoryError as error:
            raise TrajectoryRejected(trajectory_id, str(error)) from None
        execution = Execution(trajectory_id, trajectory,
                              stamp_ns if stamp_ns > now_ns else None, payload, stamp_ns or None,
                              digest)
        with self._lock:
            if self._running is None:
                self._running = execution
            else:
                self._queued.append(execution)
        return execution, last is not None

    def step(self, now_ns):
        """
        Return the Step that the physics step starting at ``now_ns`` follows (None: hold).

        Its first step is the one whose period holds its stamp, or the next if that has
        passed (t = 0).  After its last step, at or past its duration, the next queued one
        runs.
        """
        with self._lock:
            execution = self._running
        if execution is None:
            return None
        if not execution.started and (execution.start_ns is None
                                      or now_ns + self._step_ns > execution.start_ns):
            execution.start_ns = now_ns
        if now_ns < execution.start_ns:
            return None
        first, execution.started = not execution.started, True
        elapsed = (now_ns - execution.start_ns) / NANOSECONDS
        last = elapsed >= execution.trajectory.duration
        if last:
            with self._lock:
                self._running = self._queued.pop(0) if self._queued else None
        return Step(execution, elapsed, first, last)
