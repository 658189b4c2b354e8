"""
Rest-to-rest time laws sigma(tau) on tau = t / T in [0, 1], sigma(0) = 0, sigma(1) = 1.

A law is any object with a ``name``, a ``peak_acceleration`` (max |sigma''| on [0, 1]) and
``evaluate(tau) -> (sigma, sigma', sigma'')`` (derivatives with respect to tau).  Adding one to
:data:`TIME_LAWS` makes it usable by every planner profile, without touching the planner.
"""

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class BangBang:
    """
    Constant acceleration, then constant deceleration (doc/method.md, "Planning a move").

    sigma = 2 tau^2 for tau <= 1/2 and -1 + 4 tau - 2 tau^2 after: the smallest peak
    acceleration, 4, of any rest-to-rest law; its acceleration steps (infinite jerk).
    """

    name: str = 'bangbang'
    peak_acceleration: float = 4.0

    def evaluate(self, tau):
        tau = np.asarray(tau, dtype=float)
        first_half = tau <= 0.5
        sigma = np.where(first_half, 2.0 * tau ** 2, -1.0 + 4.0 * tau - 2.0 * tau ** 2)
        rate = np.where(first_half, 4.0 * tau, 4.0 - 4.0 * tau)
        accel = np.where(first_half, 4.0, -4.0)
        return sigma, rate, accel


@dataclass(frozen=True)
class Quintic:
    """
    sigma = 10 tau^3 - 15 tau^4 + 6 tau^5: zero velocity and acceleration at both ends.

    Its peak acceleration, 10 / sqrt(3), is reached at tau = 1/2 -+ sqrt(3)/6.
    """

    name: str = 'quintic'
    peak_acceleration: float = 10.0 / math.sqrt(3.0)

    def evaluate(self, tau):
        tau = np.asarray(tau, dtype=float)
        sigma = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)
        rate = 30.0 * tau ** 2 * (1.0 - tau) ** 2
        accel = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
        return sigma, rate, accel


TIME_LAWS = {law.name: law for law in (BangBang(), Quintic())}
