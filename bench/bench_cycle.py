"""
Benchmark: planning one pick-and-place cycle (both arches) per row, paper robot, 1 kHz.

The standard cycle (25 mm up, 305 mm across, 25 mm down, 2 kg object, 1,000 N budget).
Segment rows time three closed-form budget plans per arch, the Ruckig rows search their
acceleration limit (brentq over Ruckig and the point-mass model), the blended row runs
toppra once per arch.  Prints the median planning time of each row and its cycles/min.
"""

import statistics
import time

from delta_balance import load_robot
from delta_balance.planning.cycle import plan_cycle, rows
import numpy as np

REPEATS = 5


def main():
    robot = load_robot()
    across = np.array([0.1525, 0.0, 0.0])
    pick, place = robot.home - across, robot.home + across
    print('plan_cycle, standard cycle of paper_delta, 1,000 N, median of '
          f'{REPEATS} runs:')
    for row in rows():
        times = []
        for _ in range(REPEATS):
            start = time.perf_counter()
            cycle = plan_cycle(robot, pick, place, 0.025, 2.0, 1000.0, row)
            times.append(time.perf_counter() - start)
        print(f'  {row:18s} {statistics.median(times) * 1e3:8.1f} ms   '
              f'{cycle.cycles_per_minute:6.1f} cycles/min')


if __name__ == '__main__':
    main()
