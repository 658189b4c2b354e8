"""
Benchmark: plan_move on the paper's move at 1 kHz against a naive per-sample fsolve.

The naive planner solves S(P) = S(t) sample by sample with scipy.optimize.fsolve (finite-
difference Jacobian, warm-started from the previous sample) and then takes the same
analytic chain rule; both produce the same platform path.  Prints medians and their ratio,
then the cost of the frame figures (every mode and its band) of the same plan.
"""

import statistics
import time

from delta_balance import load_robot, plan_move
from delta_balance.model.frame_response import band_count, frame_figures
from delta_balance.model.mass_model import centre_of_mass, PointMasses
from delta_balance.planning.paper import PAPER_MOVE
from delta_balance.planning.sampling import sample_times
from delta_balance.planning.time_laws import TIME_LAWS
import numpy as np
from scipy.optimize import fsolve


def naive_com_path(robot, move, payload=0.0, rate=1000.0):
    """Platform positions of the CoM bang-bang plan, one fsolve per sample."""
    masses = PointMasses.of(robot, payload)
    t = sample_times(move.duration, rate)
    sigma, _, _ = TIME_LAWS['bangbang'].evaluate(t / move.duration)
    com_start = centre_of_mass(robot, move.start, masses)
    com_end = centre_of_mass(robot, move.goal, masses)
    positions = np.empty((len(t), 3))
    guess = np.asarray(move.start, dtype=float)
    for index, share in enumerate(sigma):
        target = com_start + share * (com_end - com_start)
        guess = fsolve(lambda p: centre_of_mass(robot, p, masses) - target, guess, xtol=1e-12)
        positions[index] = guess
    return positions


def median_seconds(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main():
    robot = load_robot()
    move = PAPER_MOVE

    def vectorised():
        return plan_move(robot, move.start, move.goal, move.duration)

    plan = vectorised()
    naive = naive_com_path(robot, move)
    gap = np.abs(naive - plan.platform_positions).max()
    fast = median_seconds(vectorised, 300)
    slow = median_seconds(lambda: naive_com_path(robot, move), 15)
    print(f'plan_move, paper move, {len(plan.t)} samples at 1 kHz (com_bangbang):')
    print(f'  vectorised Newton     median {fast * 1e3:8.3f} ms  (goal: <= 1 ms)')
    print(f'  naive per-sample fsolve median {slow * 1e3:6.1f} ms  (positions only)')
    print(f'  ratio                 {slow / fast:8.0f} x  (goal: >= 200 x)')
    print(f'  largest difference of the two platform paths {gap:.2e} m')
    quintic = median_seconds(lambda: plan_move(robot, move.start, move.goal, move.duration,
                                               profile='platform_quintic'), 300)
    print(f'  platform_quintic (no solve) median {quintic * 1e3:.3f} ms')
    frame = robot.frame

    def planned_with_figures():
        planned = vectorised()
        return frame_figures(frame, planned.t, planned.shaking_force)

    figures = median_seconds(lambda: frame_figures(frame, plan.t, plan.shaking_force), 1000)
    total = median_seconds(planned_with_figures, 300)
    bands = [band_count(mode.frequency, frame.frequency_uncertainty, move.duration)
             for mode in frame.modes]
    print(f'frame figures, {len(frame.modes)} modes at {[mode.frequency for mode in frame.modes]}'
          f' Hz, bands of {bands} frequencies:')
    print(f'  frame_figures         median {figures * 1e3:8.3f} ms  (goal: well under 0.3 ms)')
    print(f'  plan_move + figures   median {total * 1e3:8.3f} ms  (goal: <= 1 ms)')
    shaped_plans(robot, move)


def shaped_plans(robot, move):
    """com_shaped beside com_bangbang: the LP solved anew, then a repeated move from the cache."""
    from delta_balance.planning import shaped

    def bangbang():
        return plan_move(robot, move.start, move.goal, move.duration)

    def shaped_anew():
        shaped.clear_cache()
        return plan_move(robot, move.start, move.goal, move.duration, profile='com_shaped')

    def shaped_cached():
        return plan_move(robot, move.start, move.goal, move.duration, profile='com_shaped')

    law = shaped.shaped_law  # the LP alone, without the planner around it
    plan = bangbang()
    displacement = plan.com_positions[-1] - plan.com_positions[0]
    frame = robot.frame

    def lp_alone():
        shaped.clear_cache()
        return law(move.duration, 1000.0, plan.moving_mass, displacement, frame.modes,
                   frame.frequency_uncertainty, frame.residual_tolerance)

    print('com_shaped, paper move at 1 kHz, default frame (3 modes, +-10 %), one run:')
    print(f'  com_bangbang plan_move         median {median_seconds(bangbang, 100) * 1e3:7.3f} ms')
    print(f'  com_shaped LP alone (no cache) median {median_seconds(lp_alone, 30) * 1e3:7.3f} ms'
          '  (goal: <= 20 ms)')
    print(f'  com_shaped plan_move, LP anew  median {median_seconds(shaped_anew, 30) * 1e3:7.3f}'
          ' ms')
    shaped_cached()
    cached = median_seconds(shaped_cached, 100)
    print(f'  com_shaped plan_move, cached   median {cached * 1e3:7.3f} ms  (goal: <= 1.2 ms)')


if __name__ == '__main__':
    main()
