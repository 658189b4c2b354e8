"""
Pick-and-place cycles with the pick on a moving belt: meet the object, ride with it, carry it.

The object rides a belt at a horizontal velocity v.  The way back from the place meets it at
the pick point moving with it (an arch that ends at v, planning/com_arch.py); the tool then
rides with the object while the frame settles (a row that leaves it ringing waits so) and
while the gripper closes; the carry leaves from where the object has got to, at v, for the
place.  In the steady cycle every object is met at the same point: the camera's objects
come one a cycle.  The riding tool's CoM is not exactly at constant velocity: its small
force counts in the force on the frame like every move's.

The anchor rows ``ruckig_conveyor`` and ``ruckig_ei_conveyor`` (shaped_rows) are what a
controller with a target velocity runs, the frame left to settle while the tool rides.

A cell's new pick off a belt (:func:`plan_belt_pick_place`) meets the object where the belt
brings it; :func:`belt_objects` draws a camera's objects for a cell controller.
"""

from dataclasses import replace

from delta_balance.model.description import check_payload
from delta_balance.model.frame_response import free_response
from delta_balance.model.kinematics import (inverse_kinematics, joint_rates, leg_geometry,
                                            UnreachableError)
from delta_balance.planning.arch import belt_velocity, make_arch
from delta_balance.planning.pick_place import (CLEARANCE, Cycle, DWELL, frame_force, FRAME_ROWS,
                                               pick_place_timeline, PickPlace, plan_arch,
                                               ringing_after, STEADY_ITERATIONS,
                                               within_frame_budget)
from delta_balance.planning.planner import plan_platform_path
from delta_balance.planning.sampling import as_point, as_positive, PlanningError, sample_times
from delta_balance.planning.shaped_arch import keep_latest
import numpy as np

INTERCEPT_MARGIN = 0.01
"""
The arch onto a moving object is aimed this fraction past its guessed duration, and waits at
its start for what it is shorter: a guess a little short would otherwise plan it again.
"""
MAX_AIMS = 4
"""Arches aimed at a moving object, each at the last one's duration, before it is refused."""
MAX_PLACE_AIMS, PLACE_TOLERANCE = 8, 2e-5
"""
Carries aimed at a place on a belt, each at the last one's duration, until the place is
within PLACE_TOLERANCE (m) of where the carry ends.
"""
LEAD_TOLERANCE = 5e-4
"""
s: an arch onto a moving object on a ringing frame is aimed again if its wait at the start
is off the one it was planned on by more (the ringing's phase at its start, 11 deg at 60 Hz).
"""
COLUMN_MARGIN = 0.1
"""
s an object is in reach before the tool meets it and after the tool leaves it, at the least
(and ``clearance`` in): the arches' columns follow it, some 50 ms each way.
"""
WINDOW_HORIZON = 10.0
"""s after the request's start over which the object's way out of reach is looked for."""
WINDOW_RESOLUTION = 1e-3
"""s: how closely the instant the object leaves the reach is found."""
RIDING = 'riding'
"""The profile of the Plans of the tool riding with an object on a belt."""
MAX_PLACE_RIDES, PLACE_RIDE_GROWTH = 12, 1.1
"""
Ways back from a place on a belt planned, each after a ride there longer by at least this
factor, for the frame's settling to fit in it.
"""


def riding_plan(robot, start, velocity, duration, payload, rate=1000.0):
    """Return the Plan of the platform riding from ``start`` at ``velocity`` for ``duration`` s."""
    t = sample_times(duration, rate)
    return plan_platform_path(robot, t, start + np.outer(t, velocity),
                              np.tile(velocity, (len(t), 1)), np.zeros((len(t), 3)), payload,
                              RIDING)


def ride(robot, meet, velocity, settle, dwell, waiting, dwelling, rate):
    """
    Return the Plans of the tool riding a belt from ``meet`` (m): (wait, dwell).

    ``wait`` (None if ``settle`` is 0) while the frame settles, carrying ``waiting`` kg;
    then over the ``dwell`` as the gripper closes on the object or opens, ``dwelling`` kg.
    """
    wait = riding_plan(robot, meet, velocity, settle, waiting, rate) if settle > 0 else None
    return wait, riding_plan(robot, meet + settle * velocity, velocity, dwell, dwelling, rate)


def _arch_and_rides(arch_start, arch, settle, wait, grip):
    """Return (start s, Plan) of an arch from ``arch_start`` s and of the rides after it."""
    meet = arch_start + arch.duration
    return [(arch_start, arch)] + ([] if wait is None else [(meet, wait)]) + \
        [(meet + settle, grip)]


def plan_conveyor_cycle(robot, pick, place, lift, object_mass, max_shaking_force, velocity,
                        row='com_arch', dwell=DWELL, rate=1000.0, clearance=CLEARANCE,
                        place_velocity=None):
    """
    Plan the steady cycle with its pick on a belt at ``velocity`` (m/s): a Cycle.

    The tool meets each object at ``pick`` (m) and rides with it for the frame's settling
    and the ``dwell``; ``place`` is at rest, or on a second belt at ``place_velocity``, where
    the tool sets the object down moving with it and rides the same way.  Arches over
    ``lift`` by ``row`` (one of pick_place.BELT_ROWS), the budget ``max_shaking_force`` (N)
    on the frame as plan_cycle holds it.  Refuses a belt velocity that is not level and
    finite, and a ride that leaves the workspace or breaks a joint limit.
    """
    velocity = belt_velocity('belt velocity', velocity)
    place_velocity = belt_velocity('place belt velocity', np.zeros(3) if place_velocity is None
                                   else place_velocity)
    check_payload(robot, object_mass)
    dwell = as_positive('dwell', dwell)
    force = as_positive('max_shaking_force', max_shaking_force)
    options = {'row': row, 'rate': rate, 'clearance': as_positive('clearance', clearance)}
    frame, on_frame = robot.frame, row in FRAME_ROWS and robot.frame is not None
    moving_place = bool(place_velocity.any())

    def cycle_at(budget):
        # The way back leaves the place where the ride there ends, which needs the carry's
        # settling: planned again, riding longer each time, until the frame settles in it.
        into_back, place_settle = None, 0.0
        for iteration in range(MAX_PLACE_RIDES):
            back = plan_arch(robot, make_arch(robot, place + (place_settle + dwell)
                                              * place_velocity, pick, lift, place_velocity,
                                              velocity),
                             0.0, budget, **options, ringing=into_back if on_frame else None)
            settle = back.settling.time
            wait, grip = ride(robot, pick, velocity, settle, dwell, 0.0, object_mass, rate)
            into_carry = None if frame is None else ringing_after(
                frame, _arch_and_rides(0.0, back.plan, settle, wait, grip),
                back.motion_time + settle + dwell, into_back)
            carry = plan_arch(robot, make_arch(robot, grip.platform_positions[-1], place, lift,
                                               velocity, place_velocity),
                              object_mass, budget, **options,
                              ringing=into_carry if on_frame else None)
            settled = carry.settling.time <= place_settle or not moving_place
            if moving_place:
                place_settle = place_settle if settled else max(
                    carry.settling.time, PLACE_RIDE_GROWTH * place_settle)
                carry = replace(carry, settling=replace(carry.settling, time=place_settle))
            place_wait, release = ride(robot, place, place_velocity, place_settle, dwell,
                                       object_mass, 0.0, rate) if moving_place else (None, None)
            if frame is not None:
                into_back = ringing_after(
                    frame, _arch_and_rides(0.0, carry.plan, place_settle, place_wait, release)
                    if moving_place else [(0.0, carry.plan)],
                    carry.motion_time + carry.settling.time + dwell, into_carry)
            if settled and iteration >= (STEADY_ITERATIONS if on_frame else 0):
                break
        else:
            raise PlanningError(f'the frame settles longer at the place on its belt each time '
                                f'the way back is planned: last {place_settle:.4f} s')
        cycle = Cycle(row, float(dwell), force, carry, back, budget=budget, wait=wait,
                      grip=grip, place_wait=place_wait, release=release)
        if frame is None:
            return cycle
        periods = 1 if on_frame else 2
        return replace(cycle, frame_force=frame_force(
            frame, from_the_place(cycle, periods), periods * cycle.cycle_time,
            into_back if on_frame else None))

    try:
        return within_frame_budget(cycle_at, force, on_frame)
    except PlanningError as error:
        raise PlanningError(f'the cycle with its pick on a belt at {velocity.tolist()} m/s: '
                            f'{error}') from None


def from_the_place(cycle, periods=1):
    """Return (start, Plan) of ``periods`` periods of ``cycle`` from the way back's start."""
    stages = cycle.stages()
    back = next(index for index, stage in enumerate(stages) if stage.name.startswith('back'))
    start = stages[back].start
    order = stages[back:] + tuple(replace(stage, start=stage.start + cycle.cycle_time)
                                  for stage in stages[:back])
    return [(period * cycle.cycle_time + stage.start - start, stage.plan)
            for period in range(periods) for stage in order if stage.plan is not None]


BELT_WIDTH = 0.12
"""m across the belt over which a camera finds its objects, about the belt's line."""


def belt_objects(count, seed, pick, velocity, spacing, look, first=0.0):
    """
    Return ``count`` objects of a belt as a camera sees them: (seen at s, position m) each.

    The belt runs at ``velocity`` (m/s) through ``pick``; object k crosses the line across
    the belt at ``pick`` at ``first`` + k ``spacing`` s, uniformly anywhere across the belt
    (BELT_WIDTH), and the camera sees it ``look`` s before, upstream.  The same ``seed``
    draws the same objects.
    """
    velocity = belt_velocity('belt velocity', velocity)
    speed = float(np.linalg.norm(velocity))
    if speed == 0.0:
        raise PlanningError('a belt at rest brings no objects')
    across = np.cross([0.0, 0.0, 1.0], velocity / speed)
    offsets = np.random.default_rng(seed).uniform(-0.5, 0.5, count) * BELT_WIDTH
    crossings = first + spacing * np.arange(count)
    return [(float(crossing - look), np.asarray(pick, dtype=float) + offset * across
             - look * velocity) for crossing, offset in zip(crossings, offsets)]


_LAST_ARRIVALS = {}
"""The duration of the last arch onto a belt by row and payload: the next one's guess."""
_LAST_CUTS = {}
"""
The share of the budget that the last request off a belt on a ringing frame kept, by row and
payload: the next such tries it, CUT_RISE more, first (the ringing cuts alike requests alike).
"""
CUT_RISE = 0.005


def plan_belt_pick_place(robot, start, pick, velocity, place, lift, object_mass,
                         max_shaking_force, row='com_arch', payload=0.0, dwell=DWELL,
                         rate=1000.0, clearance=CLEARANCE, ringing=None, guess=None,
                         place_velocity=None):
    """
    Plan one pick and place of an object riding a belt at ``velocity`` (m/s): a PickPlace.

    The robot is at rest at ``start`` and the object at ``pick`` at the request's start
    (t = 0).  The arch to it (``row``, of pick_place.BELT_ROWS) meets it at t_p = lead + T,
    T its duration to where the object is at t_p: aimed INTERCEPT_MARGIN past a guess of T
    (``guess`` s; default, the last such arch's by ``row`` with ``payload``, else the arch
    to where the object is at 0), it waits lead >= 0 first, and one that comes out longer
    is aimed again at its own duration.  An object not yet in reach (a camera sees it
    upstream) is met COLUMN_MARGIN after it is, and ``clearance`` in (com_arch's column
    about it).  The tool rides with the object while the frame settles and the gripper
    closes (:func:`ride`), then carries it to ``place``.  A place on a second belt at
    ``place_velocity`` is at ``place`` at t = 0: the carry sets the object down where that
    belt has brought the place (:func:`_onto_place`), moving with it, and the tool rides
    with it while the frame settles and the gripper opens; the request ends so, moving.
    ``payload``, ``ringing`` and the budget as in plan_pick_place.
    Refuses a belt faster than the joints can ride with at the pick, and ``missed: ...``
    where the ride would leave the robot's reach, saying when the object leaves it.
    """
    place_velocity = belt_velocity('place belt velocity', np.zeros(3) if place_velocity is None
                                   else place_velocity)
    velocity = belt_velocity('belt velocity', velocity)
    start, pick = as_point('start', start), as_point('pick', pick)
    check_belt_speed(robot, pick, velocity)
    force = as_positive('max_shaking_force', max_shaking_force)
    dwell = as_positive('dwell', dwell)
    options = {'row': row, 'rate': rate, 'clearance': as_positive('clearance', clearance)}
    frame, on_frame = robot.frame, row in FRAME_ROWS and robot.frame is not None
    ringing = ringing if on_frame else None

    entry = _entry_time(robot, pick, velocity)
    if entry > 0.0:
        entry += COLUMN_MARGIN + options['clearance'] / np.linalg.norm(velocity)

    key = (row, round(float(payload), 6))

    def request_at(budget):
        aim, to_pick = _LAST_ARRIVALS.get(key) if guess is None else guess, None
        for _ in range(MAX_AIMS):
            target = max(entry, 0.0 if aim is None else aim * (1.0 + INTERCEPT_MARGIN))
            meet = pick + target * velocity
            _check_in_reach(robot, pick, velocity, entry, target, target)
            # the arch starts after the wait, on the ringing as the wait leaves it
            wait = target - (0.0 if aim is None else aim)
            to_pick = plan_arch(robot, make_arch(robot, start, meet, lift, None, velocity),
                                payload, budget, **options,
                                ringing=_rung(frame, ringing, wait))
            if not velocity.any():  # a belt at rest: the object waits where it is
                target = to_pick.motion_time
                break
            lead = target - to_pick.motion_time
            if aim is not None and lead >= 0.0 and (
                    ringing is None or abs(lead - wait) <= LEAD_TOLERANCE):
                break
            aim = to_pick.motion_time
        else:
            if lead < 0.0:
                raise PlanningError(f'the arch onto the object on the belt, aimed {MAX_AIMS} '
                                    f'times, came out longer each time: last {aim:.4f} s')
        settle = to_pick.settling.time
        _check_in_reach(robot, pick, velocity, entry, target, target + settle + dwell
                        + COLUMN_MARGIN)
        wait, grip = ride(robot, meet, velocity, settle, dwell, payload, payload + object_mass,
                          rate)
        lead = target - to_pick.motion_time
        keep_latest(_LAST_ARRIVALS, key, to_pick.motion_time)
        into_place = None if frame is None else ringing_after(
            frame, _arch_and_rides(lead, to_pick.plan, settle, wait, grip),
            target + settle + dwell, ringing)
        to_place, spot = _onto_place(
            robot, grip.platform_positions[-1], velocity, target + settle + dwell, place,
            place_velocity, lambda arch: plan_arch(robot, arch, payload + object_mass, budget,
                                                   **options,
                                                   ringing=into_place if on_frame else None),
            lift)
        place_wait, release = ride(robot, spot, place_velocity, to_place.settling.time, dwell,
                                   payload + object_mass, payload, rate) \
            if place_velocity.any() else (None, None)
        request = PickPlace(to_pick, to_place, float(dwell), float(object_mass), budget,
                            ringing=ringing, lead=lead, wait=wait, grip=grip,
                            place_wait=place_wait, release=release)
        if frame is None:
            return request
        return replace(request, frame_force=frame_force(
            frame, *pick_place_timeline(request, 1 if on_frame else 2), ringing))

    if ringing is None:
        return within_frame_budget(request_at, force, on_frame)
    request = within_frame_budget(request_at, force, on_frame,
                                  first=force * _LAST_CUTS.get(key, 1.0) * (1.0 + CUT_RISE))
    keep_latest(_LAST_CUTS, key, request.budget / force)
    return request


def _onto_place(robot, leave, velocity, leave_time, place, place_velocity, plan, lift):
    """
    Return the carry, an ArchMove by ``plan(arch)``, and the place's spot where it ends (m).

    The carry leaves ``leave`` (m) at ``leave_time`` s, moving at ``velocity``.  A place on
    a belt at ``place_velocity`` is at ``place`` at 0: the carry is aimed where the belt has
    brought it when the carry ends, again at each carry's duration until that is within
    PLACE_TOLERANCE of the aim along the belt.
    """
    if not place_velocity.any():
        return plan(make_arch(robot, leave, place, lift, velocity, None)), place
    speed, aim = float(np.linalg.norm(place_velocity)), 0.0
    for _ in range(MAX_PLACE_AIMS):
        spot = place + (leave_time + aim) * place_velocity
        carry = plan(make_arch(robot, leave, spot, lift, velocity, place_velocity))
        off = abs(carry.motion_time - aim) * speed  # m along the belt from the place
        if off <= PLACE_TOLERANCE:
            return carry, spot
        aim = carry.motion_time
    raise PlanningError(f'the carry onto the place on its belt, aimed {MAX_PLACE_AIMS} times, '
                        f'still ends {1e3 * off:.3f} mm off it')


def _rung(frame, ringing, wait):
    """Return the FrameState ``ringing`` after ``wait`` s of free vibration (None: none)."""
    if ringing is None or wait <= 0.0:
        return ringing
    return free_response(frame, [0.0, wait], ringing).end_state


def check_belt_speed(robot, pick, velocity):
    """
    Refuse a belt whose ride at ``pick`` (m) needs a joint faster than its velocity_max.

    Out of reach there, nothing is refused: the object's window in reach is checked apart.
    """
    pick, velocity = as_point('pick', pick), belt_velocity('belt velocity', velocity)
    try:
        alpha = inverse_kinematics(robot, pick[None])
    except UnreachableError:
        return  # out of reach here: the object's window says when it is in reach
    legs = leg_geometry(robot, pick[None], alpha)
    rates = np.abs(joint_rates(legs, velocity[None], np.zeros((1, 3)))[0][0])
    joint = int(np.argmax(rates))
    if rates[joint] > robot.velocity_max:
        raise PlanningError(
            f'the belt at {velocity.tolist()} m/s is too fast to ride with: at '
            f'{np.round(pick, 4).tolist()} m {robot.joint_names[joint]} would turn at '
            f'{rates[joint]:.2f} rad/s, above joints.velocity_max = {robot.velocity_max:g} rad/s')


def _check_in_reach(robot, pick, velocity, since, first, last):
    """
    Refuse (``missed: ...``) the object on its belt out of reach between two instants, s.

    It is in reach at ``since``: the refusal says when it leaves it.
    """
    times = np.linspace(first, last, max(2, round((last - first) / WINDOW_RESOLUTION) + 1))
    if _reachable(robot, pick, velocity, times):
        return
    low = since
    high = next(t for t in times if not _reachable(robot, pick, velocity, [t]))
    while high - low > WINDOW_RESOLUTION:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _reachable(robot, pick, velocity, [middle]) else \
            (low, middle)
    needed = f'the arch would meet it at {first:.3f} s' if last == first else \
        f'the tool would ride with it from {first:.3f} to {last:.3f} s'
    raise PlanningError(f"missed: the object leaves the reach {low:.3f} s after the request's "
                        f'start, at {np.round(pick + low * velocity, 4).tolist()} m; {needed}')


def _entry_time(robot, pick, velocity):
    """Return the first instant, s from 0, at which the object is in reach; or refuse it."""
    if _reachable(robot, pick, velocity, [0.0]):
        return 0.0
    steps = np.arange(WINDOW_RESOLUTION, WINDOW_HORIZON, 10.0 * WINDOW_RESOLUTION)
    inside = next((t for t in steps if _reachable(robot, pick, velocity, [t])), None)
    if inside is None:
        raise PlanningError(f'missed: the object at {np.round(pick, 6).tolist()} m moving at '
                            f'{velocity.tolist()} m/s is out of reach over the next '
                            f'{WINDOW_HORIZON:g} s')
    low, high = inside - 10.0 * WINDOW_RESOLUTION, inside
    while high - low > WINDOW_RESOLUTION:
        middle = 0.5 * (low + high)
        low, high = (low, middle) if _reachable(robot, pick, velocity, [middle]) else \
            (middle, high)
    return high


def _reachable(robot, pick, velocity, times):
    """Whether the object, at ``pick`` at 0 on its belt, is in reach at every one of ``times``."""
    points = pick + np.outer(times, velocity)
    try:
        alpha = inverse_kinematics(robot, points)
    except UnreachableError:
        return False
    return bool(np.all((alpha >= robot.position_min) & (alpha <= robot.position_max)))
