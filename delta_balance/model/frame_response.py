"""
Exact response of the frame's modes to a force sampled at possibly uneven times.

The force is taken linear between samples (first-order hold) and each mode is integrated in
closed form over every interval, so the hold is the only approximation.  The functions take
plain arrays: a plan's (t, shaking_force) and a measured, tared wrench series alike.  The
frame starts at rest at t[0]; after t[-1] the force is zero and the modes vibrate freely.
"""

from dataclasses import dataclass
import math

import numpy as np

BAND_SPACING = 0.09  # the exact check's band frequencies are at most BAND_SPACING / T Hz apart
_EVEN_STEPS = 1e-12  # relative spread of the sample steps below which they are one step
_MAX_GROWTH = 500.0  # largest zeta w (t - t_b) inside one block of the cumulative sum
_BOTH_SIGNS = np.array([1.0, -1.0])[:, None, None]


@dataclass(frozen=True)
class FrameState:
    """Displacement (m) and velocity (m/s) of each of K modes at one instant, (K,) each."""

    displacements: np.ndarray
    velocities: np.ndarray


@dataclass(frozen=True)
class FrameResponse:
    """Displacements (m) and velocities (m/s) of K modes at the N sample times ``t``, (N, K)."""

    t: np.ndarray
    displacements: np.ndarray
    velocities: np.ndarray

    @property
    def end_displacements(self):
        """Displacement of each mode at t[-1], (K,)."""
        return self.displacements[-1]

    @property
    def end_velocities(self):
        """Velocity of each mode at t[-1], (K,)."""
        return self.velocities[-1]

    @property
    def end_state(self):
        """Return the FrameState at t[-1]."""
        return FrameState(self.displacements[-1], self.velocities[-1])


def modal_response(frame, t, force, initial=None):
    """
    Response of every mode of ``frame`` to ``force`` (N, 3) N at times ``t`` (N,) s.

    The modes start at rest at t[0], or in the FrameState ``initial``: its free vibration adds.
    """
    t, force = _series(t, force)
    omega, damping, mass, directions = _mode_arrays(frame)
    displacements, velocities = oscillator_response(t, force @ directions.T / mass, omega,
                                                    damping)
    if initial is not None:
        free = free_response(frame, t, initial)
        displacements, velocities = (displacements + free.displacements,
                                     velocities + free.velocities)
    return FrameResponse(t, displacements, velocities)


def free_response(frame, t, state):
    """
    Return the free vibration of the modes from the FrameState ``state`` at t[0], at ``t``.

    In closed form: q = x' - conj(lambda) x evolves as q(t) = e^(lambda (t - t[0])) q(t[0]).
    """
    t = np.asarray(t, dtype=float)
    omega, damping, _, _ = _mode_arrays(frame)
    lam = _eigenvalue(omega, damping)
    start = (np.asarray(state.velocities, dtype=float)
             - lam.conjugate() * np.asarray(state.displacements, dtype=float))
    displacements, velocities = _states(np.exp(lam * (t - t[0])[:, None]) * start, lam)
    return FrameResponse(t, displacements, velocities)


def frame_reaction(frame, t, force, riding_mass, initial=None):
    r"""
    Return the force (N, 3) N that the robot puts on its compliant ``frame`` at times ``t``.

    ``t`` (N,) s; ``force`` (N, 3) is its shaking force on a rigid base, which drives the
    modes (their modal masses include what rides on them).  The robot's ``riding_mass`` M
    (kg, scalar or (N,)), the mass that the shaking force accelerates, rides on the base,
    which accelerates by a = sum_k d_k x_k'' with x_k'' = F . d_k / m_k - 2 zeta_k w_k x_k'
    - w_k^2 x_k: to move with it the robot pushes on the base by M a less, F - M a.  The
    modes start at rest, or in the FrameState ``initial`` (the ringing of what came before).
    """
    response = modal_response(frame, t, force, initial)
    omega, damping, mass, directions = _mode_arrays(frame)
    accelerations = (np.asarray(force, dtype=float) @ directions.T / mass
                     - 2.0 * damping * omega * response.velocities
                     - omega ** 2 * response.displacements)
    return force - np.asarray(riding_mass, dtype=float)[..., None] * (accelerations @ directions)


def peak_frame_reaction(frame, t, force, riding_mass, initial=None):
    """
    Peak of :func:`frame_reaction` (N), at the samples and halfway between them.

    A mode that rings at a tenth of the sample rate swings the force on the frame by a few
    per cent between two samples; the midpoints, where a simulator's step reports its
    constraint force, see that swing.  The force is linear between samples, as everywhere.
    """
    t, force, riding_mass = with_midpoints(t, force, np.broadcast_to(
        np.asarray(riding_mass, dtype=float), np.shape(t)))
    reaction = frame_reaction(frame, t, force, riding_mass, initial)
    return float(np.linalg.norm(reaction, axis=1).max())


def with_midpoints(t, *series):
    """Return ``t`` (N,) and each series (N, ...) with the midpoint of every interval added."""
    refined = []
    for values in (t,) + series:
        values = np.asarray(values)
        fine = np.empty((2 * len(values) - 1,) + values.shape[1:],
                        dtype=np.result_type(values, float))
        fine[::2] = values
        fine[1::2] = 0.5 * (values[:-1] + values[1:])
        refined.append(fine)
    return tuple(refined)


def frame_reaction_basis(frame, t, forces, riding_mass, midpoints=False):
    """
    :func:`frame_reaction` of each of V shaking-force series ``forces`` (N, 3, V): (N, 3, V).

    The frame's response is linear in the force, so this is the matrix that takes the
    weights of V basis series to the force on the frame.  ``riding_mass`` M (kg) is a scalar.
    With ``midpoints``, at the samples and halfway between them, in time order (2N - 1, 3, V),
    as :func:`peak_frame_reaction` takes them: each midpoint half a hold step from its sample.
    """
    t, forces = np.asarray(t, dtype=float), np.asarray(forces, dtype=float)
    omega, damping, mass, directions = _mode_arrays(frame)
    loads = np.swapaxes(directions @ forces, 1, 2) / mass  # (N, V, K): V columns a mode
    shape = loads.shape
    accelerations = _modal_accelerations(t, loads.reshape(len(t), -1), np.tile(omega, shape[1]),
                                         np.tile(damping, shape[1]), midpoints)
    if midpoints:
        forces = with_midpoints(t, forces)[1]
    return forces - float(riding_mass) * np.swapaxes(
        accelerations.reshape((len(forces),) + shape[1:]) @ directions, 1, 2)


def axis_reaction_basis(frame, t, series, riding_mass, midpoints=False):
    """
    :func:`frame_reaction_basis` of each of V series ``series`` (N, V) N along x, y and z.

    Returns (N, 3, 3 V), or at the midpoints too as there, column 3 v + axis: the shaking
    force series[:, v] along that axis.  Each mode responds to a series along any axis as
    to the series itself times the direction's component, so the modes' response is formed
    for the V series, not for all 3 V forces.
    """
    t, series = np.asarray(t, dtype=float), np.asarray(series, dtype=float)
    omega, damping, mass, directions = _mode_arrays(frame)
    count = series.shape[1]
    loads = (series[:, :, None] / mass).reshape(len(t), -1)  # (N, V K)
    accelerations = _modal_accelerations(t, loads, np.tile(omega, count),
                                         np.tile(damping, count), midpoints)
    if midpoints:
        series = with_midpoints(t, series)[1]
    # the base's acceleration, sum_k d_k (d_k . e_axis) a_k, of each series and axis
    pairs = (directions[:, :, None] * directions[:, None, :]).reshape(len(mass), 9)
    reaction = -float(riding_mass) * (accelerations.reshape(-1, len(mass)) @ pairs)
    reaction = reaction.reshape(len(series), count, 3, 3)
    reaction[:, :, np.arange(3), np.arange(3)] += series[:, :, None]
    reaction = np.ascontiguousarray(reaction.transpose(0, 2, 1, 3))
    return reaction.reshape(len(series), 3, 3 * count)


def _modal_accelerations(t, loads, omega, damping, midpoints):
    """
    Return x'' of modes (w, zeta: (F,) each) under the loads (N, F) m/s^2: (N, F) or (2N - 1, F).

    From rest at t[0], linear between samples, exact; with ``midpoints`` halfway too.
    """
    lam = _eigenvalue(omega, damping)
    q = _propagate(t, *_hold_steps(t, loads, lam), -lam.real)
    if midpoints:
        rising, holding, half_decay, which = _hold_factors(0.5 * (t[1:] - t[:-1]), lam)
        _, q, loads = with_midpoints(t, q, loads)
        q[1::2] = (half_decay[which] * q[:-1:2] + loads[1::2] * rising[which]
                   + loads[:-1:2] * holding[which])
    displacements, velocities = _states(q, lam)
    return loads - 2.0 * damping * omega * velocities - omega ** 2 * displacements


def oscillator_response(t, load, omega, damping):
    r"""
    Solve x'' + 2 zeta w x' + w^2 x = load from rest at t[0], exactly for a piecewise-linear load.

    ``load`` (N, F) m/s^2 at times ``t`` (N,), ``omega`` w and ``damping`` zeta (F,); returns
    x and x', each (N, F).  With lambda = -zeta w + i w_d, q = x' - conj(lambda) x obeys
    q' = lambda q + load, so over an interval of length h, with z = lambda h,

    .. math:: q_{k+1} = e^z q_k + w_k, \quad
              w_k = h [g_{k+1} \phi_1(z) + (g_k - g_{k+1}) \phi_2(z)],
              \phi_1 = (e^z - 1) / z, \quad \phi_2 = (e^z (z - 1) + 1) / z^2,

    the exact first-order-hold step; x = Im q / w_d and x' = Re q - zeta w x.
    """
    lam = _eigenvalue(omega, damping)
    steps, decay = _hold_steps(t, load, lam)
    return _states(_propagate(t, steps, decay, -lam.real), lam)


def residual_spectrum(t, load, omega, damping):
    """
    Residual amplitude (F,) m that each column of ``load`` (N, F) m/s^2 leaves on its mode.

    The arguments are those of :func:`oscillator_response`; only the end state is formed.
    """
    lam = _eigenvalue(omega, damping)
    return np.abs(_end_state(*_hold_steps(t, load, lam))) / lam.imag  # A = |q| / w_d


def residual_weights(t, omega, damping):
    """
    Complex weights W (F, N) of a mode's residual: z = W @ g, |z| its free amplitude after t[-1].

    A load g (N,) m/s^2 at the times ``t`` (N,), linear in between, drives each of F modes
    (``omega`` (F,), ``damping`` (F,) or one for all) from rest at t[0]; z = q / w_d =
    (x' + zeta w x) / w_d + i x at t[-1] is the end state of :func:`oscillator_response` as
    a linear map of the samples: an LP's rows.
    """
    t = np.asarray(t, dtype=float)
    lam = _eigenvalue(np.asarray(omega, dtype=float), damping)
    rising, holding, decay, which = _hold_factors(t[1:] - t[:-1], lam)
    carry = _carry(decay[which])
    weights = np.zeros((len(t), len(lam)), dtype=complex)
    weights[:-1] = holding[which] * carry
    weights[1:] += rising[which] * carry
    return weights.T / lam.imag[:, None]


def residual_amplitude(displacement, velocity, omega, damping):
    """
    Amplitude A = sqrt(x^2 + ((x' + zeta w x) / w_d)^2) of the free vibration from (x, x').

    Arrays broadcast; the free vibration is x(t) = A e^(-zeta w t) sin(w_d t + phi).
    """
    damped = omega * np.sqrt(1.0 - damping ** 2)
    return np.hypot(displacement, (velocity + damping * omega * displacement) / damped)


def free_vibration_peak(displacement, velocity, omega, damping):
    """
    Largest |x| of the free vibration that starts from (x, x') (arrays broadcast).

    That is |x| at the start or at the first turn of x = A e^(-zeta w t) sin(w_d t + phi).
    """
    lam = _eigenvalue(omega, damping)
    return _free_peak(velocity - lam.conjugate() * displacement, lam)


def free_force_bound(frame, state, riding_mass):
    """
    Bound (N) of the force on ``frame`` of its free vibration from the FrameState ``state``.

    A robot of ``riding_mass`` M (kg) at rest on the base pushes on it by -M a, and each
    mode's |x''| <= w^2 A (1 + 2 zeta) with A its free amplitude.
    """
    omega, damping, _, _ = _mode_arrays(frame)
    amplitudes = residual_amplitude(np.asarray(state.displacements),
                                    np.asarray(state.velocities), omega, damping)
    return float(riding_mass * np.sum(omega ** 2 * amplitudes * (1.0 + 2.0 * damping)))


def settling_time(amplitude, omega, damping, tolerance):
    """
    Time (s) for the envelope A e^(-zeta w t) to fall below ``tolerance`` for good.

    ln(A / tolerance) / (zeta w); 0 if A <= tolerance; inf if undamped and A > tolerance.
    """
    with np.errstate(divide='ignore', invalid='ignore'):
        time = np.log(np.divide(amplitude, tolerance)) / np.multiply(damping, omega)
    return np.where(np.less_equal(amplitude, tolerance), 0.0, time)


def band_count(frequency, uncertainty, duration, density=None):
    """
    Return how many frequencies sample the band f (1 -+ u) of a force lasting ``duration`` T.

    An LP's rows take ``density`` per 1 / T of band width.  The exact check (no density)
    takes an odd count, so that f is one of them, spaced by at most BAND_SPACING / T: the
    residual is the magnitude of a transform of the force, a function of frequency of
    exponential type pi T; by Bernstein's inequality it keeps cos(pi T df) of its largest
    value df away from it (exactly so undamped), so a maximum half a spacing from the nearest
    sample is missed by at most 1 - cos(0.045 pi) = 1 %.
    """
    if density is None:
        return 2 * math.ceil(uncertainty * frequency * duration / BAND_SPACING) + 1
    return 1 + math.ceil(density * 2.0 * uncertainty * frequency * duration)


def band_frequencies(frequency, uncertainty, count):
    """Return ``count`` frequencies (Hz) evenly spaced over f (1 -+ u), f itself for count 1."""
    if count == 1:
        return np.array([float(frequency)])
    unit = np.arange(count) * (2.0 / (count - 1)) - 1.0  # np.linspace(-1, 1) without its
    unit[-1] = 1.0  # overhead, to the last bit
    return frequency * (1.0 + uncertainty * unit)


def frame_figures(frame, t, force):
    """
    Per-mode and worst figures of the frame under ``force`` (N, 3) N at times ``t`` (N,) s.

    Returns the JSON-ready dict of ``delta-balance plan --json``: ``frame``, one entry per
    mode (peak displacement during the force, between samples too, and in the free vibration
    after it; residual amplitude at f and worst over f (1 +- u); settling time after t[-1]),
    and ``frame_residual_amplitude``, ``frame_worst_residual_amplitude``,
    ``frame_settling_time``, the worst over modes.  m and s.  The bands share one pass of FOH
    steps, and each mode's full response is that of the middle of its band.
    """
    t, force = _series(t, force)
    omega, damping, mass, directions = _mode_arrays(frame)
    uncertainty = frame.frequency_uncertainty
    bands = [band_frequencies(mode.frequency, uncertainty,
                              band_count(mode.frequency, uncertainty, t[-1] - t[0]))
             for mode in frame.modes]
    sizes = np.array([len(band) for band in bands])
    first = np.cumsum(sizes) - sizes
    nominal = first + sizes // 2  # f itself, the middle of its odd band
    column = np.repeat(np.arange(len(bands)), sizes)
    lam = _eigenvalue(2.0 * math.pi * np.concatenate(bands), damping[column])
    steps, decay = _hold_steps(t, (force @ directions.T / mass)[:, column], lam)
    residuals = np.abs(_end_state(steps, decay)) / lam.imag  # A = |q| / w_d
    residual, worst = residuals[nominal], np.maximum.reduceat(residuals, first)
    lam = lam[nominal]
    q = _propagate(t, steps[:, nominal], decay[:, nominal], -lam.real)
    during = _peak_between_samples(t, *_states(q, lam))
    after = _free_peak(q[-1], lam)
    settle = settling_time(residual, omega, damping, frame.settle_tolerance)
    rows = zip(frame.modes, during.tolist(), after.tolist(), residual.tolist(), worst.tolist(),
               settle.tolist())
    modes = [{
        'direction': mode.direction.tolist(),
        'frequency': mode.frequency,
        'peak_displacement': max(peak_during, peak_after),
        'peak_displacement_during': peak_during,
        'peak_displacement_after': peak_after,
        'residual_amplitude': amplitude,
        'worst_residual_amplitude': worst_amplitude,
        'settling_time': settle_time,
    } for mode, peak_during, peak_after, amplitude, worst_amplitude, settle_time in rows]
    return {
        'frame': modes,
        'frame_residual_amplitude': max(mode['residual_amplitude'] for mode in modes),
        'frame_worst_residual_amplitude': max(mode['worst_residual_amplitude']
                                              for mode in modes),
        'frame_settling_time': max(mode['settling_time'] for mode in modes),
    }


def _eigenvalue(omega, damping):
    """Return lambda = -zeta w + i w_d, the eigenvalue of the mode's free vibration."""
    return omega * (-damping + 1j * np.sqrt(1.0 - damping ** 2))


def _hold_steps(t, load, lam):
    """Return the FOH steps w_k and the factors e^(lambda h_k) of every interval, (N - 1, F)."""
    rising, holding, decay, which = _hold_factors(t[1:] - t[:-1], lam)
    load = load.astype(complex)  # one cast, not one per product
    steps = load[1:] * rising[which] + load[:-1] * holding[which]
    return steps, decay[which] if len(which) > 1 else np.broadcast_to(decay, steps.shape)


def _hold_factors(step, lam):
    """
    Return the FOH factors of each distinct step h (G, F) and the group of each ``step`` (M,).

    The factors are h (phi_1 - phi_2), h phi_2 and e^(lambda h): over an interval of step h,
    w_k = g_(k+1) h (phi_1 - phi_2) + g_k h phi_2.
    """
    # a few distinct steps (a plan's, or plans joined): each one's phi once
    distinct, which = np.unique(np.round(step / step.max(), 12), return_inverse=True)
    if distinct[-1] - distinct[0] <= _EVEN_STEPS:
        which = np.zeros(len(step), dtype=int)
    step = (np.bincount(which, step) / np.bincount(which))[:, None]  # each group's mean
    z = lam * step
    expm1 = np.expm1(z)
    phi2 = (z * expm1 + z - expm1) / z ** 2
    return step * (expm1 / z - phi2), step * phi2, expm1 + 1.0, which


def _propagate(t, steps, decay, decay_rate):
    """
    Sum q_{k+1} = e^z q_k + w_k from q_0 = 0 in closed form: q (N, F).

    q_j = e^{lambda (t_j - t_b)} (q_b + sum_{k<j} w_k e^{-lambda (t_{k+1} - t_b)}), with
    e^{lambda (t_j - t_b)} the cumulative product of the intervals' e^z, in blocks of time
    short enough for e^{zeta w (t - t_b)} to stay finite (one block for a move).
    """
    q = np.zeros((len(t), steps.shape[1]), dtype=complex)
    blocks = math.ceil(decay_rate.max() * (t[-1] - t[0]) / _MAX_GROWTH)
    bounds = (0, len(t) - 1) if blocks <= 1 else np.unique(
        np.searchsorted(t, np.linspace(t[0], t[-1], blocks + 1)))
    for first, last in zip(bounds[:-1], bounds[1:]):
        growth = np.cumprod(decay[first:last], axis=0)  # e^(lambda (t_j - t_first))
        q[first + 1:last + 1] = growth * (q[first] + np.cumsum(steps[first:last] / growth,
                                                               axis=0))
    return q


def _end_state(steps, decay):
    """Return q at t[-1], sum_k w_k e^(lambda (t[-1] - t_{k+1})), (F,): every factor decays."""
    return (steps * _carry(decay)).sum(axis=0)


def _carry(decay):
    """Return e^(lambda (t[-1] - t_{k+1})) of every interval k, (N - 1, F), from its e^z."""
    carry = np.ones(decay.shape, dtype=complex)
    np.cumprod(decay[:0:-1], axis=0, out=carry[-2::-1])
    return carry


def _states(q, lam):
    """Return x = Im q / w_d and x' = Re q - zeta w x from q = x' - conj(lambda) x."""
    displacement = q.imag / lam.imag
    return displacement, q.real + lam.real * displacement


def _free_peak(q, lam):
    """
    Return the largest |x| of the free vibration from q = x' - conj(lambda) x.

    x = A e^(-zeta w t) sin(w_d t + phi) with A = |q| / w_d and phi = arg q turns where
    w_d t + phi = arccos(zeta) = arg(-conj(lambda)) mod pi, with |x| = A sqrt(1 - zeta^2)
    e^(-zeta w t) there; the first turn is the largest, unless |x| is falling at the start,
    when the start itself may be.
    """
    turn = np.mod(np.angle(-lam.conjugate()) - np.angle(q), math.pi) / lam.imag
    return np.maximum(np.abs(q.imag), np.abs(q) * (lam.imag / np.abs(lam))
                      * np.exp(lam.real * turn)) / lam.imag


def _peak_between_samples(t, displacement, velocity):
    """
    Largest |x| (K,) over [t[0], t[-1]], between samples by the cubic Hermite through (x, x').

    The states at the samples are exact, so the cubic's error is O((w h)^4) of the amplitude.
    On an interval, with s in [0, 1], x = x0 + m0 s + b s^2 + c s^3 turns where
    m0 + 2 b s + 3 c s^2 = 0.
    """
    x0, rise = displacement[:-1], displacement[1:] - displacement[:-1]
    step = (t[1:] - t[:-1])[:, None]
    m0 = step * velocity[:-1]
    both = m0 + step * velocity[1:]
    b, c = 3.0 * rise - m0 - both, both - 2.0 * rise
    with np.errstate(divide='ignore', invalid='ignore'):
        turns = (_BOTH_SIGNS * np.sqrt(b * b - 3.0 * c * m0) - b) / (3.0 * c)  # (2, N-1, K)
    s = np.minimum(np.maximum(turns, 0.0), 1.0)  # a turn outside the interval: its end; NaN
    between = np.fmax.reduce(np.abs(x0 + s * (m0 + s * (b + s * c))), axis=(0, 1))
    return np.fmax(np.abs(displacement).max(axis=0), between)  # ... when there is none


def _mode_arrays(frame):
    """Return w (K,), zeta (K,), modal masses (K,) and unit directions (K, 3) of the modes."""
    modes = frame.modes
    return (np.array([mode.omega for mode in modes]),
            np.array([mode.damping for mode in modes]),
            np.array([mode.modal_mass for mode in modes]),
            np.array([mode.direction for mode in modes]))


def _series(t, force):
    """Check a force series: ``t`` (N,) strictly increasing, N >= 2, ``force`` (N, 3), finite."""
    t, force = np.asarray(t, dtype=float), np.asarray(force, dtype=float)
    if t.ndim != 1 or len(t) < 2 or force.shape != (len(t), 3):
        raise ValueError(f'a force series needs t (N,) with N >= 2 and force (N, 3), not '
                         f'{t.shape} and {force.shape}')
    if not (np.isfinite(t).all() and np.isfinite(force).all()):
        raise ValueError('a force series must be finite')
    rising = t[1:] > t[:-1]
    if not rising.all():
        index = int(np.argmin(rising))
        raise ValueError(f'the times of a force series must increase: t[{index + 1}] = '
                         f'{t[index + 1]:.9g} s follows t[{index}] = {t[index]:.9g} s')
    return t, force
