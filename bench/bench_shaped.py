"""
Benchmark and report of the shaped CoM law on the paper's move with issue 11's example frame.

Prints the median time of shaped_law without its cache (rows, LP, fine-grid check) and with
it, then for 0 and 4 kg the peak shaking force of com_shaped, com_bangbang and
platform_quintic, and the worst residual over each mode's band by solve_ivp.
"""

import statistics
import time

from delta_balance import load_robot, plan_move
from delta_balance.planning.paper import PAPER_MOVE, PAPER_PAYLOADS
from delta_balance.planning.shaped import clear_cache, shaped_law
from delta_balance.planning.shaped_plots import (EXAMPLE_MODES, EXAMPLE_TOLERANCE,
                                                 EXAMPLE_UNCERTAINTY)
from delta_balance.planning.time_laws import TIME_LAWS
import numpy as np
from scipy.integrate import solve_ivp

RATE = 1000.0
BAND_POINTS = 41


def median_seconds(function, repeats, before=None):
    times = []
    for _ in range(repeats):
        if before is not None:
            before()
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def worst_residual(force, duration, mode):
    """Worst free amplitude (m) after the move over the mode's band, by solve_ivp."""
    omega = 2 * np.pi * mode.frequency * (1 + EXAMPLE_UNCERTAINTY
                                          * np.linspace(-1, 1, BAND_POINTS))
    damped = omega * np.sqrt(1 - mode.damping ** 2)

    def rates(t, state):
        x, v = state.reshape(2, -1)
        modal = force(t) @ np.asarray(mode.direction) / mode.modal_mass
        return np.concatenate([v, modal - 2 * mode.damping * omega * v - omega ** 2 * x])

    x, v = solve_ivp(rates, (0, duration), np.zeros(2 * len(omega)), method='DOP853',
                     rtol=1e-10, atol=1e-13, max_step=duration / 500).y[:, -1].reshape(2, -1)
    return np.abs(x + 1j * (v + mode.damping * omega * x) / damped).max()


def report(robot, payload):
    move, duration = PAPER_MOVE, PAPER_MOVE.duration
    bangbang, quintic = (plan_move(robot, move.start, move.goal, duration, payload=payload,
                                   profile=profile, rate=RATE)
                         for profile in ('com_bangbang', 'platform_quintic'))
    mass, com = bangbang.moving_mass, bangbang.com_positions
    displacement = com[-1] - com[0]
    law = shaped_law(duration, RATE, mass, displacement, EXAMPLE_MODES, EXAMPLE_UNCERTAINTY,
                     EXAMPLE_TOLERANCE)

    def on_line(time_law):
        return lambda t: -mass * time_law.evaluate(t / duration)[2] * displacement / duration ** 2

    forces = {
        'com_shaped': on_line(law),
        'com_bangbang': on_line(TIME_LAWS['bangbang']),
        'platform_quintic': lambda t: -mass * np.array(
            [np.interp(t, quintic.t, column) for column in quintic.com_accelerations.T]),
    }
    peaks = {'com_shaped': mass * np.linalg.norm(displacement) * law.peak_acceleration
             / duration ** 2,
             'com_bangbang': bangbang.peak_shaking_force,
             'platform_quintic': quintic.peak_shaking_force}
    print(f'payload {payload:g} kg (M = {mass:g} kg, |D| = {np.linalg.norm(displacement):.4f} m):'
          f" shaped peak |sigma''| {law.peak_acceleration:.4f} = {law.bangbang_ratio:.4f} x "
          f'bang-bang, {law.lp_gap:.1e} above the LP optimum')
    print('  profile            peak force   vs quintic   worst residual per band (um)')
    for name, force in forces.items():
        residuals = [1e6 * worst_residual(force, duration, mode) for mode in EXAMPLE_MODES]
        text = '  '.join(f'{mode.frequency:g} Hz {value:6.1f}'
                         for mode, value in zip(EXAMPLE_MODES, residuals))
        print(f'  {name:17s} {peaks[name]:8.1f} N   '
              f'{1 - peaks[name] / peaks["platform_quintic"]:+8.1%}     {text}')


def main():
    robot = load_robot()
    plan = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration, rate=RATE)
    displacement = plan.com_positions[-1] - plan.com_positions[0]

    def solve():
        return shaped_law(PAPER_MOVE.duration, RATE, plan.moving_mass, displacement,
                          EXAMPLE_MODES, EXAMPLE_UNCERTAINTY, EXAMPLE_TOLERANCE)

    solve()
    uncached = median_seconds(solve, 30, before=clear_cache)
    cached = median_seconds(solve, 300)
    print(f'shaped_law, paper move, {len(plan.t)} samples at 1 kHz, {len(EXAMPLE_MODES)} modes '
          f'-+{EXAMPLE_UNCERTAINTY:.0%}, tolerance {EXAMPLE_TOLERANCE * 1e6:g} um:')
    print(f'  uncached (rows, LP, fine-grid check) median {uncached * 1e3:7.2f} ms  '
          '(goal: <= 20 ms)')
    print(f'  cached                               median {cached * 1e3:7.3f} ms  '
          '(goal: <= 1.2 ms)')
    for payload in PAPER_PAYLOADS:
        report(robot, payload)


if __name__ == '__main__':
    main()
