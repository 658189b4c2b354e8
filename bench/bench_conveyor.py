"""
Benchmark: picks from a moving belt, their planning time and the steady cycle's rate.

For each belt speed along y (0 first: the same arches at rest, the baseline of this run),
plans COUNT new picks (a fixed-seed draw of random_requests about the standard cycle): for
each, com_arch's way back from the place onto the object moving on the belt and its carry
off it to the place, each arch a new one, and prints the median and the largest time of the
pair.  Then the standard cycle on the belt by each belt row (plan_conveyor_cycle): cycles
per minute and the force on the frame.
"""

import statistics
import sys
import time

from delta_balance import load_robot
from delta_balance.planning.arch import make_arch
from delta_balance.planning.com_arch import com_arch
from delta_balance.planning.conveyor import plan_conveyor_cycle
from delta_balance.planning.pick_place import (BELT_ROWS, BUDGET, CLEARANCE, LIFT, OBJECT_MASS,
                                               random_requests, standard_cycle)
import numpy as np

COUNT = 8
SEED = 21
SPEEDS = (0.0, 0.1, 0.3, 0.5)  # m/s


def main(speeds=SPEEDS):
    robot = load_robot()
    pairs = random_requests(robot, COUNT, SEED)
    print(f'com_arch, {COUNT} new picks on a belt along y (seed {SEED}), each the way back '
          f'onto it and the carry off it, paper_delta on its frame, {BUDGET:g} N:')
    for speed in speeds:
        velocity = np.array([0.0, speed, 0.0])
        times = []
        for pick, place in pairs:
            started = time.perf_counter()
            com_arch(robot, make_arch(robot, place, pick, LIFT, None, velocity), 0.0, BUDGET,
                     CLEARANCE)
            com_arch(robot, make_arch(robot, pick, place, LIFT, velocity, None), OBJECT_MASS,
                     BUDGET, CLEARANCE)
            times.append(time.perf_counter() - started)
        print(f'  {speed:.1f} m/s: median {1e3 * statistics.median(times):7.1f} ms, largest '
              f'{1e3 * max(times):7.1f} ms (the first searches its gates); each, s: '
              f'{" ".join(f"{seconds:.2f}" for seconds in times)}', flush=True)
    print('the standard cycle on the belt:')
    for speed in speeds[1:]:
        for row in BELT_ROWS:
            cycle = plan_conveyor_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS,
                                        BUDGET, (0.0, speed, 0.0), row=row)
            print(f'  {speed:.1f} m/s {row:20s} {cycle.cycles_per_minute:6.1f} cycles/min, '
                  f'force on the frame {cycle.frame_force:.1f} N', flush=True)


if __name__ == '__main__':
    main(*(tuple(float(speed) for speed in sys.argv[1:]),) if len(sys.argv) > 1 else ())
