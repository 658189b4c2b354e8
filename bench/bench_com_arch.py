"""
Benchmark: a new pick and place planned by com_arch, and doc/cycles.md's figure of its paths.

Plans COUNT pick and places (plan_pick_place, row com_arch, the paper robot on its default
frame, 2 kg object, 25 mm lift, 1,000 N) over a fixed-seed draw of random_requests about the
standard cycle, each request from the place of the one before and with its ringing
(bench_cycle.plan_new_requests), and prints the median and the largest planning time, against
com_shaped's over the same requests in the same run.  Then writes doc/com_arch_paths.png (or
the path given as the first argument): arch_paths of planning/com_arch_plots.py.
"""

import statistics
import sys

from bench_cycle import plan_new_requests
from delta_balance import load_robot
from delta_balance.planning.com_arch_plots import arch_paths, plot_arch_paths
from delta_balance.planning.pick_place import BUDGET, random_requests

COUNT = 7
SEED = 20


def main(path='doc/com_arch_paths.png'):
    robot = load_robot()
    pairs = random_requests(robot, COUNT, SEED)
    print(f'plan_pick_place, {len(pairs)} new pick and places (seed {SEED}), paper_delta on '
          f'its frame, {BUDGET:g} N:')
    for row in ('com_arch', 'com_shaped'):
        times, planned = plan_new_requests(robot, row, pairs)
        force = max(request.frame_force for request in planned)
        rate = 60.0 * len(planned) / sum(request.duration for request in planned)
        print(f'  {row:10s} median {1e3 * statistics.median(times):8.1f} ms, largest '
              f'{1e3 * max(times):8.1f} ms; {rate:.1f} picks/min, force on the frame <= '
              f'{force:.1f} N')
        print(f'  {"":10s} each, s: {" ".join(f"{seconds:.2f}" for seconds in times)}')
    paths = arch_paths(robot)
    plot_arch_paths(paths, path)
    for row, plan in paths['plans'].items():
        print(f'  carry by {row}: {plan.duration:.4f} s, tool highest '
              f'{1e3 * (plan.platform_positions[:, 2].max() - paths["corridor"].pick[2]):.1f} '
              'mm above the pick')
    print(f'figure written to {path}')


if __name__ == '__main__':
    main(*sys.argv[1:])
