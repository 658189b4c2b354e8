"""
The input shapers' robustness on the paper's move, and doc/frame-and-shaping.md's figure of it.

Writes doc/shaper_robustness.png (or the path given as the first argument) and prints the
residual on the 20 Hz mode at frequency errors from -30 % to +30 % for com_shaped, Ruckig
unshaped and Ruckig shaped by EI and by ZV, with each plan's duration and peak force.
"""

import sys

from delta_balance import load_robot
from delta_balance.planning.shaper_plots import plot_robustness, robustness
import numpy as np

PRINTED_ERRORS = np.linspace(-0.3, 0.3, 13)


def main(path='doc/shaper_robustness.png'):
    curve = robustness(load_robot())
    plot_robustness(curve, path)
    shown = np.searchsorted(curve['errors'], PRINTED_ERRORS - 1e-9)
    print('residual on the 20 Hz mode, um, at errors (%): '
          + ' '.join(f'{100 * error:+.0f}' for error in curve['errors'][shown]))
    for name, residual in curve['residuals'].items():
        plan = curve['plans'][name]
        print(f'  {name:12s} {plan.duration:.4f} s {plan.peak_shaking_force:7.1f} N: '
              + ' '.join(f'{value:.1f}' for value in 1e6 * residual[shown]))
    print(f'figure written to {path}')


if __name__ == '__main__':
    main(*sys.argv[1:])
