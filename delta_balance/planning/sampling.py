"""The sample times of every plan, and the error of a move that cannot be planned."""

import math

from delta_balance.errors import DeltaBalanceError
import numpy as np

MAX_SAMPLES = 1_000_000


class PlanningError(DeltaBalanceError):
    """A move that cannot be planned, or whose plan breaks a limit of the robot."""


def sample_times(duration, rate, intervals=1):
    """0 .. duration, both ends included, at most 1 / rate apart, in k * ``intervals`` steps."""
    duration, rate = as_positive('duration', duration), as_positive('rate', rate)
    count = intervals * math.ceil(duration * rate / intervals - 1e-9) + 1
    if count > MAX_SAMPLES:
        raise PlanningError(f'duration {duration} s at rate {rate} Hz makes {count} samples, '
                            f'more than {MAX_SAMPLES}')
    return np.linspace(0.0, duration, max(count, 2))


def as_positive(name, value):
    """Return ``value`` as a float if it is a finite number > 0; refuse it otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0.0:
        raise PlanningError(f'{name} {value!r} must be a finite number > 0')
    return float(value)


def as_point(name, value):
    """Return ``value`` as a finite point (3,), or refuse it naming ``name``."""
    try:
        point = np.array(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise PlanningError(f'{name} {value!r} must be three numbers (x, y, z) in m') from None
    if not np.all(np.isfinite(point)):
        raise PlanningError(f'{name} {point.tolist()} must be finite')
    return point
