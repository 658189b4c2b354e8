"""
Pick-and-place cycles with the pick on a moving belt: meet the object, ride with it, carry it.

The object rides a belt at a horizontal velocity v.  The way back from the place meets it at
the pick point moving with it (an arch that ends at v, planning/com_arch.py); the tool then
rides with the object while the frame settles (a row that leaves it ringing waits so) and
while the gripper closes; the carry leaves from where the object has got to, at v, for the
place.  In the steady cycle every object is met at the same point: the camera's objects
come one a cycle.  The riding tool's CoM is not exactly at constant velocity: its small
force counts in the force on the frame like every move's.

The anchor row ``ruckig_conveyor`` (jerk_limited.ruckig_conveyor_arch) is what a controller
with a target velocity runs, the frame left to settle while the tool rides.
"""

from dataclasses import replace

from delta_balance.model.description import check_payload
from delta_balance.planning.arch import belt_velocity, make_arch
from delta_balance.planning.pick_place import (CLEARANCE, Cycle, DWELL, frame_force, FRAME_ROWS,
                                               plan_arch, ringing_after, STEADY_ITERATIONS,
                                               within_frame_budget)
from delta_balance.planning.planner import plan_platform_path
from delta_balance.planning.sampling import as_positive, PlanningError, sample_times
import numpy as np


RIDING = 'riding'
"""The profile of the Plans of the tool riding with an object on a belt."""


def riding_plan(robot, start, velocity, duration, payload, rate=1000.0):
    """Return the Plan of the platform riding from ``start`` at ``velocity`` for ``duration`` s."""
    t = sample_times(duration, rate)
    return plan_platform_path(robot, t, start + np.outer(t, velocity),
                              np.tile(velocity, (len(t), 1)), np.zeros((len(t), 3)), payload,
                              RIDING)


def plan_conveyor_cycle(robot, pick, place, lift, object_mass, max_shaking_force, velocity,
                        row='com_arch', dwell=DWELL, rate=1000.0, clearance=CLEARANCE):
    """
    Plan the steady cycle with its pick on a belt at ``velocity`` (m/s): a Cycle.

    The tool meets each object at ``pick`` (m) and rides with it for the frame's settling
    and the ``dwell``; ``place`` is at rest.  Arches over ``lift`` by ``row`` (one of
    pick_place.BELT_ROWS), the budget ``max_shaking_force`` (N) on the frame as plan_cycle
    holds it.  Refuses a belt velocity that is not level and finite, and a ride that leaves
    the workspace or breaks a joint limit.
    """
    velocity = belt_velocity('belt velocity', velocity)
    back_arch = make_arch(robot, place, pick, lift, None, velocity)
    check_payload(robot, object_mass)
    dwell = as_positive('dwell', dwell)
    force = as_positive('max_shaking_force', max_shaking_force)
    options = {'row': row, 'rate': rate, 'clearance': as_positive('clearance', clearance)}
    frame, on_frame = robot.frame, row in FRAME_ROWS and robot.frame is not None

    def cycle_at(budget):
        into_back = None
        for _ in range(1 + STEADY_ITERATIONS if on_frame else 1):
            back = plan_arch(robot, back_arch, 0.0, budget, **options,
                             ringing=into_back if on_frame else None)
            settle = back.settling.time
            wait = riding_plan(robot, pick, velocity, settle, 0.0, rate) if settle > 0 else None
            grip = riding_plan(robot, pick + settle * velocity, velocity, dwell, object_mass,
                               rate)
            leave = grip.platform_positions[-1]
            rides = [(0.0, back.plan)] + [(back.motion_time + start, plan) for start, plan in
                                          ((0.0, wait), (settle, grip)) if plan is not None]
            into_carry = None if frame is None else ringing_after(
                frame, rides, back.motion_time + settle + dwell, into_back)
            carry = plan_arch(robot, make_arch(robot, leave, place, lift, velocity, None),
                              object_mass, budget, **options,
                              ringing=into_carry if on_frame else None)
            if frame is not None:
                into_back = ringing_after(frame, [(0.0, carry.plan)], carry.motion_time
                                          + carry.settling.time + dwell, into_carry)
        cycle = Cycle(row, float(dwell), force, carry, back, budget=budget, wait=wait,
                      grip=grip)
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
