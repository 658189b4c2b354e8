"""
The vibration-aware CoM time law ``shaped``: the least peak |sigma''| that leaves the frame still.

On a straight CoM line the force on the frame is f(t) = -M D sigma''(t / T) / T^2, so the
residual vibration of every frame mode after the move is linear in sigma'' (doc/method.md,
"Residual is linear in the law").  With sigma'' piecewise linear between the plan's sample
nodes, the law of least peak whose residuals stay below a tolerance over each mode's frequency
band, optionally under a jerk bound, is a linear program (issue 11).
"""

from dataclasses import dataclass, replace
import functools
import math
import numbers

from delta_balance.model.description import RobotDescriptionError
from delta_balance.model.frame_response import band_count, band_frequencies, residual_weights
from delta_balance.planning.sampling import PlanningError, sample_times
from delta_balance.planning.time_laws import BangBang
import numpy as np
from scipy.interpolate import PPoly
from scipy.optimize import linprog

POLYGON_SIDES = 16
"""K: |z| <= tol is imposed as Re(z e^(-i 2 pi j / K)) <= tol cos(pi / K), inside the circle."""
BAND_DENSITY = 3.0
"""LP frequencies per 1 / T of band width: a residual's modulus varies on that scale in f."""
CHECK_FREQUENCIES = 61
"""Size of the fine grid over which every band's worst residual is checked."""
HIGHS_OPTIONS = {'presolve': False}
"""Presolve finds nothing to remove in these dense rows; skipping it saves its time."""
MAX_CUTS = 8
"""Rounds that add a band's worst fine-grid frequency to the LP when it breaks the tolerance."""
CHECK_SLACK = 1e-6
"""Relative excess over the tolerance on the fine grid that the LP solver's tolerances explain."""
MAX_PEAK = 1e3
"""A law that needs a larger peak |sigma''| (250 bang-bangs) counts as impossible."""
DURATION_TOLERANCE = 1e-4
"""s: the bisection stops when the shortest passing duration is known to this."""
MAX_SEARCH_STEPS = 40
"""LPs the shortest-duration search may solve (growth by 3/2, then bisection)."""
LAW_CACHE_SIZE = 2048
"""Laws kept: planning a pick and place to a budget on the frame solves some 500 LPs."""


@dataclass(frozen=True)
class ShapedLaw:
    """
    A rest-to-rest law whose sigma'' is linear between the plan's sample nodes tau_k.

    The interface of :mod:`delta_balance.planning.time_laws` (``name``, ``peak_acceleration``,
    ``evaluate``), exact at the nodes.  ``lp_peak`` is the LP's optimum and ``band_residuals``
    the worst residual amplitude (m) over each mode's band on a fine grid.
    """

    sigma: PPoly
    lp_peak: float
    band_residuals: tuple
    name: str = 'shaped'

    @property
    def nodes(self):
        """tau_k = t_k / T of the plan's samples, (N,)."""
        return self.sigma.x

    @property
    def accelerations(self):
        """sigma''(tau_k), (N,)."""
        return self.sigma(self.nodes, 2)

    @property
    def peak_acceleration(self):
        """Largest |sigma''|, reached at a node since sigma'' is piecewise linear."""
        return float(np.abs(self.accelerations).max())

    @property
    def lp_gap(self):
        """Relative excess of the achieved peak over the LP's optimum."""
        return self.peak_acceleration / self.lp_peak - 1.0

    @property
    def bangbang_ratio(self):
        """Peak over the bang-bang's 4, the least peak of any rest-to-rest law."""
        return self.peak_acceleration / BangBang.peak_acceleration

    def evaluate(self, tau):
        """(sigma, sigma', sigma'') at tau, each of tau's shape."""
        tau = np.asarray(tau, dtype=float)
        return self.sigma(tau), self.sigma(tau, 1), self.sigma(tau, 2)


@dataclass(frozen=True)
class _Move:
    """The LP's inputs in SI units, rounded and hashable (the cache key)."""

    duration: float
    rate: float
    moving_mass: float
    displacement: tuple
    modes: tuple  # of _Mode
    uncertainty: float
    tolerance: float
    jerk_max: float  # or None


def shaped_law(duration, rate, moving_mass, displacement, modes, frequency_uncertainty,
               residual_tolerance, jerk_max=None):
    """
    Return the rest-to-rest law of least peak |sigma''| that leaves every frame mode still.

    With a_k = sigma''(tau_k) at the nodes tau_k = t_k / T of ``sample_times(duration,
    rate)`` and sigma'' linear in between, it solves

        min p  s.t.  |a_k| <= p,  sigma(1) = 1,  sigma'(1) = 0,
                     |z_m(f)| <= tol  for every mode m and f in its band f_m (1 -+ u),
                     |a_(k+1) - a_k| / (tau_(k+1) - tau_k) <= J T^3 / |D|  (if jerk_max),

    z_m(f) being the mode's residual (frame_response.residual_weights) under the frame force
    -M D sigma'' / T^2.  ``modes`` are objects with ``direction`` ((3,) unit), ``frequency``
    (Hz), ``damping`` and ``modal_mass`` (kg); ``displacement`` D = S_end - S_start (m);
    ``jerk_max`` J in m/s^3 along D, which also makes sigma'' start and end at 0.  An
    identical request is served from a cache.  Raises :class:`PlanningError` with the binding
    mode (or the jerk bound) and ``shortest_duration`` when no law passes in ``duration``.
    """
    sample_times(duration, rate)  # refuses a bad duration or rate
    mass = _positive('moving_mass', moving_mass, PlanningError)
    try:
        move_displacement = np.array(displacement, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise PlanningError(f'displacement {displacement!r} must be three numbers in m') from None
    if not np.all(np.isfinite(move_displacement)) or not move_displacement.any():
        raise PlanningError(f'displacement {move_displacement.tolist()} m must be finite and '
                            'non-zero: a CoM that does not move has no law to shape')
    _fraction('frequency_uncertainty', frequency_uncertainty)
    tolerance = _positive('residual_tolerance', residual_tolerance, RobotDescriptionError)
    jerk = None if jerk_max is None else _positive('jerk_max', jerk_max, PlanningError)
    move = _Move(float(duration), float(rate), _round(mass),
                 tuple(_round(x) for x in move_displacement), _mode_key(modes),
                 _round(frequency_uncertainty), _round(tolerance),
                 None if jerk is None else _round(jerk))
    return _solve(move)


def clear_cache():
    """Forget every cached law (a benchmark's uncached timing)."""
    _solve.cache_clear()


def band_amplitudes(t, frame_force, modes, frequency_uncertainty, count=CHECK_FREQUENCIES):
    """
    Residual amplitudes (m) of each mode over its band: frequencies and amplitudes (modes, F).

    ``frame_force`` (N, 3) is the force on the frame at the times t (N,), linear in between;
    each band f (1 -+ u) is sampled at ``count`` frequencies.
    """
    frame_force = np.asarray(frame_force, dtype=float)
    bands = np.array([band_frequencies(mode.frequency, frequency_uncertainty, count)
                      for mode in modes])
    # einsum, not @: OpenBLAS's threaded complex product stalls next to HiGHS's worker thread
    amplitudes = np.array([
        np.abs(np.einsum('fn,n->f', residual_weights(t, 2.0 * np.pi * band, mode.damping),
                         frame_force @ np.asarray(mode.direction, dtype=float)
                         / mode.modal_mass))
        for mode, band in zip(modes, bands)])
    return bands.reshape(len(modes), count), amplitudes.reshape(len(modes), count)


def band_residuals(t, frame_force, modes, frequency_uncertainty, count=CHECK_FREQUENCIES):
    """Worst residual amplitude (m) of each mode over its band, (modes,): see band_amplitudes."""
    return band_amplitudes(t, frame_force, modes, frequency_uncertainty, count)[1].max(
        axis=1, initial=0.0)


@dataclass(frozen=True)
class _Mode:
    """A mode of the cache key, with the attributes of model/frame.FrameMode."""

    direction: tuple
    frequency: float
    damping: float
    modal_mass: float


@dataclass(frozen=True)
class _Optimum:
    """
    The LP's answer: a_k (N,), its peak and worst band residuals (modes,) (m).

    ``accelerations`` is None when no law passes: its peak would exceed MAX_PEAK, or the fine
    grid still breaks the tolerance after MAX_CUTS cuts.  ``bands``: the LP's frequencies.
    """

    accelerations: np.ndarray
    peak: float
    worst: np.ndarray
    bands: list


@functools.lru_cache(maxsize=LAW_CACHE_SIZE)
def _solve(move):
    optimum = _optimum(move)
    if optimum.accelerations is None:
        raise _impossible(move, optimum.bands)
    return piecewise_linear_law(_nodes(move), optimum.accelerations, optimum.peak,
                                optimum.worst)


def piecewise_linear_law(nodes, accelerations, lp_peak, band_residuals):
    """Return the ShapedLaw whose sigma'' is ``accelerations`` at ``nodes``, linear between."""
    slope = np.diff(accelerations) / np.diff(nodes)
    sigma = PPoly(np.array([slope, accelerations[:-1]]), nodes).antiderivative(2)
    sigma.c.flags.writeable = False  # shared by every caller of a cache
    sigma.x.flags.writeable = False
    return ShapedLaw(sigma, float(lp_peak), tuple(np.asarray(band_residuals).tolist()))


def _optimum(move):
    """
    Solve the LP, with the fine-grid check of every band (:class:`_Optimum`).

    Charnes-Cooper form: b = a / p and q = 1 / p turn |a_k| <= p into the bounds |b_k| <= 1
    and min p into max q = sigma_b(1).  A band whose fine-grid residual breaks the tolerance
    gets the frequencies of its broken local maxima added, and the LP is solved again.
    """
    bands = [band_frequencies(mode.frequency, move.uncertainty, band_count(
        mode.frequency, move.uncertainty, move.duration, BAND_DENSITY)) for mode in move.modes]
    nodes = _nodes(move)
    rest, rest_values = rest_rows(nodes, move.jerk_max is not None)
    bounds = np.tile([-1.0, 1.0], (len(nodes) + 1, 1))
    bounds[-1] = (0.0, np.inf)
    if move.jerk_max is not None:
        bounds[[0, -2]] = 0.0  # sigma'' starts and ends at 0: no step of jerk at rest
    objective = np.zeros(len(nodes) + 1)
    objective[-1] = -1.0
    for _ in range(MAX_CUTS + 1):
        residual, jerk, jerk_limits = _bound_rows(move, nodes, bands)
        rows = np.vstack([residual, np.hstack([jerk, -jerk_limits[:, None]])])
        result = linprog(objective, rows, np.zeros(len(rows)),
                         np.hstack([rest[:2], [[0.0], [-1.0]]]), [0.0, 0.0], bounds,
                         method='highs', options=HIGHS_OPTIONS)
        if result.status != 0 or result.x[-1] * MAX_PEAK < 1.0:
            return _Optimum(None, np.inf, None, bands)
        accelerations = on_rest(result.x[:-1] / result.x[-1], rest, rest_values)
        force = np.outer(accelerations, move.displacement) * (-move.moving_mass
                                                              / move.duration ** 2)
        fine, amplitudes = band_amplitudes(nodes * move.duration, force, move.modes,
                                           move.uncertainty)
        broken = amplitudes > move.tolerance * (1.0 + CHECK_SLACK)
        if not broken.any():
            return _Optimum(accelerations, 1.0 / result.x[-1],
                            amplitudes.max(axis=1, initial=0.0), bands)
        padded = np.pad(amplitudes, ((0, 0), (1, 1)), constant_values=-np.inf)
        peaks = broken & (amplitudes >= padded[:, :-2]) & (amplitudes >= padded[:, 2:])
        bands = [np.append(band, frequencies[peak])
                 for band, frequencies, peak in zip(bands, fine, peaks)]
    return _Optimum(None, np.inf, None, bands)


def _impossible(move, bands):
    """Build the PlanningError of a move no law passes: what binds, the shortest passing T."""
    shortest = _shortest_duration(move)
    advice = ('no duration up to the search limit passes' if shortest is None else
              f'the shortest duration that passes is {shortest:.4f} s (bisection to '
              f'{DURATION_TOLERANCE * 1e3:g} ms)')
    length = float(np.linalg.norm(move.displacement))
    jerk_alone = None if move.jerk_max is None else _optimum(replace(move, modes=()))
    if jerk_alone is not None and jerk_alone.accelerations is None:
        trapezoid = (32.0 * length / move.jerk_max) ** (1.0 / 3.0)
        message = (f'jerk_max = {move.jerk_max:g} m/s^3 cannot move the CoM {length:.4g} m '
                   f'from rest to rest in {move.duration:.4f} s (the trapezoid needs '
                   f'{trapezoid:.4f} s); {advice}')
    else:
        index, frequency, least = _binding_mode(move, bands)
        mode = move.modes[index]
        message = (f'the shaped law cannot keep mode {index} (direction '
                   f'{list(mode.direction)}, {mode.frequency:g} Hz -+ '
                   f'{move.uncertainty * 100:g} %) below residual_tolerance = '
                   f'{move.tolerance:g} m in {move.duration:.4f} s: near {frequency:.2f} Hz '
                   f"the least residual with a peak |sigma''| <= {MAX_PEAK:g} is "
                   f'{least:.3g} m; {advice}')
    error = PlanningError(message)
    error.shortest_duration = shortest
    return error


def _binding_mode(move, bands):
    """
    Index, band frequency and least residual (m) of the mode that binds.

    The LP min rho s.t. |z_m(f)| <= rho tol at the frequencies ``bands``, |a_k| <= MAX_PEAK
    and the rest and jerk constraints gives the least residual; its largest dual names the
    binding mode and frequency.
    """
    nodes = _nodes(move)
    rest, rest_values = rest_rows(nodes, move.jerk_max is not None)
    residual, jerk, jerk_limits = _bound_rows(move, nodes, bands)
    objective = np.zeros(len(nodes) + 1)
    objective[-1] = 1.0
    bounds = np.tile([-MAX_PEAK, MAX_PEAK], (len(nodes) + 1, 1))
    bounds[-1] = (0.0, np.inf)
    rows = np.vstack([residual, np.hstack([jerk, np.zeros((len(jerk), 1))])])
    result = linprog(objective, rows, np.r_[np.zeros(len(residual)), jerk_limits],
                     np.hstack([rest, np.zeros((len(rest), 1))]), rest_values, bounds,
                     method='highs', options=HIGHS_OPTIONS)
    duals = np.abs(result.ineqlin.marginals[:len(residual)]).reshape(-1, POLYGON_SIDES).sum(1)
    owners = np.repeat(np.arange(len(bands)), [len(band) for band in bands])
    row = int(duals.argmax())
    return int(owners[row]), float(np.concatenate(bands)[row]), result.x[-1] * move.tolerance


def _shortest_duration(move):
    """Shortest duration (s) that passes: grow by 3/2 until one passes, then bisect."""
    low, high = move.duration, None
    for _ in range(MAX_SEARCH_STEPS):
        trial = 1.5 * low if high is None else 0.5 * (low + high)
        if _optimum(replace(move, duration=trial)).accelerations is None:
            low = trial
        else:
            high = trial
        if high is not None and high - low <= DURATION_TOLERANCE:
            return high
    return high


def _nodes(move):
    return sample_times(move.duration, move.rate) / move.duration


def _modal_scales(move):
    """Modal force per unit sigma'' (m/s^2) of each mode: -M (D . d_m) / (T^2 m_m)."""
    return [-move.moving_mass * float(np.dot(move.displacement, mode.direction))
            / (move.duration ** 2 * mode.modal_mass) for mode in move.modes]


def rest_rows(nodes, pinned_ends):
    """
    Rows E and values e of E a = e: sigma'(1) = 0, sigma(1) = 1 (sigma(0) = sigma'(0) = 0).

    sigma'(1) = int sigma'' and sigma(1) = int (1 - tau) sigma'', exact for a piecewise linear
    sigma''.  With ``pinned_ends``, two more rows a_0 = a_(N-1) = 0.
    """
    step, left = np.diff(nodes), 1.0 - nodes[:-1]
    rest = np.zeros((4 if pinned_ends else 2, len(nodes)))
    rest[0, :-1] = 0.5 * step
    rest[0, 1:] += 0.5 * step
    rest[1, :-1] = step * (0.5 * left - step / 6.0)
    rest[1, 1:] += step * (0.5 * left - step / 3.0)
    if pinned_ends:
        rest[2, 0] = rest[3, -1] = 1.0
    return rest, np.r_[0.0, 1.0, np.zeros(len(rest) - 2)]


def _bound_rows(move, nodes, bands):
    """
    Residual rows (rows, N + 1), jerk rows (rows, N) and the jerk rows' bounds (rows,).

    Residual: [Re(e^(-i theta_j) z_m(f) / tol) per a_k, -cos(pi / K)] for every mode, band
    frequency f and polygon side j, divided by tol to be of order 1 for the solver.  Jerk:
    +-(a_(k+1) - a_k) <= J T^3 (tau_(k+1) - tau_k) / |D|, as the physical jerk along D is
    |D| sigma'''(tau) / T^3 with sigma''' constant on each interval (no rows without J).
    """
    t = nodes * move.duration
    turns = np.exp(-2j * np.pi * np.arange(POLYGON_SIDES) / POLYGON_SIDES)[None, :, None]
    residual = [(residual_weights(t, 2.0 * np.pi * band, mode.damping)[:, None, :] * turns)
                .real.reshape(-1, len(t)) * (scale / move.tolerance)
                for mode, band, scale in zip(move.modes, bands, _modal_scales(move))]
    residual = np.vstack(residual) if residual else np.zeros((0, len(t)))
    residual = np.hstack([residual, np.full((len(residual), 1),
                                            -math.cos(math.pi / POLYGON_SIDES))])
    if move.jerk_max is None:
        return residual, np.zeros((0, len(nodes))), np.zeros(0)
    difference = np.diff(np.eye(len(nodes)), axis=0)
    limit = (move.jerk_max * move.duration ** 3 / np.linalg.norm(move.displacement)
             * np.diff(nodes))
    return residual, np.vstack([difference, -difference]), np.r_[limit, limit]


def on_rest(accelerations, rest, values):
    """Project the LP's a onto E a = e exactly (least change): the law ends at rest at 1."""
    gap = values - rest @ accelerations
    return accelerations + rest.T @ np.linalg.solve(rest @ rest.T, gap)


def _mode_key(modes):
    key = []
    for index, mode in enumerate(modes):
        direction = np.asarray(mode.direction, dtype=float).reshape(3)
        if not np.all(np.isfinite(direction)) or abs(np.linalg.norm(direction) - 1.0) > 1e-6:
            raise RobotDescriptionError(f'modes[{index}].direction = {direction.tolist()} '
                                        'must be a unit vector')
        _fraction(f'modes[{index}].damping', mode.damping)
        key.append(_Mode(tuple(_round(x) for x in direction),
                         _round(_positive(f'modes[{index}].frequency', mode.frequency,
                                          RobotDescriptionError)),
                         _round(mode.damping),
                         _round(_positive(f'modes[{index}].modal_mass', mode.modal_mass,
                                          RobotDescriptionError))))
    return tuple(key)


def _positive(name, value, error):
    if not _is_number(value) or not math.isfinite(value) or value <= 0.0:
        raise error(f'{name} = {value!r} must be a finite number > 0')
    return float(value)


def _fraction(name, value):
    if not _is_number(value) or not 0.0 <= value < 1.0:
        raise RobotDescriptionError(f'{name} = {value!r} must be a number in [0, 1)')


def _is_number(value):
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _round(value):
    """
    12 significant digits: requests equal to that precision share a cache entry.

    Duration and rate are kept exact: they set the nodes, at which the law must be exact.
    """
    return float(f'{value:.12g}')
