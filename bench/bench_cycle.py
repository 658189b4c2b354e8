"""
Benchmark: planning pick and places, paper robot, default frame, 1 kHz, 1,000 N.

1. Every pick a new one (issue 16): NEW_REQUESTS random pick and places
   (planning.pick_place.random_requests, a fixed seed), each from where the one before ended and
   on the ringing it left, as the planner node chains them.  com_shaped, the arch shaped as
   one LP with the budget on the frame, against the same requests by com_shaped_segments,
   today's route (a shaped LP per segment in a duration search, in a search of the rigid-base
   budget), on the first BASELINE_REQUESTS of them: it takes seconds each.
2. The standard cycle (25 mm up, 305 mm across, 25 mm down, 2 kg object): the median time
   of REPEATS plans of each row, and its cycles/min.

Times are wall-clock on this machine; compare them within one run.
"""

import statistics
import sys
import time

from delta_balance import load_robot
from delta_balance.planning.pick_place import (BUDGET, LIFT, OBJECT_MASS, plan_cycle,
                                               plan_pick_place, random_requests, ROWS,
                                               standard_cycle)
import numpy as np

NEW_REQUESTS = 50
BASELINE_REQUESTS = 5
SEED = 16
REPEATS = 5


def plan_new_requests(robot, row, requests):
    """Plan ``requests`` in a chain by ``row``: the times (s), and the plans."""
    start, ringing, times, planned = standard_cycle(robot)[1], None, [], []
    for index, (pick, place) in enumerate(requests):
        clock = time.perf_counter()
        request = plan_pick_place(robot, start, pick, place, LIFT, OBJECT_MASS, BUDGET, row,
                                  ringing=ringing)
        times.append(time.perf_counter() - clock)
        planned.append(request)
        start, ringing = place, request.ringing_at_end(robot.frame)
        print(f'\r  {row}: {index + 1}/{len(requests)} planned', end='', file=sys.stderr,
              flush=True)
    print(file=sys.stderr)
    return np.array(times), planned


def main():
    robot = load_robot()
    requests = random_requests(robot, NEW_REQUESTS, SEED)
    print(f'A new pick and place, both arches, {NEW_REQUESTS} random requests (seed {SEED}):')
    new, planned = plan_new_requests(robot, 'com_shaped', requests)
    old, _ = plan_new_requests(robot, 'com_shaped_segments', requests[:BASELINE_REQUESTS])
    print(f'  com_shaped           median {np.median(new) * 1e3:7.1f} ms   p95 '
          f'{np.percentile(new, 95) * 1e3:7.1f} ms   max {new.max() * 1e3:7.1f} ms   '
          f'(over {len(new)})')
    print(f'  com_shaped_segments  median {np.median(old) * 1e3:7.1f} ms   max '
          f'{old.max() * 1e3:7.1f} ms   (over the first {len(old)})')
    print(f'  ratio of the medians, segments / arch LP: {np.median(old) / np.median(new):.0f}')
    force = max(request.frame_force for request in planned)
    rate = 60.0 / np.mean([request.duration for request in planned])
    print(f'  com_shaped, the chain of {len(planned)}: {rate:.1f} pick and places/min, force '
          f'on the frame at most {force:.1f} N')
    pick, place = standard_cycle(robot)
    print(f'\nplan_cycle, standard cycle, median of {REPEATS} runs:')
    for row in ROWS:
        times = []
        for _ in range(REPEATS):
            start = time.perf_counter()
            cycle = plan_cycle(robot, pick, place, LIFT, OBJECT_MASS, BUDGET, row)
            times.append(time.perf_counter() - start)
        print(f'  {row:20s} {statistics.median(times) * 1e3:8.1f} ms   '
              f'{cycle.cycles_per_minute:6.1f} cycles/min')


if __name__ == '__main__':
    main()
