"""
The planner's state machines, without ROS: goals and requests in turn, and the cycles' chain.

:class:`PlanningQueue` handles one goal or cycle request at a time: a plan not kept is made
in a worker thread, and what comes meanwhile waits its turn.  :class:`CycleChain` knows where
the queued moves end (the goal in flight, the cycles queued, the frame's ringing after them),
so that a request is planned from there and stamped to start then.  Both read time from the
clock they are given; planner_node drives them.
"""

from collections import deque, OrderedDict
from dataclasses import dataclass, replace
import threading

from delta_balance.errors import DeltaBalanceError
from delta_balance.model.frame_response import FrameState, free_force_bound, free_response
from delta_balance.model.mass_model import PointMasses
from delta_balance.planning.conveyor import plan_belt_pick_place
from delta_balance.planning.pick_place import (frame_force, FRAME_ROWS, pick_place_timeline,
                                               plan_pick_place)
from delta_balance.planning.shaped_arch import FRAME_MARGIN
from delta_balance.protocol import Event
import numpy as np

NANOSECONDS = 1_000_000_000
# s past a move's end before a sim that never answered it is given up on: long enough
# for a sim that runs late on a loaded machine, short enough after a sim restart.
IN_FLIGHT_GRACE = 5.0
# s from planning a cycle request to its first move's stamp, at the earliest: time for the
# trajectory to reach the sim, so that the stamp holds.
CYCLE_LEAD = 0.1
# s at the least between planning a request to pick off a belt and its first move's stamp:
# a move that starts late meets its object late.  On a loaded machine the sim's time runs in
# bursts as it catches up, and its joint states reach the planner late: 0.1 s was overtaken.
BELT_LEAD = 0.3
# s ahead of now at the least that a request is planned to start at when the frame still
# rings (an idle robot, or queued moves about to end): it is planned on the ringing at its
# start, so that start must come after the planning.
PLANNING_ALLOWANCE = 0.5
# A profile whose plans take longer is allowed this times the quickest of its last
# PLANNING_TIMES_KEPT plans (a first plan, its caches cold, takes longer: com_arch's first
# searches its gates), and a request is then planned that far ahead.
ALLOWANCE_FACTOR = 1.5
PLANNING_TIMES_KEPT = 3
# s from a request's answer to the planner taking the next one that a cell controller sends
# on it, at the most: a chain's first request leaves that one its allowance.
ANSWER_LAG = 0.05
# Ringing whose free vibration pushes on the frame by less than this share of the budget is
# taken as rest: the request then needs no PLANNING_ALLOWANCE.
RINGING_FLOOR = 1e-3
REST_RESOLUTION = 1e-3  # s: how closely the time the frame comes to rest is found
MAX_REST_WAIT = 60.0  # s: a frame that rings longer is not waited for
SAME_POINT = 1e-5  # m: a platform this close to where the last cycle ended is there
# The frame's ringing that a request is planned with, rounded to RINGING_DECIMALS (in m,
# and in m/s over RINGING_RATE): far below any residual tolerance, so that a request repeated
# on the same ringing is the same request.
RINGING_DECIMALS = 10
RINGING_RATE = 1e3
# Goals and requests kept while one is planned, as the goal and cycle readers keep (depth 10):
# of a burst, the oldest are dropped unanswered.
WAITING = 10


class NotReady(DeltaBalanceError):
    """The cell cannot take a move now (no current state, no sim, busy): try again later."""


class MissedStart(Exception):
    """
    A request cannot start as planned: plan it again, ``from_rest`` or not.

    One planned on the frame's ringing at its start, from rest; one on a belt, on the
    ringing at its new start, since its object moves on while the frame settles (and a plan
    from rest searches the caches of another problem).
    """

    def __init__(self, reason, from_rest):
        super().__init__(reason)
        self.from_rest = from_rest


class RecentPlans:
    """The latest plans by everything they depend on: a cell repeats its moves."""

    def __init__(self, size):
        self._size = size
        self._plans = OrderedDict()

    def get(self, key):
        """Return the plan of ``key`` (None if not kept), now the most recent."""
        plan = self._plans.get(key)
        if plan is not None:
            self._plans.move_to_end(key)
        return plan

    def put(self, key, plan):
        self._plans[key] = plan
        self._plans.move_to_end(key)
        if len(self._plans) > self._size:
            self._plans.popitem(last=False)


@dataclass
class Planning:
    """A plan being made in the worker, and what is done with it when it is."""

    plans: RecentPlans
    key: tuple
    then: object  # then(plan), in the caller's thread
    refuse: object  # refuse(error), in the caller's thread
    plan: object = None
    error: Exception = None


def in_daemon_thread(work):
    """
    Run ``work()`` in a daemon thread.

    A stop does not wait for it, since a thread inside numpy or HiGHS cannot be interrupted;
    a child process would need the robot and the caches sent over.
    """
    threading.Thread(target=work, name='planning', daemon=True).start()


class PlanningQueue:
    """
    Goals and requests handled one at a time, in the order they came.

    ``notify()`` is called from the worker when a plan is made: the caller then calls
    :meth:`planned` in its own thread.  ``run(work)`` runs the worker (a daemon thread).
    """

    def __init__(self, notify, run=in_daemon_thread, waiting=WAITING):
        self._notify = notify
        self._run = run
        self._planning = None  # the Planning in the worker, if any
        self._waiting = deque(maxlen=waiting)  # (handler, message) taken while it plans

    def in_turn(self, handler, message):
        """Call ``handler(message)`` now, or after the one being planned (in order)."""
        if self._planning is None:
            handler(message)
        else:
            self._waiting.append((handler, message))

    def plan_then(self, plans, plan, key, then, refuse):
        """Call ``then(plan(*key))``, from ``plans`` at once or planned in the worker."""
        kept = plans.get(key)
        if kept is not None:
            then(kept)
            return
        planning = Planning(plans, key, then, refuse)
        self._planning = planning
        self._run(lambda: self._plan_in_worker(planning, plan))

    def _plan_in_worker(self, planning, plan):
        try:
            planning.plan = plan(*planning.key)
        except Exception as error:  # handed to the caller's thread, raised there if a bug
            planning.error = error
        if self._planning is planning:  # not stopped meanwhile
            self._notify()

    def planned(self):
        """Hand on the plan just made (or refuse it), then take the goals that waited."""
        planning, self._planning = self._planning, None
        if planning is None:
            return
        if isinstance(planning.error, DeltaBalanceError):
            planning.refuse(planning.error)
        elif planning.error is not None:
            raise planning.error
        else:
            planning.plans.put(planning.key, planning.plan)
            planning.then(planning.plan)
        while self._planning is None and self._waiting:
            handler, message = self._waiting.popleft()
            handler(message)

    def stop(self):
        """Return the Planning that a stop interrupts (None if none): its result is dropped."""
        planning, self._planning = self._planning, None
        return planning


class CycleChain:
    """
    Where the moves sent end: the goal in flight, the cycles queued, the frame's ringing.

    ``now_ns()`` is the sim's time, ns, by which the queued moves are stamped;
    ``monotonic()``, s, times a goal's move in flight.
    """

    def __init__(self, robot, now_ns, monotonic):
        self.robot = robot
        self._now_ns = now_ns
        self._monotonic = monotonic
        self._in_flight = None  # the sim's trajectory_id of the move sent ('' until accepted)
        self._in_flight_deadline = 0.0  # monotonic() after which it is given up on
        self.cycle_end = None  # (stamp ns, platform position) where the queued cycles end
        self._last_cycle_end = None  # platform position where the last cycles ended
        self._frame_end = None  # (stamp ns, FrameState) of the frame as the last cycle ended
        # profile: (time s, whether the profile's first) of its last PLANNING_TIMES_KEPT plans
        self._planning_times = {}

    def follow_sim(self, event, trajectory_id, reason):
        """
        Free the next goal when the sim answers the move sent: done, or rejected.

        Return why the queued cycles are aborted (None if they are not): a move the sim
        rejected breaks their chain, and the next request is planned from the current state.
        """
        if event == Event.ACCEPTED and self._in_flight == '':
            self._in_flight = trajectory_id
        elif event in (Event.DONE, Event.REJECTED) and self._in_flight in ('', trajectory_id):
            self._in_flight = None
        if event == Event.REJECTED and self.cycle_end is not None:
            self.cycle_end = None
            return f'the sim rejected trajectory {trajectory_id}: {reason}'
        return None

    def forget_ended(self):
        """Forget the queued cycles once they have ended."""
        if self.cycle_end is not None and self._now_ns() >= self.cycle_end[0]:
            self.cycle_end = None

    def check_idle(self):
        """Refuse a goal that would meet a move in flight or the queued cycles (NotReady)."""
        if self._in_flight is not None and self._monotonic() < self._in_flight_deadline:
            raise NotReady('busy: the move sent before is not done (one move at a time)')
        if self.cycle_end is not None:
            raise NotReady('busy: cycles are queued until '
                           f'{self.cycle_end[0] / NANOSECONDS:.3f} s')
        self._in_flight = None

    def goal_sent(self, duration):
        """Take a goal's move of ``duration`` s sent: no other until the sim says it is done."""
        self._in_flight = ''
        self._in_flight_deadline = self._monotonic() + duration + IN_FLIGHT_GRACE

    def request_start(self, current):
        """
        Return where the next request starts: where the queued cycles end, else ``current()``.

        Within SAME_POINT of where the last cycle ended, an idle robot is at that point: a
        repeated request is then the same request, and its plan is reused.
        """
        if self.cycle_end is not None:
            return self.cycle_end[1]
        start = current()
        if self._last_cycle_end is not None \
                and np.allclose(start, self._last_cycle_end, rtol=0.0, atol=SAME_POINT):
            return self._last_cycle_end
        return start

    def took(self, profile, seconds):
        """Note that a request of ``profile`` took ``seconds`` to plan (not from a cache)."""
        first = profile not in self._planning_times
        self._planning_times.setdefault(profile, deque(maxlen=PLANNING_TIMES_KEPT)).append(
            (seconds, first))

    def allowance(self, profile, warm=False):
        """
        Return the time, s, that a request of ``profile`` is allowed for its planning.

        ``warm``: as its plans take with their caches warm, its first plan left out.
        """
        times = [seconds for seconds, first in self._planning_times.get(profile, ())
                 if not (warm and first)]
        return max(PLANNING_ALLOWANCE, ALLOWANCE_FACTOR * min(times, default=0.0))

    def request_key(self, start, pick, place, lift, object_mass, budget, profile, payload,
                    dwell, rate, belt=None, from_rest=False):
        """
        Return the stamp a request is planned to start at, ns, and its plan's key.

        Planned on the ringing the frame will have at its start: the chain's end, or a start
        far enough ahead for the planning, unless the frame has come to rest; ``from_rest``:
        planned to start once the frame is at rest.  A pick on a belt, ``belt`` = (velocity
        m/s, stamp ns), is where the object is at the stamp: the key has it where it is at
        the start, which leaves the planning its warm allowance (:meth:`queue` holds it to
        that start).  The key is what :func:`plan_request` takes, rounded so that a repeated
        request is the same.
        """
        earliest = self._now_ns() + round(CYCLE_LEAD * NANOSECONDS)
        end_ns = 0 if self.cycle_end is None else self.cycle_end[0]
        start_ns = max(end_ns, earliest)
        if belt is not None:  # it starts as planned or not at all: its object moves on
            start_ns = max(start_ns, self._now_ns() + round(
                (BELT_LEAD + self.allowance(profile, warm=True)) * NANOSECONDS))
        ringing = None
        if from_rest:
            start_ns = self.rest_ns(start_ns, budget, payload)
        elif profile in FRAME_ROWS:
            allowed_ns = earliest + round(self.allowance(profile, warm=belt is not None)
                                          * NANOSECONDS)
            if end_ns < allowed_ns and self.ringing_at(start_ns, budget, payload) is not None:
                start_ns = max(start_ns, allowed_ns)
            ringing = ringing_key(self.ringing_at(start_ns, budget, payload))
        velocity = None
        if belt is not None:
            velocity, stamp_ns = belt
            pick = tuple(np.round(pick + velocity * (start_ns - stamp_ns) / NANOSECONDS, 12))
            velocity = tuple(velocity)
        return start_ns, (tuple(np.round(start, 12)), pick, place, lift, object_mass, budget,
                          profile, payload, dwell, rate, velocity, ringing)

    def queue(self, request, planned_ns, budget, payload, profile=None):
        """
        Queue a planned request's moves after those queued before: return its start, ns.

        At ``planned_ns``, the start it was planned for, unless the planning did not keep up
        (without a gap if it did; the moves queued before run on regardless).  A request
        planned from rest starts as soon as the frame is at rest, if that is sooner.  One
        that starts an idle chain by a ``profile`` of FRAME_ROWS starts late enough for the
        next request, sent on its answer, to follow it without a gap: it ends no sooner than
        the profile's allowance and ANSWER_LAG after it could have started.  One planned on
        the ringing at a start it missed (or left) meets another ringing: if that pushes the
        frame over the budget, MissedStart is raised and nothing is queued (plan it again
        from rest: :meth:`request_key`).  One on a belt starts as planned, BELT_LEAD ahead at
        least, or MissedStart is raised (plan it again, not from rest): its object moves on
        meanwhile.  Also return the
        frame force it is predicted to make from the ringing at its start.
        """
        self.forget_ended()  # planning may have taken a while
        end_ns = self.cycle_end[0] if self.cycle_end is not None else 0
        on_belt = request.grip is not None
        ready_ns = max(end_ns, self._now_ns() + round((BELT_LEAD if on_belt else CYCLE_LEAD)
                                                      * NANOSECONDS))
        start_ns = max(ready_ns, planned_ns)
        if on_belt and start_ns != planned_ns:
            raise MissedStart(f'planned to meet its object on the belt from '
                              f'{planned_ns / NANOSECONDS:.3f} s, it could start at '
                              f'{start_ns / NANOSECONDS:.3f} s only', from_rest=False)
        if not on_belt and request.ringing is None and start_ns > ready_ns:
            # planned from rest: it starts as soon as the frame is
            start_ns = min(start_ns, self.rest_ns(ready_ns, budget, payload))
        if self.cycle_end is None and profile in FRAME_ROWS and not on_belt:
            # so that the next request follows it (one planned on the ringing meets another)
            start_ns = max(start_ns, ready_ns + round(
                (self.allowance(profile) + ANSWER_LAG - request.duration) * NANOSECONDS))
        frame_force_now = request.frame_force
        if self.robot.frame is not None and request.ringing is not None \
                and start_ns != planned_ns:
            # planned on the ringing at a start it missed: it meets another ringing
            frame_force_now = frame_force(self.robot.frame, *pick_place_timeline(request, 1),
                                          self.ringing_at(start_ns, budget, payload))
            if frame_force_now > budget * (1.0 + FRAME_MARGIN):
                raise MissedStart(f'planned on the ringing at {planned_ns / NANOSECONDS:.3f} '
                                  f's, it could start at {start_ns / NANOSECONDS:.3f} s only, '
                                  f'pushing on the frame by {frame_force_now:.1f} N',
                                  from_rest=True)
        self.cycle_end = (start_ns + round(request.duration * NANOSECONDS),
                          request.to_place.plan.platform_positions[-1])
        self._last_cycle_end = self.cycle_end[1]
        if self.robot.frame is not None:
            ringing = self.ringing_at(start_ns, budget, payload)
            self._frame_end = (self.cycle_end[0], replace(request, ringing=ringing)
                               .ringing_at_end(self.robot.frame))
        return start_ns, frame_force_now

    def rest_ns(self, stamp_ns, budget, payload):
        """
        Return the first stamp from ``stamp_ns`` on, ns, at which the frame is at rest.

        As :meth:`ringing_at` says it, within REST_RESOLUTION: the free vibration's bound
        only decays.  A frame still ringing after MAX_REST_WAIT s (one barely damped) is
        taken as never resting: ``stamp_ns`` + MAX_REST_WAIT.
        """
        if self.ringing_at(stamp_ns, budget, payload) is None:
            return stamp_ns
        low, high = stamp_ns, stamp_ns + round(MAX_REST_WAIT * NANOSECONDS)
        if self.ringing_at(high, budget, payload) is not None:
            return high
        resolution = round(REST_RESOLUTION * NANOSECONDS)
        while high - low > resolution:
            middle = (low + high) // 2
            low, high = (low, middle) if self.ringing_at(middle, budget, payload) is None \
                else (middle, high)
        return high

    def ringing_at(self, stamp_ns, budget, payload):
        """
        Return the frame's ringing at ``stamp_ns``, free since the last cycle ended.

        None when the frame is at rest: its push below RINGING_FLOOR of ``budget`` (N) with
        ``payload`` (kg) on the platform.
        """
        if self._frame_end is None or self.robot.frame is None:
            return None
        end_ns, state = self._frame_end
        since = max(0, stamp_ns - end_ns) / NANOSECONDS
        if since:
            state = free_response(self.robot.frame, [0.0, since], state).end_state
        mass = PointMasses.of(self.robot, payload).total
        if free_force_bound(self.robot.frame, state, mass) <= RINGING_FLOOR * budget:
            return None
        return state


def plan_request(robot, start, *request):
    """Plan a pick and place from its key (:meth:`CycleChain.request_key`'s)."""
    *request, belt, ringing = request
    ringing = None if ringing is None else FrameState(
        np.array(ringing[0]), np.array(ringing[1]) * RINGING_RATE)
    if belt is None:
        return plan_pick_place(robot, start, *request, ringing=ringing)
    pick, *rest = request
    return plan_belt_pick_place(robot, start, pick, belt, *rest, ringing=ringing)


def ringing_key(state):
    """Return a FrameState as a cache key: displacements, and velocities / RINGING_RATE."""
    if state is None:
        return None
    return tuple(tuple(np.round(values, RINGING_DECIMALS).tolist())
                 for values in (state.displacements, state.velocities / RINGING_RATE))
