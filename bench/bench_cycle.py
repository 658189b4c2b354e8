"""
Benchmark: planning pick and places, paper robot, default frame, 1 kHz, 1,000 N.

1. Every pick a new one (issue 16): NEW_REQUESTS random pick and places
   (planning.pick_place.random_requests, a fixed seed), each from where the one before ended and
   on the ringing it left, as the planner node chains them.  com_shaped, the arch shaped as
   one LP with the budget on the frame, against the same requests by com_shaped_segments,
   today's route (a shaped LP per segment in a duration search, in a search of the rigid-base
   budget), on the first BASELINE_REQUESTS of them: it takes seconds each.
2. The standard cycle (25 mm up, 305 mm across, 25 mm down, 2 kg object): the median time
   of REPEATS plans of each row (one of com_arch's, which takes minutes), and its cycles/min.
3. com_shaped's standard cycle at finer LP resolutions (more knots, a tighter duration
   search, the servo margin dropped), and a new pick and place's planning time at each:
   how close the default's cycles/min is to what this formulation can reach, at what cost.

Times are wall-clock on this machine; compare them within one run.
"""

import statistics
import sys
import time
from unittest import mock

from delta_balance import load_robot
from delta_balance.planning import shaped_arch
from delta_balance.planning.pick_place import (BUDGET, LIFT, OBJECT_MASS, plan_cycle,
                                               plan_pick_place, random_requests, ROWS,
                                               standard_cycle)
import numpy as np

NEW_REQUESTS = 50
BASELINE_REQUESTS = 5
SEED = 16
REPEATS = 5
ONCE = ('com_arch',)  # rows planned once: their cycle takes minutes
RESOLUTION_REQUESTS = 10
RESOLUTIONS = (  # shaped_arch's settings, the default first
    {'ARCH_KNOTS': shaped_arch.ARCH_KNOTS, 'MIN_SEGMENT_KNOTS': shaped_arch.MIN_SEGMENT_KNOTS},
    {'MIN_SEGMENT_KNOTS': 12},
    {'ARCH_KNOTS': 48, 'MIN_SEGMENT_KNOTS': 16},
    {'ARCH_KNOTS': 64, 'MIN_SEGMENT_KNOTS': 16, 'SCALE_TOLERANCE': 5e-4},
    {'ARCH_KNOTS': 64, 'MIN_SEGMENT_KNOTS': 16, 'SCALE_TOLERANCE': 5e-4, 'SERVO_MARGIN': 0.0},
)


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
    print(f'\nplan_cycle, standard cycle, median of {REPEATS} runs ({", ".join(ONCE)}: one):')
    for row in ROWS:
        times = []
        for _ in range(1 if row in ONCE else REPEATS):
            start = time.perf_counter()
            cycle = plan_cycle(robot, pick, place, LIFT, OBJECT_MASS, BUDGET, row)
            times.append(time.perf_counter() - start)
        print(f'  {row:20s} {statistics.median(times) * 1e3:8.1f} ms   '
              f'{cycle.cycles_per_minute:6.1f} cycles/min')
    print(f'\ncom_shaped at finer resolutions: the standard cycle, and a new pick and place '
          f'(median over the first {RESOLUTION_REQUESTS} requests):')
    for settings in RESOLUTIONS:
        with mock.patch.multiple(shaped_arch, **settings):
            cycle = plan_cycle(robot, pick, place, LIFT, OBJECT_MASS, BUDGET, 'com_shaped')
            new, _ = plan_new_requests(robot, 'com_shaped', requests[:RESOLUTION_REQUESTS])
        name = ', '.join(f'{key}={value:g}' for key, value in settings.items())
        print(f'  {name:75s} {cycle.cycles_per_minute:6.2f} cycles/min, on the frame '
              f'{cycle.frame_force:6.1f} N, new pick and place {np.median(new) * 1e3:6.1f} ms')


if __name__ == '__main__':
    main()
