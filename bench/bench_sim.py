"""
Benchmark: the simulator's real-time factor at 1 kHz and 2 kHz (goal: >= 10 at 1 kHz).

Steps DeltaSim through the paper's move (com_bangbang, 0 kg) and a rest: one servo command
and one state read per step, the commands sampled beforehand.  The real-time factor is
simulated time over wall time (median of several runs); simulate(), which also reads every
link for the Newton check, is timed too.  Other processes on the machine lower both.  With a
frame in the robot description, DeltaSim stepping on that compliant frame is timed too.
"""

import statistics
import time

from delta_balance import load_robot, plan_move
from delta_balance.planning.paper import PAPER_MOVE
from delta_balance.planning.trajectory import make_trajectory
from delta_balance.sim import DeltaSim, simulate
import numpy as np

RATES = (1000.0, 2000.0)
REPEATS = 7
SIMULATED_TIME = 1.0  # s per run: the move, then holding the goal


def stepping_factor(robot, plan, rate, frame=None):
    """Median real-time factor of DeltaSim.step following the plan's joint trajectory."""
    trajectory = make_trajectory(robot, plan.joint_names, plan.t, plan.joint_positions,
                                 plan.joint_velocities, plan.joint_accelerations)
    positions = trajectory.sample(np.arange(round(SIMULATED_TIME * rate) + 1) / rate)[0]
    commands = list(zip(positions[:-1], np.diff(positions, axis=0) * rate))
    factors = []
    with DeltaSim(robot, rate=rate, frame=frame) as sim:
        for _ in range(REPEATS):
            sim.reset(positions[0])
            start = time.perf_counter()
            for position, velocity in commands:
                sim.step(position, velocity)
            factors.append(SIMULATED_TIME / (time.perf_counter() - start))
    return statistics.median(factors)


def simulate_factor(robot, plan, rate):
    """Median real-time factor of simulate() on the move (set-up and checks included)."""
    hold = SIMULATED_TIME - plan.duration
    factors = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        simulate(robot, plan, rate=rate, hold=hold)
        factors.append(SIMULATED_TIME / (time.perf_counter() - start))
    return statistics.median(factors)


def main():
    robot = load_robot()
    print(f'PyBullet simulator, paper move (com_bangbang, 0 kg) and a rest, '
          f'{SIMULATED_TIME:g} s simulated, median of {REPEATS}:')
    for rate in RATES:
        plan = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                         rate=rate)
        stepping = stepping_factor(robot, plan, rate)
        whole = simulate_factor(robot, plan, rate)
        goal = '  (goal: >= 10)' if rate == RATES[0] else ''
        print(f'  {rate / 1e3:g} kHz: real-time factor {stepping:5.1f} stepping DeltaSim'
              f'{goal}, {whole:5.1f} in simulate() with the link readout')
        frame = getattr(robot, 'frame', None)
        if frame is not None:
            print(f'  {"":7s} real-time factor {stepping_factor(robot, plan, rate, frame):5.1f} '
                  'stepping DeltaSim on the compliant frame')


if __name__ == '__main__':
    main()
