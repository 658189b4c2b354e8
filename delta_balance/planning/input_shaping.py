"""
Input shapers designed from the frame's modes, and a sampled command convolved with one.

A shaper is a train of impulses, amplitudes A_i summing to 1 at times t_i from 0.  A command
convolved with it reaches the same end, later by the shaper's duration, and leaves on a
mode of frequency w and damping zeta the unshaped residual times the shaper's ratio

    V(w) = e^(-zeta w t_n) |sum_i A_i e^(zeta w t_i) e^(-i w_d t_i)|,

exactly, for any command (the response is linear in it).  ZV and ZVD (Singer & Seering,
ASME JDSMC 1990) make V = 0 at the design frequency (ZVD with a zero slope too); EI
(Singhose, Seering & Singer, J. Mech. Des. 1994) allows V = VIBRATION_LIMIT there, to widen
the band where V stays below it.  Several modes are shaped by convolving their shapers.
"""

from dataclasses import dataclass
import math

from delta_balance.planning.sampling import PlanningError, sample_times
import numpy as np
from scipy.optimize import brentq

VIBRATION_LIMIT = 0.05  # the residual ratio V that bounds a shaper's insensitive band
BAND_GRID = np.linspace(0.0, 0.99, 991)  # relative offsets scanned for a band's edges
KINDS = ('zv', 'zvd', 'ei')
BAND_ROUNDING = 1e-9  # relative: V this close above the limit is at it


@dataclass(frozen=True)
class Shaper:
    """Impulses of ``amplitudes`` (sum 1) at ``times`` (s, from 0), designed at ``frequencies``."""

    times: np.ndarray
    amplitudes: np.ndarray
    frequencies: tuple  # Hz, one per shaper convolved in

    @property
    def duration(self):
        """Time from the first impulse to the last, s: what shaping adds to a move."""
        return float(self.times[-1])

    def convolve(self, other):
        """Return the shaper of both in series: every pair of impulses, times added."""
        times = np.add.outer(self.times, other.times).ravel()
        amplitudes = np.multiply.outer(self.amplitudes, other.amplitudes).ravel()
        order = np.argsort(times, kind='stable')
        return Shaper(times[order], amplitudes[order], self.frequencies + other.frequencies)

    def residual_ratio(self, frequency, damping):
        """V, the residual left on a mode at ``frequency`` Hz (array) over the unshaped one's."""
        omega = 2.0 * math.pi * np.asarray(frequency, dtype=float)
        lam = omega[..., None] * (-damping + 1j * math.sqrt(1.0 - damping ** 2))
        return np.abs(np.exp(lam * (self.duration - self.times)) @ self.amplitudes)

    def insensitive_band(self, frequency, damping, limit=VIBRATION_LIMIT):
        """
        Return (low, high) Hz: the range about ``frequency`` where V <= ``limit``.

        Scanned outwards on BAND_GRID, each edge then found by brentq.  An EI's V meets the
        limit at its design frequency (to rounding, BAND_ROUNDING): that is inside.
        """
        ceiling = limit * (1.0 + BAND_ROUNDING)

        def excess(candidate):
            return float(self.residual_ratio(candidate, damping)) - ceiling

        if excess(frequency) > 0.0:
            raise PlanningError(f'the shaper leaves V = {excess(frequency) + ceiling:.3g} > '
                                f'{limit:g} at {frequency:g} Hz: no band about it')
        edges = []
        for side in (-1.0, 1.0):
            grid = frequency * (1.0 + side * BAND_GRID)
            over = np.flatnonzero(self.residual_ratio(grid, damping) > ceiling)
            if not len(over):
                raise PlanningError(f'the band of V <= {limit:g} about {frequency:g} Hz '
                                    'reaches past the scanned range')
            edges.append(brentq(excess, grid[over[0] - 1], grid[over[0]], xtol=1e-12))
        return tuple(edges)


def _impulses(frequency, damping):
    """Return K = e^(-zeta pi / sqrt(1 - zeta^2)) and the half damped period, s."""
    root = math.sqrt(1.0 - damping ** 2)
    return math.exp(-damping * math.pi / root), 0.5 / (frequency * root)


def zv_shaper(frequency, damping):
    """Zero vibration: 1 / (1 + K) and K / (1 + K), half a damped period apart."""
    k, half = _impulses(frequency, damping)
    return Shaper(np.array([0.0, half]), np.array([1.0, k]) / (1.0 + k), (float(frequency),))


def zvd_shaper(frequency, damping):
    """Zero vibration and derivative: (1, 2K, K^2) / (1 + K)^2 over one damped period."""
    k, half = _impulses(frequency, damping)
    return Shaper(np.array([0.0, half, 2.0 * half]), np.array([1.0, 2.0 * k, k * k])
                  / (1.0 + k) ** 2, (float(frequency),))


def ei_shaper(frequency, damping, limit=VIBRATION_LIMIT):
    """
    Extra insensitive: ((1 + V) / 4, K (1 - V) / 2, K^2 (1 + V) / 4), normalised.

    Undamped, V(w) = |(1 - V) / 2 + (1 + V) / 2 cos(pi w / w_0)|: ``limit`` at the design
    frequency, 0 on either side of it; the K factors carry it over to a damped mode.
    """
    k, half = _impulses(frequency, damping)
    amplitudes = np.array([(1.0 + limit) / 4.0, k * (1.0 - limit) / 2.0,
                           k * k * (1.0 + limit) / 4.0])
    return Shaper(np.array([0.0, half, 2.0 * half]), amplitudes / amplitudes.sum(),
                  (float(frequency),))


DESIGNS = {'zv': zv_shaper, 'zvd': zvd_shaper, 'ei': ei_shaper}


def frame_shaper(frame, kind, modes):
    """
    Return the ``kind`` shaper of ``modes`` (of ``frame``): one per mode, convolved.

    An EI covers two neighbouring modes at once where the band of one EI, designed at the
    middle of their bands' union f_low (1 - u) .. f_high (1 + u) with their mean damping,
    spans that union.  None when there is no mode to shape.
    """
    if kind not in DESIGNS:
        raise PlanningError(f'unknown shaper {kind!r}; known: {", ".join(KINDS)}')
    groups = []  # (frequency, damping) of each shaper
    uncertainty = frame.frequency_uncertainty
    for mode in sorted(modes, key=lambda mode: mode.frequency):
        design = (mode.frequency, mode.damping)
        if kind == 'ei' and groups and not groups[-1][1]:
            merged = _covering_ei(groups[-1][0], design, uncertainty)
            if merged is not None:
                groups[-1] = (merged, True)
                continue
        groups.append((design, False))
    shapers = [DESIGNS[kind](*design) for design, _ in groups]
    if not shapers:
        return None
    shaper = shapers[0]
    for other in shapers[1:]:
        shaper = shaper.convolve(other)
    return shaper


def _covering_ei(low, high, uncertainty):
    """Return (frequency, damping) of one EI over both modes' bands, or None if none spans them."""
    bottom, top = low[0] * (1.0 - uncertainty), high[0] * (1.0 + uncertainty)
    centre, damping = (bottom + top) / 2.0, (low[1] + high[1]) / 2.0
    lower, upper = ei_shaper(centre, damping).insensitive_band(centre, damping)
    return (centre, damping) if lower <= bottom and upper >= top else None


def shape_command(shaper, evaluate, duration, rate):
    """
    Convolve a command with ``shaper``: t and the shaped (s, s', s'').

    ``evaluate(t)`` gives the command's (s, s', s'') at times t in [0, ``duration``] (s), each
    (N,) or (N, axes).  Each impulse's copy is the command evaluated at the grid's times less
    the impulse time, exactly (no interpolation: the impulse times need not fall on
    samples); before its start a copy goes on at s'(0) from s(0), after its end at
    s'(duration) from s(duration): at rest for a rest-to-rest command, riding for one that
    meets or leaves a belt.  The grid spans duration + the shaper's duration at ``rate``.
    """
    t = sample_times(duration + shaper.duration, rate)
    local = t[None, :] - shaper.times[:, None]
    clipped = np.clip(local, 0.0, duration)
    raw = np.asarray(evaluate(clipped.ravel()))
    values = raw.reshape(3, *local.shape, *raw.shape[2:])
    beyond = (local - clipped).reshape(*local.shape, *(1,) * (raw.ndim - 2))
    values[0] += values[1] * beyond
    values[2] *= beyond == 0.0
    return (t, *np.einsum('kin...,i->kn...', values, shaper.amplitudes))
