"""
Pick-and-place cycles at a shaking-force budget: how many picks per minute.

A cycle repeats: dwell at the pick (the gripper closes), the arch to the place carrying the
object, wait for the frame to settle, dwell at the place (the gripper opens), the arch back
empty, wait for the frame to settle.  Each arch is planned by one *row*: a planner profile
in segments (rest to rest at the corners, each at its shortest duration under the budget),
Ruckig segments, or the blended arch timed by toppra.  Cycle time = motion + dwell + settle.

On a compliant frame the robot pushes on its base by its shaking force less its moving mass
times the base's acceleration (model/frame_response.frame_reaction): the budget holds on
both.  Where the frame's force would pass it, every part is planned to a lower rigid-base
budget, the largest that keeps the force on the frame within the budget (brentq).
"""

from dataclasses import dataclass, replace
import functools
import math

from delta_balance.model.description import check_payload, RobotDescriptionError
from delta_balance.model.frame_response import frame_figures, modal_response, peak_frame_reaction
from delta_balance.planning.arch import CornerPath, make_arch
from delta_balance.planning.com_arch import com_arch, PROFILE as COM_ARCH
from delta_balance.planning.jerk_limited import ruckig_budget_plan
from delta_balance.planning.move import plan_move
from delta_balance.planning.planner import join_plans, PROFILES
from delta_balance.planning.sampling import as_point, as_positive, PlanningError
from delta_balance.planning.shaped_arch import FRAME_MARGIN, MAX_TIGHTENINGS, shaped_arch
from delta_balance.planning.shaped_rows import (CONVEYOR_ROW_NOTES, CONVEYOR_ROWS,
                                                SHAPED_ROW_NOTES, SHAPED_ROWS)
from delta_balance.planning.topp import time_optimal_plan
import numpy as np
from scipy.optimize import brentq

DWELL = 0.05  # s the gripper needs to close or open
CLEARANCE = 0.005  # m the blended arch may stray from the gate path; com_arch's columns
JERK = 2000.0  # m/s^3, the jerk limit of the jerk-limited Ruckig row
BUDGET_TOLERANCE = 1e-4  # relative: how close to the budget the frame's force is planned
LOAD_STEP = 1e-6  # s over which the force on the frame falls to 0 after a move, rises before
# Rounds of a frame row's steady cycle: the carry planned on the ringing the way back leaves,
# the way back on the carry's; the ringing one leaves the other changes little after two.
STEADY_ITERATIONS = 2
# The standard cycle: pick and place ACROSS apart on either side of home, over LIFT, with an
# object of OBJECT_MASS, to a shaking-force BUDGET.
ACROSS, LIFT, OBJECT_MASS, BUDGET = 0.305, 0.025, 2.0, 1000.0  # m, m, kg, N
RANDOM_WINDOW = np.array([0.04, 0.06, 0.015])  # m, +- about the standard pick and place


def _segments(profile):
    def plan_arch(robot, arch, payload, force, rate, clearance):
        return tuple(plan_move(robot, start, goal, payload=payload, profile=profile, rate=rate,
                               max_shaking_force=force) for start, goal in arch.segments)
    return plan_arch


def _ruckig(jerk):
    def plan_arch(robot, arch, payload, force, rate, clearance):
        return tuple(ruckig_budget_plan(robot, start, goal, force, jerk, payload, rate,
                                        profile=f'ruckig_{jerk:g}')
                     for start, goal in arch.segments)
    return plan_arch


def _shaped_arch(robot, arch, payload, force, rate, clearance, ringing=None):
    return shaped_arch(robot, arch.segments, payload, force, rate, ringing)


def _com_arch(robot, arch, payload, force, rate, clearance, ringing=None):
    return com_arch(robot, arch, payload, force, clearance, rate, ringing)


def _blended(robot, arch, payload, force, rate, clearance):
    return (time_optimal_plan(robot, CornerPath(arch.corners, clearance), payload, force, rate),)


# Rows that plan to the budget on the frame themselves (the others to a rigid-base budget,
# searched so that the frame's force is within the budget: within_frame_budget).
FRAME_ROWS = frozenset({'com_shaped', 'com_arch'})
# Every row that a cycle can be planned with, in the order of the tables.
ROWS = {
    'platform_quintic': _segments('platform_quintic'),
    'platform_bangbang': _segments('platform_bangbang'),
    'ruckig': _ruckig(math.inf),
    f'ruckig_jerk{JERK:g}': _ruckig(JERK),
    'com_bangbang': _segments('com_bangbang'),
    'com_shaped_segments': _segments('com_shaped'),
    'com_shaped': _shaped_arch,
    'blended': _blended,
    COM_ARCH: _com_arch,
    **SHAPED_ROWS,
    **CONVEYOR_ROWS,
}
BELT_ROWS = (COM_ARCH, *CONVEYOR_ROWS)
"""The rows that plan an arch with an end on a moving belt (planning/conveyor.py)."""
CYCLE_ONLY_PROFILES = (COM_ARCH,)
"""The planner's profiles for cycle requests only: an arch through a corridor, no straight goal."""
PLANNER_PROFILES = (*PROFILES, *CYCLE_ONLY_PROFILES)
"""What the planner node's ``profile`` can be: a goal's move law, or a cycle-only row."""
ROW_NOTES = {
    'platform_quintic': 'platform straight, quintic, in segments',
    'platform_bangbang': 'platform straight, bang-bang, in segments',
    'ruckig': 'platform straight, Ruckig, jerk unbounded, in segments',
    f'ruckig_jerk{JERK:g}': f'platform straight, Ruckig, jerk <= {JERK:g} m/s^3, in segments',
    'com_bangbang': 'CoM straight, bang-bang, in segments',
    'com_shaped_segments': 'CoM straight, frame-shaped law per segment, rigid-base budget',
    'com_shaped': 'CoM straight in segments, the arch shaped as one LP, budget on the frame',
    'blended': 'one smooth platform path, toppra least time',
    'com_arch': 'CoM free in the gate corridor, the arch as one LP in 3-D, budget on the frame',
    **SHAPED_ROW_NOTES,
    **CONVEYOR_ROW_NOTES,
}


def standard_cycle(robot):
    """Return the pick and the place of the standard cycle of ``robot`` (m)."""
    across = np.array([ACROSS / 2.0, 0.0, 0.0])
    return robot.home - across, robot.home + across


def random_requests(robot, count, seed, ends=None):
    """
    Return ``count`` (pick, place) pairs (m) drawn uniformly about ``ends`` (pick, place).

    Each within RANDOM_WINDOW of the pick and of the place (default: the standard cycle's),
    as a vision- or conveyor-fed cell asks for them: every pick a new one.  The same
    ``seed`` draws the same pairs.
    """
    rng = np.random.default_rng(seed)
    ends = np.array(standard_cycle(robot) if ends is None else ends, dtype=float)
    return [tuple(ends + rng.uniform(-1.0, 1.0, (2, 3)) * RANDOM_WINDOW)
            for _ in range(count)]


@dataclass(frozen=True)
class Settling:
    """What the frame does after a move: ``time`` (s) to settle, ``residual`` amplitude (m)."""

    time: float
    residual: float = None


def no_settling(t, force):
    """Settle as a robot without a frame does: nothing to wait for."""
    return Settling(0.0)


def frame_settling(robot):
    """
    Return the settle function of ``robot``'s frame: (t, force) of a move -> Settling.

    ``force`` (N, 3) is what the robot puts on its frame, weight excluded, at times ``t``; the
    time counts from the end of that history until the frame's predicted envelope is below
    its settle_tolerance, and the residual is the worst mode's (frequency uncertainty
    included).  Without a frame, :func:`no_settling`.
    """
    frame = robot.frame
    if frame is None:
        return no_settling

    def settle(t, force):
        figures = frame_figures(frame, t, force)
        return Settling(float(figures['frame_settling_time']),
                        float(figures['frame_worst_residual_amplitude']))
    return settle


@dataclass(frozen=True)
class ArchMove:
    """One arch, its plans in order (rest to rest each), what it carries and what it leaves."""

    plans: tuple
    payload: float
    settling: Settling

    @property
    def motion_time(self):
        return float(sum(plan.duration for plan in self.plans))

    @property
    def peak_shaking_force(self):
        return max(plan.peak_shaking_force for plan in self.plans)

    @functools.cached_property
    def plan(self):
        """Return the arch as one Plan (see :func:`join_plans`)."""
        return join_plans(self.plans)


@dataclass(frozen=True)
class Stage:
    """A part of a cycle from ``start`` (s): a plan, or a wait at rest (``plan`` None)."""

    name: str
    start: float
    duration: float
    payload: float
    plan: object = None


@dataclass(frozen=True)
class Cycle:
    """
    One period of a pick-and-place cycle planned by ``row``, starting at the pick.

    ``carry`` goes from the pick to the place with the object, ``back`` returns empty;
    ``approach`` (or None) brings the robot from where it was to the pick, once.  A pick on
    a belt (planning/conveyor.py) is not at rest: ``wait`` and ``grip`` are the Plans of the
    tool riding with the object while the frame settles and while the gripper closes; a
    place on a belt too: ``place_wait`` and ``release``, the gripper opening.
    """

    row: str
    dwell: float
    max_shaking_force: float
    carry: ArchMove
    back: ArchMove
    approach: ArchMove = None
    budget: float = None  # N, the rigid-base budget its parts were planned to
    # N, peak force on the frame over two periods from rest, as a cell repeats them from the
    # place (pick_place_timeline); None without a frame
    frame_force: float = None
    wait: object = None
    grip: object = None
    place_wait: object = None
    release: object = None

    @property
    def motion_time(self):
        return self.carry.motion_time + self.back.motion_time

    @property
    def settle_time(self):
        return self.carry.settling.time + self.back.settling.time

    @property
    def cycle_time(self):
        return self.motion_time + self.settle_time + 2.0 * self.dwell

    @property
    def cycles_per_minute(self):
        return 60.0 / self.cycle_time

    @property
    def peak_shaking_force(self):
        return max(stage.plan.peak_shaking_force for stage in self.stages()
                   if stage.plan is not None)

    def timed_plans(self, periods=1):
        """Return (start, plan) of every move of ``periods`` periods, times from the pick."""
        return tuple((period * self.cycle_time + stage.start, stage.plan)
                     for period in range(periods) for stage in self.stages()
                     if stage.plan is not None)

    @property
    def pick_residual(self):
        """Residual amplitude of the frame on arrival at the pick (m), None without a frame."""
        return self.back.settling.residual

    @property
    def place_residual(self):
        return self.carry.settling.residual

    def stages(self):
        """Return the period as Stages: dwell, carry, settle, dwell, back, settle."""
        stages, clock = [], 0.0
        # the gripper holds the object from its closing at the pick to its opening at the place
        parts = (('dwell at pick', self.dwell, self.carry.payload, self.grip), self.carry,
                 ('settle at place', self.carry.settling.time, self.carry.payload,
                  self.place_wait),
                 ('dwell at place', self.dwell, 0.0, self.release), self.back,
                 ('settle at pick', self.back.settling.time, 0.0, self.wait))
        for part in parts:
            if isinstance(part, ArchMove):
                name = 'carry' if part is self.carry else 'back'
                entries = [(f'{name} {index + 1}', plan.duration, part.payload, plan)
                           for index, plan in enumerate(part.plans)]
            else:
                entries = [part]
            for name, duration, payload, plan in entries:
                stages.append(Stage(name, clock, float(duration), float(payload), plan))
                clock += duration
        return tuple(stages)

    def summary(self):
        """Return the row's scalar figures, JSON-ready."""
        return {'profile': self.row, 'motion_time': self.motion_time,
                'settle_time': self.settle_time, 'cycle_time': self.cycle_time,
                'cycles_per_minute': self.cycles_per_minute,
                'peak_shaking_force': self.peak_shaking_force,
                'peak_frame_force': self.frame_force,
                'pick_residual': self.pick_residual, 'place_residual': self.place_residual}


def plan_arch(robot, arch, payload, max_shaking_force, row='com_bangbang', rate=1000.0,
              clearance=CLEARANCE, settle=None, ringing=None):
    """
    Plan one arch by ``row`` carrying ``payload`` kg; ``settle`` as in plan_cycle.

    A row of FRAME_ROWS counts the ``ringing`` (a FrameState) that the frame starts with in
    the force on the frame; the other rows plan as from rest.
    """
    if row not in ROWS:
        raise PlanningError(f'unknown cycle row {row!r}; known: {", ".join(ROWS)}')
    if arch.moving and row not in BELT_ROWS:
        raise PlanningError(f'the {row} row plans picks at rest only; on a belt: '
                            f'{", ".join(BELT_ROWS)}')
    check_payload(robot, payload)
    extra = {'ringing': ringing} if row in FRAME_ROWS else {}
    plans = ROWS[row](robot, arch, payload, max_shaking_force, rate, clearance, **extra)
    settle = frame_settling(robot) if settle is None else settle
    joined = join_plans(plans)
    return ArchMove(plans, float(payload), settle(joined.t, joined.shaking_force))


def frame_force(frame, timed_plans, end, ringing=None):
    """
    Peak force (N) on ``frame`` of plans run at their start times, until ``end`` s.

    Between the plans the robot is at rest: its force steps to 0 after each (over
    LOAD_STEP) and the frame rings on; the peak is taken at the samples and halfway between
    them (frame_response.peak_frame_reaction).  ``timed_plans`` are (start s, Plan), in order; the
    frame starts at rest at 0, or in the FrameState ``ringing``.
    """
    return peak_frame_reaction(frame, *shaking_timeline(timed_plans, end), ringing)


def ringing_after(frame, timed_plans, end, ringing=None):
    """Return the FrameState of ``frame`` at ``end`` s after the plans of :func:`frame_force`."""
    t, force, _ = shaking_timeline(timed_plans, end)
    return modal_response(frame, t, force, ringing).end_state


def shaking_timeline(timed_plans, end):
    """Return the times t (N,), shaking force (N, 3) and moving mass (N,) of timed plans."""
    t, force, mass, clock = [], [], [], 0.0
    zero = np.zeros((2, 3))
    for start, plan in timed_plans:
        if start - clock > 2.0 * LOAD_STEP:
            t.append([clock + LOAD_STEP, start - LOAD_STEP])
            force.append(zero)
            mass.append(np.full(2, plan.moving_mass))
        t.append(start + plan.t)
        force.append(plan.shaking_force)
        mass.append(np.full(len(plan.t), plan.moving_mass))
        clock = start + plan.duration
    if end - clock > 2.0 * LOAD_STEP:
        t.append([clock + LOAD_STEP, end])
        force.append(zero)
        mass.append(mass[-1][:2])
    t = np.concatenate(t)
    keep = np.concatenate([np.diff(t) > 1e-9, [True]])  # where plans meet, the later sample
    return t[keep], np.concatenate(force)[keep], np.concatenate(mass)[keep]


def within_frame_budget(plan_at, max_shaking_force, on_frame=False, first=None):
    """
    Return ``plan_at(budget)`` at the largest budget whose frame force is within the budget.

    The budget is at most ``max_shaking_force`` (N), and the ``frame_force`` of what
    ``plan_at`` returns (None without a frame) at most ``max_shaking_force`` too.  A row that
    plans ``on_frame`` (FRAME_ROWS) keeps the budget on the frame itself, each arch from
    rest: only the ringing that one arch leaves into the next can add to it, and the budget
    is cut by the excess, until the force is within the budget + FRAME_MARGIN.  It tries
    ``first`` (N, default ``max_shaking_force``) first: requests alike need cuts alike.

    The frame's force grows about as the budget does: the search starts one step below the
    first excess in that ratio and ends in brentq, to BUDGET_TOLERANCE.  It can jump, where
    a move's timing steps and the frame's ringing meets the next move in another phase:
    brentq then ends at the jump, and the largest budget tried below it is the answer.
    """
    if on_frame:
        budget = max_shaking_force if first is None else min(first, max_shaking_force)
        for _ in range(MAX_TIGHTENINGS):
            planned = plan_at(budget)
            peak = planned.frame_force
            if peak is None or peak <= max_shaking_force * (1.0 + FRAME_MARGIN):
                return planned
            budget *= max_shaking_force / peak
        raise PlanningError(f'the force on the frame, {peak:.1f} N, stays above '
                            f'max_shaking_force = {max_shaking_force:g} N after '
                            f'{MAX_TIGHTENINGS} cuts of the budget')
    planned = {}
    tolerance = max_shaking_force * BUDGET_TOLERANCE

    def excess(budget):
        if budget not in planned:
            planned[budget] = plan_at(budget)
        peak = planned[budget].frame_force
        return 0.0 if peak is None else peak - max_shaking_force

    high = max_shaking_force
    if excess(high) <= tolerance:
        return planned[high]
    low = high
    while excess(low) > 0.0:
        low, high = low * max_shaking_force / (excess(low) + max_shaking_force), low
    brentq(excess, low, high, xtol=BUDGET_TOLERANCE * low)
    return planned[max(budget for budget in planned if excess(budget) <= tolerance)]


def plan_cycle(robot, pick, place, lift, object_mass, max_shaking_force, row='com_bangbang',
               dwell=DWELL, start=None, rate=1000.0, clearance=CLEARANCE, settle=None):
    """
    Plan the cycle pick -> place -> pick by ``row`` under ``max_shaking_force`` (N).

    The carry arch is planned with ``object_mass`` kg on the platform, the way back empty;
    with ``start`` (a platform position, m) an empty approach arch over the same lift brings
    the robot to the pick first.  ``settle`` (t, force) -> Settling predicts the frame's
    settling after an arch (default: :func:`frame_settling` of the robot).
    """
    arch = make_arch(robot, pick, place, lift)
    check_payload(robot, object_mass)
    dwell = 0.0 if dwell == 0 else as_positive('dwell', dwell)
    as_positive('clearance', clearance)
    force = as_positive('max_shaking_force', max_shaking_force)
    options = {'row': row, 'rate': rate, 'clearance': clearance, 'settle': settle}

    def cycle_at(budget):
        carry = plan_arch(robot, arch, object_mass, budget, **options)
        into_back = _ringing_into_next(robot.frame, carry, dwell)
        back = plan_arch(robot, arch.backwards(), 0.0, budget, **options, ringing=into_back)
        if row in FRAME_ROWS and robot.frame is not None:
            # each arch on the ringing the other leaves it, as the cycle repeats
            for _ in range(STEADY_ITERATIONS):
                into_carry = _ringing_into_next(robot.frame, back, dwell, into_back)
                carry = plan_arch(robot, arch, object_mass, budget, **options,
                                  ringing=into_carry)
                into_back = _ringing_into_next(robot.frame, carry, dwell, into_carry)
                back = plan_arch(robot, arch.backwards(), 0.0, budget, **options,
                                 ringing=into_back)
        cycle = Cycle(row, float(dwell), force, carry, back, budget=budget)
        if robot.frame is None:
            return cycle
        request = PickPlace(cycle.back, cycle.carry, cycle.dwell, object_mass)
        # from the ringing that a frame row planned the way back with: its steady state
        return replace(cycle, frame_force=frame_force(
            robot.frame, *pick_place_timeline(request),
            into_back if row in FRAME_ROWS else None))

    cycle = within_frame_budget(cycle_at, force, row in FRAME_ROWS)
    if start is not None and not np.allclose(start, arch.pick, rtol=0.0, atol=1e-9):
        cycle = replace(cycle, approach=plan_arch(robot, make_arch(robot, start, arch.pick, lift),
                                                  0.0, cycle.budget, **options))
    return cycle


def _ringing_into_next(frame, move, dwell, ringing=None):
    """Return the FrameState after ``move`` (an ArchMove), its settling and a dwell."""
    if frame is None:
        return None
    return ringing_after(frame, [(0.0, move.plan)],
                         move.motion_time + move.settling.time + dwell, ringing)


@dataclass(frozen=True)
class PickPlace:
    """
    One pick and place, as a cell asks for it: to the pick empty, then to the place carrying.

    Times count from the request's start: ``to_pick`` (None when the robot starts at the
    pick) runs first and the frame settles; the gripper closes (``attach_time``) and dwells;
    ``to_place`` carries the object and the frame settles; the gripper opens
    (``release_time``) and dwells.  The next request starts at ``duration``, from the place.
    Its budget holds on the frame when the cell makes it twice in a row from rest, or, by a
    row of FRAME_ROWS, once from the ``ringing`` (a FrameState) that the frame starts with.
    A pick on a belt (planning/conveyor.py) waits ``lead`` s at the start, for the object to
    come where the arch meets it, and ``wait`` and ``grip`` are the Plans of the tool riding
    with it while the frame settles and while the gripper closes; on a place on a belt,
    ``place_wait`` and ``release`` while the frame settles and while it opens.
    """

    to_pick: ArchMove
    to_place: ArchMove
    dwell: float
    object_mass: float
    budget: float = None  # N, the budget its moves were planned to
    frame_force: float = None  # N, peak force on the frame (see above), None without one
    ringing: object = None  # the FrameState it starts with, None: at rest
    lead: float = 0.0
    wait: object = None
    grip: object = None
    place_wait: object = None
    release: object = None

    def ringing_at_end(self, frame):
        """Return the FrameState at ``duration``: what the next request starts with."""
        return ringing_after(frame, *pick_place_timeline(self, 1), self.ringing)

    @property
    def arrival_time(self):
        """When the tool comes to the pick; on a belt, meets its object there, moving."""
        return self.lead + (0.0 if self.to_pick is None else self.to_pick.motion_time)

    @property
    def attach_time(self):
        if self.to_pick is None:
            return self.lead
        return self.arrival_time + self.to_pick.settling.time

    @property
    def to_place_start(self):
        return self.attach_time + self.dwell

    @property
    def release_time(self):
        return self.to_place_start + self.to_place.motion_time + self.to_place.settling.time

    @property
    def duration(self):
        return self.release_time + self.dwell

    @property
    def moves(self):
        """Return (name, start, ArchMove) of the moves in order."""
        moves = (('to pick', self.lead, self.to_pick), ('to place', self.to_place_start,
                                                        self.to_place))
        return tuple(move for move in moves if move[2] is not None)

    @property
    def trajectories(self):
        """
        Return (name, start, Plan, payload) of each trajectory for the robot, in order.

        Each move at rest to rest; on a belt the arch onto the object, the rides, the carry
        (and the rides on a place's belt) as one, since they meet moving.
        """
        if self.grip is None:
            return tuple((name, start, move.plan, move.payload)
                         for name, start, move in self.moves)
        return (('to pick and place', self.lead,
                 join_plans([plan for _, plan in self.timed_plans]), self.to_pick.payload),)

    @property
    def timed_plans(self):
        """Return (start, Plan) of the moves and the rides on a belt, in order."""
        rides = (() if self.wait is None else ((self.attach_time - self.wait.duration,
                                                self.wait),)) + \
            (() if self.grip is None else ((self.attach_time, self.grip),)) + \
            (() if self.place_wait is None else ((self.release_time - self.place_wait.duration,
                                                  self.place_wait),)) + \
            (() if self.release is None else ((self.release_time, self.release),))
        return tuple(sorted([(start, move.plan) for _, start, move in self.moves] + list(rides),
                            key=lambda timed: timed[0]))

    @property
    def peak_shaking_force(self):
        return max(move.peak_shaking_force for _, _, move in self.moves)


def pick_place_timeline(request, repeats=2):
    """Return (start, Plan) of the moves of ``request`` made ``repeats`` times, and the end."""
    return ([(repeat * request.duration + start, plan) for repeat in range(repeats)
             for start, plan in request.timed_plans], repeats * request.duration)


def plan_pick_place(robot, start, pick, place, lift, object_mass, max_shaking_force,
                    row='com_bangbang', payload=0.0, dwell=DWELL, rate=1000.0,
                    clearance=CLEARANCE, settle=None, ringing=None):
    """
    Plan one pick and place from the platform position ``start`` (m) by ``row``.

    Both arches go over ``lift`` (m) under ``max_shaking_force`` (N); the robot carries
    ``payload`` kg throughout (its tool) and the object's ``object_mass`` kg on top of it
    from the pick to the place.  A row of FRAME_ROWS counts the ``ringing`` (a FrameState)
    that the frame starts with, as the request before it left it (PickPlace.ringing_at_end).
    Refuses (PlanningError, RobotDescriptionError) what :func:`make_arch` and
    :func:`check_payload` refuse, for both arches and both masses.
    """
    arch = make_arch(robot, pick, place, lift)
    for name, mass in (('object_mass', object_mass), ('payload', payload),
                       ('payload + object_mass', payload + object_mass)):
        try:
            check_payload(robot, mass)
        except RobotDescriptionError as error:
            raise PlanningError(f'{name}: {error}') from None
    dwell = 0.0 if dwell == 0 else as_positive('dwell', dwell)
    force = as_positive('max_shaking_force', max_shaking_force)
    options = {'row': row, 'rate': rate, 'clearance': as_positive('clearance', clearance),
               'settle': settle}
    start = as_point('start', start)
    approach = None
    if not np.allclose(start, arch.pick, rtol=0.0, atol=1e-9):
        approach = make_arch(robot, start, arch.pick, lift)

    on_frame = row in FRAME_ROWS and robot.frame is not None
    ringing = ringing if on_frame else None

    def request_at(budget):
        to_pick = None if approach is None else plan_arch(robot, approach, payload, budget,
                                                          **options, ringing=ringing)
        into_place = ringing if to_pick is None else _ringing_into_next(robot.frame, to_pick,
                                                                        dwell, ringing)
        request = PickPlace(to_pick, plan_arch(robot, arch, payload + object_mass, budget,
                                               **options, ringing=into_place),
                            float(dwell), float(object_mass), budget, ringing=ringing)
        if robot.frame is None:
            return request
        return replace(request, frame_force=frame_force(
            robot.frame, *pick_place_timeline(request, 1 if on_frame else 2), ringing))

    return within_frame_budget(request_at, force, row in FRAME_ROWS)
