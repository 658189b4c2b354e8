"""
simulate_cycle(): one period of a pick-and-place cycle on the simulated robot.

The servo follows the cycle's stages joined into one joint trajectory; the object is put on
the platform (DeltaSim.set_payload) when the carry starts and taken off when the way back
starts, as planned.  The shaking force is the measured base force minus the weight of what
rides at that step.  On arrival at the place and at the pick the run measures how long the
platform takes to stay within ARRIVAL_TOLERANCE of its target and, on a compliant frame, the
residual vibration: the measured cycle time waits for whichever is later, the plan's
settling or the platform.
"""

from dataclasses import dataclass, replace
import math

from delta_balance.model.description import GRAVITY
from delta_balance.model.dynamics import peak_magnitude
from delta_balance.planning.conveyor import RIDING
from delta_balance.planning.trajectory import make_trajectory
from delta_balance.sim.frame import FrameMotion, FREE_AFTER_STEPS
from delta_balance.sim.run import SETTLE_TIME
from delta_balance.sim.simulator import DeltaSim
import numpy as np

ARRIVAL_TOLERANCE = 1e-4  # m: the platform is steady at a pick or place within this
ARRIVAL_TAIL = 0.01  # s simulated past the cycle: the frame's free vibration on arrival


@dataclass(frozen=True)
class Arrival:
    """
    What the simulator saw on arrival at ``name`` ('place', 'pick'), times from the period start.

    ``steady_after`` (s after the planned arrival) is when the platform stays within
    ARRIVAL_TOLERANCE of its target; ``residual`` the frame's worst mode amplitude (m, None
    on the force plate).
    """

    name: str
    time: float
    steady_after: float
    residual: float = None


@dataclass(frozen=True)
class CycleRun:
    """
    A simulated cycle period, one row per servo step at times ``t`` (s from the pick).

    ``shaking_force`` (N, 3), N; ``payloads`` (N,), kg, what the platform carried.  On a
    belt, ``pick_errors`` are the tool's from its object as the gripper closes: position
    (m) and velocity (m/s); None at rest.  ``joint_positions`` (N, 3), rad, for pictures.
    """

    cycle: object
    t: np.ndarray
    shaking_force: np.ndarray
    payloads: np.ndarray
    arrivals: tuple
    pick_errors: tuple = None
    joint_positions: np.ndarray = None

    @property
    def peak_shaking_force(self):
        return peak_magnitude(self.shaking_force)

    @property
    def cycle_time(self):
        """Return the planned cycle time, each settling wait as long as the platform needed."""
        waits = {'place': self.cycle.carry.settling.time, 'pick': self.cycle.back.settling.time}
        return self.cycle.cycle_time + sum(max(0.0, arrival.steady_after - waits[arrival.name])
                                           for arrival in self.arrivals)

    @property
    def worst_residual(self):
        """Largest frame residual on arrival (m), None on the force plate."""
        residuals = [arrival.residual for arrival in self.arrivals if arrival.residual is not None]
        return max(residuals) if residuals else None


def simulate_cycle(robot, cycle, rate=1000.0, frame=None, periods=1):
    """
    Run ``periods`` periods of ``cycle`` from the pick, at rest, on ``robot``: the last one's.

    The run's force, times (from the last period's start) and arrivals are those of the last
    period: with two, the steady cycle on the frame's ringing, as a cell repeats it.  See
    the module doc.
    """
    stages = tuple(replace(stage, start=stage.start + period * cycle.cycle_time)
                   for period in range(periods) for stage in cycle.stages())
    first = cycle.stages()[0]
    if first.plan is not None:  # riding with the next object on a belt: on into the tail
        stages += (replace(first, start=first.start + periods * cycle.cycle_time),)
    trajectory = _joint_trajectory(robot, stages)
    steps = math.ceil((periods * cycle.cycle_time + ARRIVAL_TAIL) * rate - 1e-9)
    commands = trajectory.sample(np.arange(steps + 1) / rate)[0]
    velocity_commands = np.diff(commands, axis=0) * rate
    loads = {}
    for stage in stages:  # the payload changes at the start of a stage, at rest
        loads[round(stage.start * rate)] = stage.payload  # of empty stages, the last one
    forces, platform, displacements, payloads, joints = [], [], [], [], []
    with DeltaSim(robot, payload=stages[0].payload, rate=rate, frame=frame) as sim:
        sim.reset(commands[0])
        for _ in range(max(1, round(SETTLE_TIME * rate))):
            state = sim.step(commands[0], np.zeros(3))
        for step, (position, velocity) in enumerate(zip(commands[:-1], velocity_commands)):
            if loads.get(step, sim.payload) != sim.payload:
                sim.set_payload(loads[step])
            state = sim.step(position, velocity)
            forces.append(state.base_force - sim.link_masses.sum() * GRAVITY)
            payloads.append(sim.payload)
            platform.append(state.platform_position)
            joints.append(state.joint_positions)
            displacements.append(state.frame_displacement)
        modes = None if sim.frame is None else sim.frame.modes
    last = round((periods - 1) * cycle.cycle_time * rate)
    t = np.arange(steps - last) / rate
    arrivals = tuple(_arrival(name, stages, np.array(platform), np.array(displacements), modes,
                              rate)
                     for name in ('place', 'pick'))
    arrivals = tuple(replace(arrival, time=arrival.time - last / rate) for arrival in arrivals)
    offsets = 0.0 if modes is None else np.array(displacements) @ np.array(
        [mode.direction for mode in modes])
    return CycleRun(cycle, t, np.array(forces)[last:], np.array(payloads)[last:], arrivals,
                    _pick_errors(stages, np.array(platform) - offsets, rate),
                    np.array(joints)[last:])


def _joint_trajectory(robot, stages):
    """Join the moves of ``stages`` into one joint trajectory, at rest between them."""
    times, columns = [], [[], [], []]
    for stage in stages:
        if stage.plan is None:
            continue
        plan = stage.plan
        accelerations = plan.joint_accelerations.copy()
        accelerations[[0, -1]] = 0.0  # rest points: a wait between moves holds still
        first = 1 if times and abs(times[-1][-1] - stage.start) < 1e-12 else 0
        times.append(stage.start + plan.t[first:])
        for column, values in zip(columns, (plan.joint_positions, plan.joint_velocities,
                                            accelerations)):
            column.append(values[first:])
    return make_trajectory(robot, robot.joint_names, np.concatenate(times),
                           *(np.concatenate(column) for column in columns))


def _arrival(name, stages, platform, displacements, modes, rate):
    """Measure the arrival at ``name`` between the end of its move and the next move."""
    move = 'carry' if name == 'place' else 'back'
    moves = [stage for stage in stages if stage.plan is not None]
    last = max(index for index, stage in enumerate(moves) if stage.name.startswith(move))
    arrival = moves[last].start + moves[last].duration
    window_end = moves[last + 1].start if last + 1 < len(moves) else len(platform) / rate
    # a move that starts on arrival (riding with an object on a belt) waits for nothing: the
    # residual is the frame's at the arrival's sample
    rows = slice(math.floor(arrival * rate), math.ceil(
        max(window_end, arrival + (FREE_AFTER_STEPS + 1.0) / rate) * rate - 1e-9))
    target = moves[last].plan.platform_positions[-1]
    offsets = 0.0 if modes is None else displacements @ np.array([mode.direction
                                                                  for mode in modes])
    away = np.linalg.norm((platform - offsets)[rows] - target, axis=1) > ARRIVAL_TOLERANCE
    steady = max(0.0, (rows.start + np.flatnonzero(away)[-1] + 1) / rate - arrival) \
        if away.any() and window_end - arrival >= 1.0 / rate else 0.0
    residual = None
    if modes is not None:
        start = math.floor(moves[0].start * rate)
        residual = FrameMotion(modes, rate, arrival - start / rate,
                               displacements[start:rows.stop],
                               platform[start:rows.stop]).residual_amplitude
    return Arrival(name, float(arrival), float(steady), residual)


def _pick_errors(stages, tool, rate):
    """
    Return the tool's (N, 3) errors from its object as the gripper closes on a belt, or None.

    How far it is from the object (m) and how fast it moves from it (m/s) at the last
    ride's start, where the ride has the object.  None for a pick at rest.
    """
    grips = [stage for stage in stages if stage.name == 'dwell at pick'
             and stage.plan is not None and stage.plan.profile == RIDING]
    if not grips:
        return None
    row = round(grips[-1].start * rate)
    plan = grips[-1].plan
    return (float(np.linalg.norm(tool[row] - plan.platform_positions[0])),
            float(np.linalg.norm((tool[row + 1] - tool[row - 1]) * rate / 2.0
                                 - plan.platform_velocities[0])))
