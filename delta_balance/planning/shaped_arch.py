"""
The arch shaped as a whole, with the force on the frame inside the LP: the com_shaped cycle row.

An arch is three straight CoM segments, lift, transfer and set-down, each rest to rest and run
back to back.  Each segment's law has a sigma'' that is piecewise linear on a few knots.  The
force that the robot puts on its compliant frame, F - M a (frame_response.frame_reaction), is
linear in the knots' sigma'', the frame's ringing carried across the corners, and so is each
mode's residual at the arch's end.  For fixed durations, the least peak force on the frame that
leaves every mode still at the end is one linear program (issue 16).  The LP sees the force at
the samples of the plans it will make, joined as planner.join_plans joins them, so that the
sampled plans meet what the LP promised; HiGHS keeps its basis as cuts are added and as the
durations change.  Each segment's duration is searched by a secant of its own.  The sampled
plans are checked exactly afterwards, and the LP is tightened where a check fails.
"""

from dataclasses import dataclass
import functools
import math

from delta_balance.model.frame_response import (band_count, band_frequencies, frame_figures,
                                                frame_reaction, frame_reaction_basis,
                                                peak_frame_reaction, residual_weights,
                                                with_midpoints)
from delta_balance.model.mass_model import centre_of_mass, PointMasses
from delta_balance.planning.budget import MAX_DURATION
from delta_balance.planning.move import plan_move
from delta_balance.planning.planner import check_limits, join_plans, LimitError, plan_law
from delta_balance.planning.sampling import PlanningError, sample_times
from delta_balance.planning.shaped import (CHECK_SLACK, on_rest, piecewise_linear_law,
                                           POLYGON_SIDES, rest_rows)
import highspy
import numpy as np
from threadpoolctl import ThreadpoolController

PROFILE = 'com_shaped'
ARCH_KNOTS = 36
"""Knot intervals of sigma'' over a whole arch, shared by the segments as their durations."""
MIN_SEGMENT_KNOTS = 6
FORCE_CUT_TOLERANCE = 1e-3
"""
The polyhedral norm's error: where a sample's force on the frame f exceeds its segment's peak
by more than this fraction, the plane f . f0 / |f0| <= peak is added, so |f| <= peak (1 + this).
"""
BAND_MARGIN = 1e-3
"""The LP keeps each residual this fraction below the tolerance, a margin for rounding."""
MAX_ROUNDS = 20
"""LP solves at one set of durations that add cuts before it counts as failed."""
SCALE_TOLERANCE = 3e-3
"""Relative: the search ends when its next step would shorten the arch by less than this."""
PEAK_SLACK = 1e-3
"""An LP peak this fraction over the budget passes (the exact check allows FRAME_MARGIN)."""
BAND_DENSITY = 1.0
"""The LP's first band frequencies per 1 / T of band width; the check's grid adds the rest."""
MAX_SEARCH_STEPS = 25
START_SCALE = 1.05
"""The first factor tried over each segment's bang-bang duration at the budget, rigid base."""
FRAME_MARGIN = 0.005
"""The sampled plans' force on the frame may exceed the budget by this fraction."""
SERVO_MARGIN = 0.005
"""
The LP keeps the force on the frame this fraction under the budget: the compliant
simulator's servo and its stepped frame, which the model lacks, add about that where sigma''
turns fast (doc/cycles.md).
"""
KEPT_KEYS = 32
"""Keys (shapes, payloads) that each cache of the last arch alike keeps, the latest."""
MAX_TIGHTENINGS = 6
"""Exact checks that fail and tighten the LP before the arch is refused."""
SIMPLEX_ITERATIONS = 5000
"""Dual simplex iterations after which an LP is taken as stalled (they take hundreds)."""
_TURNS = np.exp(-2j * np.pi * np.arange(POLYGON_SIDES) / POLYGON_SIDES)[None, :, None]


@dataclass(frozen=True)
class _Solution:
    """One LP's answer: the durations (s), sigma'' at each segment's knots, peaks (N) of each."""

    durations: np.ndarray
    accelerations: tuple
    peaks: np.ndarray


@dataclass(frozen=True)
class _Model:
    """
    The arch's linear maps at one set of durations, on the V knot values of sigma''.

    ``reaction`` (N, 3, V): the force on the frame at N points, over the budget, and
    ``free`` (N, 3) what the ringing the arch starts with adds to it, the points being the
    samples and the midpoints between them, each in ``segment`` at ``tau``;
    ``residuals``: each mode's complex residual z (m), (F, V), at the frequencies ``bands``:
    the exact check's band grid (frame_figures) first, then the LP's cut frequencies.
    """

    segment: np.ndarray
    tau: np.ndarray
    reaction: np.ndarray
    free: np.ndarray
    bands: list
    residuals: list
    checked: list


_FIRST_BASES = {}
"""The basis of the first LP of the last arches by shape (knot and band counts), oldest first."""


class _ArchProblem:
    """The LP of one arch at a budget (N) and a residual tolerance (m), its cuts and basis."""

    def __init__(self, robot, segments, payload, budget, tolerance, rate, ringing, asked):
        self.robot, self.frame, self.rate, self.ringing = robot, robot.frame, rate, ringing
        self.asked = asked  # N, the budget asked for, which refusals name
        self.segments, self.payload = segments, payload
        self.masses = PointMasses.of(robot, payload)
        corners = np.array([segments[0][0]] + [goal for _, goal in segments])
        steps = np.diff(centre_of_mass(robot, corners, self.masses), axis=0)
        self.lengths = np.linalg.norm(steps, axis=1)
        self.directions = steps / self.lengths[:, None]
        self.budget, self.tolerance = budget, tolerance * (1.0 - BAND_MARGIN)
        self.rigid_durations = 2.0 * np.sqrt(self.masses.total * self.lengths / budget)
        shares = self.rigid_durations / self.rigid_durations.sum()
        knots = np.maximum(MIN_SEGMENT_KNOTS, np.round(ARCH_KNOTS * shares)).astype(int)
        self.nodes = [np.linspace(0.0, 1.0, count + 1) for count in knots]
        self.sizes = [len(nodes) for nodes in self.nodes]
        self.rest = [rest_rows(nodes, False) for nodes in self.nodes]
        starts = np.cumsum([0] + self.sizes[:-1])
        self.equalities = np.zeros((2 * len(self.nodes), sum(self.sizes) + len(self.nodes)))
        for index, (start, (rest, _)) in enumerate(zip(starts, self.rest)):
            self.equalities[2 * index:2 * index + 2, start:start + rest.shape[1]] = rest
        self.rest_values = np.tile([0.0, 1.0], len(self.nodes))  # sigma'(1) = 0, sigma(1) = 1
        segment_of = np.repeat(np.arange(len(segments)), self.sizes)
        uncertainty = self.frame.frequency_uncertainty
        duration = START_SCALE * self.rigid_durations.sum()
        # rows in the order they are made, so that a basis stays valid as cuts are added: a
        # force cut is (segment, tau, direction), at the sample nearest it at any durations;
        # a band cut is (mode, frequencies)
        self.cuts = [('force', np.repeat(segment_of, 2), np.repeat(np.concatenate(self.nodes), 2),
                      np.repeat(self.directions[segment_of], 2, axis=0)
                      * np.tile([[1.0], [-1.0]], (len(segment_of), 1)))]
        self.cuts += [('band', index, band_frequencies(mode.frequency, uncertainty, band_count(
            mode.frequency, uncertainty, duration, BAND_DENSITY)), None)
            for index, mode in enumerate(self.frame.modes)]
        self.highs = highspy.Highs()
        self.highs.setOptionValue('output_flag', False)
        self.highs.setOptionValue('presolve', 'off')  # dense rows: nothing to remove
        self.highs.setOptionValue('threads', 1)
        # the first LP starts from the first basis of the last arch of its shape, if any
        self.shape = (tuple(self.sizes), tuple(len(cut[2]) for cut in self.cuts[1:]))
        self.basis = _FIRST_BASES.get(self.shape)
        self.first = True

    def series(self, durations):
        """
        Return the arch's samples as the joined plans have them: times, segment, tau (N,).

        Each segment is sampled as a plan is (sample_times), and where two meet the later
        one's first sample stands for the instant (planner.join_plans).
        """
        pieces = [sample_times(duration, self.rate) / duration for duration in durations]
        last = len(pieces) - 1
        tau = np.concatenate([piece if index == last else piece[:-1]
                              for index, piece in enumerate(pieces)])
        segment = np.concatenate([np.full(len(piece) - (index != last), index)
                                  for index, piece in enumerate(pieces)])
        offsets = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        return offsets[segment] + tau * durations[segment], segment, tau

    def interpolation(self, segment, tau):
        """Return the matrix (N, V) from sigma'' at the knots to sigma'' at the samples."""
        counts = np.array(self.sizes) - 1
        position = tau * counts[segment]
        left = np.minimum(np.floor(position).astype(int), counts[segment] - 1)
        weight = position - left
        columns = np.cumsum([0] + self.sizes[:-1])[segment] + left
        matrix = np.zeros((len(tau), sum(self.sizes)))
        rows = np.arange(len(tau))
        matrix[rows, columns] = 1.0 - weight
        matrix[rows, columns + 1] += weight
        return matrix

    def model(self, durations):
        """Return the arch's linear maps at ``durations`` (s, per segment)."""
        t, segment, tau = self.series(durations)
        interpolation = self.interpolation(segment, tau)
        mass = self.masses.total
        directions = self.directions[segment]
        # F(t) = -M S'' = s u sigma'', with s = -M L_k / T_k^2 of the sample's segment k
        force_scale = (-mass * self.lengths / durations ** 2)[segment]
        reaction = frame_reaction_basis(self.frame, t, directions[:, :, None] * (
            force_scale / self.budget)[:, None, None] * interpolation[:, None, :], mass,
            midpoints=True)
        points = with_midpoints(t)[0]
        free = np.zeros((len(points), 3)) if self.ringing is None else frame_reaction(
            self.frame, points, np.zeros((len(points), 3)), mass, self.ringing) / self.budget
        uncertainty = self.frame.frequency_uncertainty
        checked = [band_frequencies(mode.frequency, uncertainty,
                                    band_count(mode.frequency, uncertainty, t[-1]))
                   for mode in self.frame.modes]
        bands = [np.concatenate([grid] + [cut[2] for cut in self.cuts
                                          if cut[0] == 'band' and cut[1] == index])
                 for index, grid in enumerate(checked)]
        residuals = [complex_product(residual_weights(t, 2.0 * np.pi * band, mode.damping),
                                     (force_scale * (directions @ mode.direction)
                                      / mode.modal_mass)[:, None] * interpolation)
                     for mode, band in zip(self.frame.modes, bands)]
        # the force rows' points: the samples and the midpoints, each in its sample's segment
        points_tau = np.repeat(tau, 2)[:-1]
        points_tau[1::2] = 0.5 * (tau[:-1] + np.where(segment[1:] == segment[:-1], tau[1:], 1.0))
        return _Model(np.repeat(segment, 2)[:-1], points_tau, reaction, free, bands, residuals,
                      [len(grid) for grid in checked])

    def solve(self, durations):
        """Return the least peaks of the force on the frame in ``durations``, or None."""
        model = self.model(durations)
        self._load(model, durations)
        count = sum(self.sizes)
        starts = np.searchsorted(model.segment, np.arange(len(self.nodes)))
        for _ in range(MAX_ROUNDS):
            sigma, peaks = self._run(count)
            if sigma is None:
                return None
            force = model.reaction @ sigma + model.free
            known = len(self.cuts)
            self._add_force_cuts(model, force, peaks)
            self.cuts += band_cuts(model, sigma, self.tolerance)
            if len(self.cuts) == known:
                norms = np.linalg.norm(force, axis=1) * self.budget
                return _Solution(durations, tuple(np.split(sigma, np.cumsum(self.sizes)[:-1])),
                                 np.maximum.reduceat(norms, starts))
            for cut in self.cuts[known:]:
                block, upper = self._rows(model, cut)
                self.highs.addRows(len(block), np.full(len(block), -highspy.kHighsInf), upper,
                                   block.size, *dense_rows(block))
        return None

    def _rows(self, model, cut):
        """Return the LP rows of ``cut`` at the durations of ``model`` and their upper bounds."""
        kind, first, second, third = cut
        segments = len(self.nodes)
        if kind == 'force':  # n . f(t) / budget - p_k <= 0 at the sample nearest (k, tau)
            starts = np.searchsorted(model.segment, np.arange(segments + 1))
            count = starts[first + 1] - starts[first]
            ends = first == segments - 1  # only the last segment keeps its sample at tau = 1
            samples = starts[first] + np.minimum(np.rint(second * (count - ends)).astype(int),
                                                 count - 1)
            block = np.hstack([np.einsum('rd,rdv->rv', third, model.reaction[samples]),
                               -np.eye(segments)[first]])
            return block, -np.einsum('rd,rd->r', third, model.free[samples])
        block, upper = band_rows(model.bands[first], model.residuals[first], second,
                                 self.tolerance)
        return np.hstack([block, np.zeros((len(block), segments))]), upper

    def _load(self, model, durations):
        """
        Pass the LP of every cut so far to HiGHS, with the basis of the last solve.

        Its objective is sum_k T_k p_k: a segment's duration grows as its peak's square root,
        so this is the arch's duration to first order when each peak p_k is cut a little.
        """
        blocks = [self._rows(model, cut) for cut in self.cuts]
        matrix = np.vstack([self.equalities] + [block for block, _ in blocks])
        segments = len(self.nodes)
        count = matrix.shape[1] - segments
        load_lp(self.highs, matrix, np.r_[np.zeros(count), durations / durations.sum()],
                segments, self.rest_values, np.concatenate([upper for _, upper in blocks]),
                self.basis)

    def _run(self, count):
        """Solve the LP as it stands: sigma'' (count,) exactly at rest, each segment's peak."""
        x, self.basis = run_lp(self.highs)
        if x is None:
            return None, None
        if self.first:
            self.first = False
            keep_latest(_FIRST_BASES, self.shape, self.basis)
        pieces = np.split(x[:count], np.cumsum(self.sizes)[:-1])
        sigma = np.concatenate([on_rest(piece, rest, values)
                                for piece, (rest, values) in zip(pieces, self.rest)])
        return sigma, x[count:]

    def _add_force_cuts(self, model, force, peaks):
        """Cut each sample whose |f| / budget exceeds its segment's peak (``peaks``, (K,))."""
        norms = np.linalg.norm(force, axis=1)
        broken = np.flatnonzero(norms > peaks[model.segment] * (1.0 + FORCE_CUT_TOLERANCE))
        if len(broken):
            self.cuts.append(('force', model.segment[broken], model.tau[broken],
                              force[broken] / norms[broken, None]))


def load_lp(highs, matrix, cost, peaks, equalities, upper, basis):
    """
    Pass ``highs`` the LP min cost . x over the rows of ``matrix`` (dense), with ``basis``.

    Its first len(``equalities``) rows equal them, the others are <= ``upper``; the last
    ``peaks`` columns are >= 0 and the others free.  The ``basis`` of an earlier solve is
    kept where it has as many rows.
    """
    columns = matrix.shape[1]
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = columns, len(matrix)
    lp.col_cost_ = cost
    lp.col_lower_ = np.r_[np.full(columns - peaks, -highspy.kHighsInf), np.zeros(peaks)]
    lp.col_upper_ = np.full(columns, highspy.kHighsInf)
    lp.row_lower_ = np.r_[equalities, np.full(len(matrix) - len(equalities), -highspy.kHighsInf)]
    lp.row_upper_ = np.r_[equalities, upper]
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = dense_rows(matrix)
    highs.passModel(lp)
    if basis is not None and len(basis.row_status) == len(matrix):
        highs.setBasis(basis)


def run_lp(highs):
    """
    Solve the LP that ``highs`` holds: its solution and basis, (None, None) if not optimal.

    A dual simplex that stalls on the state HiGHS keeps between solves (SIMPLEX_ITERATIONS)
    is run again from its basis with that state cleared.
    """
    highs.setOptionValue('simplex_iteration_limit', SIMPLEX_ITERATIONS)
    highs.run()
    if highs.getModelStatus() == highspy.HighsModelStatus.kIterationLimit:
        basis = highs.getBasis()
        highs.clearSolver()
        highs.setBasis(basis)
        highs.run()
    if highs.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None, None
    return np.array(highs.getSolution().col_value), highs.getBasis()


def band_rows(band, residuals, frequencies, tolerance):
    """
    Return the LP rows of a mode's residual at ``frequencies`` of its ``band`` and their bounds.

    Re(e^(-i theta) z_m(f)) / tol <= cos(pi / K) for the K sides of POLYGON_SIDES: inside the
    circle |z_m(f)| <= tol; ``residuals`` (F, V) are z_m at the band's F frequencies.
    """
    rows = np.argmax(np.abs(band[:, None] - frequencies) <= 1e-9, axis=0)
    block = (residuals[rows][:, None, :] * _TURNS).real.reshape(-1, residuals.shape[1])
    return block / tolerance, np.full(len(block), math.cos(math.pi / POLYGON_SIDES))


def band_cuts(model, values, tolerance):
    """
    Return the band cuts of each local maximum on the exact check's grid above ``tolerance``.

    ``model`` has each mode's ``residuals``, ``bands`` and the ``checked`` grid's length;
    ``values`` are the LP's unknowns.  A cut is ('band', mode index, frequencies, None).
    """
    cuts = []
    for index, (residual, count) in enumerate(zip(model.residuals, model.checked)):
        amplitudes = np.abs(residual[:count] @ values)
        padded = np.pad(amplitudes, 1, constant_values=-np.inf)
        peaks = np.flatnonzero((amplitudes > tolerance * (1.0 + CHECK_SLACK))
                               & (amplitudes >= padded[:-2]) & (amplitudes >= padded[2:]))
        if len(peaks):
            cuts.append(('band', index, model.bands[index][peaks], None))
    return cuts


def complex_product(complex_matrix, real_matrix):
    """
    Return complex (F, N) @ real (N, V), as two real products.

    OpenBLAS's threaded complex product stalls next to HiGHS's worker thread.
    """
    return complex_matrix.real @ real_matrix + 1j * (complex_matrix.imag @ real_matrix)


def dense_rows(matrix):
    """Row starts, column indices and values of a dense (rows, columns) matrix, row-wise."""
    rows, columns = matrix.shape
    return (np.arange(0, matrix.size + 1, columns, dtype=np.int32),
            np.tile(np.arange(columns, dtype=np.int32), rows), matrix.ravel())


def keep_latest(cache, key, value):
    """Set ``cache[key] = value`` as its latest key, and drop its oldest past KEPT_KEYS."""
    cache.pop(key, None)
    cache[key] = value
    while len(cache) > KEPT_KEYS:
        cache.pop(next(iter(cache)))


_LAST_FACTORS = {}
"""
The duration factors of the last arch planned, by problem class, segment count and payload:
the first guess of the next, as a cell plans arches alike one after another (the latest
KEPT_KEYS).
"""


def shortest_durations(problem, lowest):
    """
    Return the shortest durations found with each segment's force on the frame in budget.

    Each segment has its own factor over its bang-bang duration at the budget, at least
    ``lowest``.  A segment's peak falls about as its factor^-2, so each factor takes a secant
    step on (log factor, log peak) of its own segment, until a passing arch's next steps
    would shorten it by less than SCALE_TOLERANCE.  The peak can jump with the duration (the
    LP's band grid changes with it).  So for one segment (com_arch's arch), a step to or past
    a factor that has passed or failed is a geometric bisection between the two, and the
    search also ends once they are within SCALE_TOLERANCE; an LP without a solution (its
    corridor or band met nowhere on that grid) fails a factor only below one that passed: a
    first guess too long can meet one.  Several segments are not
    bracketed: each one's peak moves with the others' ringing.  ``problem`` has the
    ``budget``, the ``rigid_durations``, the budget ``asked``, the ``payload`` and
    solve(durations), as _ArchProblem has them.
    """
    budget, base = problem.budget, problem.rigid_durations
    _check_durations(base, problem.asked)
    target = math.log(budget * (1.0 - 0.5 * SCALE_TOLERANCE))
    key = (type(problem).__name__, len(base), problem.payload)
    factors = np.maximum(_LAST_FACTORS.get(key, np.full(len(base), START_SCALE)), lowest)
    history, best = [], None
    failed, passing = 0.0, math.inf  # the largest factor that failed, least that passed
    for _ in range(MAX_SEARCH_STEPS):
        solution = problem.solve(factors * base)
        peaks = np.full(len(base), math.inf) if solution is None else solution.peaks
        passed = solution is not None and peaks.max() <= budget * (1.0 + PEAK_SLACK)
        if passed and (best is None or solution.durations.sum() < best.durations.sum()):
            best = solution
        if len(base) == 1:
            if passed:
                passing = min(passing, factors[0])
            elif solution is not None or math.isfinite(passing):
                failed = max(failed, factors[0])
            if passing <= failed * (1.0 + SCALE_TOLERANCE):
                return _kept(key, best, base)
        history.append((factors, peaks))
        slopes = np.full(len(base), -2.0)
        if len(history) >= 2:
            (x0, p0), (x1, p1) = history[-2], history[-1]
            with np.errstate(divide='ignore', invalid='ignore'):
                secant = (np.log(p1) - np.log(p0)) / (np.log(x1) - np.log(x0))
            usable = np.isfinite(secant) & (np.abs(np.log(x1 / x0)) > 1e-9)
            slopes = np.where(usable, np.clip(secant, -4.0, -0.5), slopes)
        with np.errstate(invalid='ignore'):
            step = np.where(np.isfinite(peaks), np.exp((target - np.log(peaks)) / slopes), 1.5)
        step = np.clip(step, 0.8, 1.5)
        if passed and base @ (factors * np.maximum(1.0 - step, 0.0)) <= (
                SCALE_TOLERANCE * base @ factors):
            return _kept(key, best, base)
        factors = np.maximum(factors * step, lowest)
        if failed > 0.0 and math.isfinite(passing) and not failed < factors[0] < passing:
            factors = np.array([math.sqrt(failed * passing)])
        _check_durations(factors * base, problem.asked)
    if best is None:
        raise PlanningError(f'the arch search found no durations within the budget '
                            f'{budget:g} N in {MAX_SEARCH_STEPS} LPs')
    return best


def _kept(key, best, base):
    """Keep the factors of ``best`` as the next search's first guess, and return it."""
    keep_latest(_LAST_FACTORS, key, best.durations / base)
    return best


def _check_durations(durations, budget):
    if durations.max() > MAX_DURATION:
        raise PlanningError(f'the shaped arch needs a segment of {durations.max():.4g} s to keep '
                            f'the force on the frame <= {budget:g} N, more than MAX_DURATION = '
                            f'{MAX_DURATION:g} s')


def shaped_arch(robot, segments, payload, max_frame_force, rate=1000.0, ringing=None):
    """
    Plan an arch's segments so that the force on the frame stays within ``max_frame_force``.

    ``segments`` are (start, goal) platform positions (m), run back to back, each rest to
    rest with its CoM on a straight line; ``payload`` kg rides on the platform.  The frame
    starts at rest or in the FrameState ``ringing``, whose free vibration counts in the force
    on the frame; every mode of ``robot.frame`` is left within its residual_tolerance over
    its band at the arch's end by the arch's own force.  Returns the Plans in order.
    Without a frame this is the bang-bang at the budget.
    """
    with blas_pools().limit(limits=1, user_api='blas'):
        return _shaped_arch(robot, segments, payload, max_frame_force, rate, ringing)


@functools.cache
def blas_pools():
    """
    Return the BLAS thread pools, held to one thread while an arch is planned.

    The LP's products are small: threads only contend, with HiGHS and with other processes.
    """
    return ThreadpoolController()


def _shaped_arch(robot, segments, payload, max_frame_force, rate, ringing):
    frame = robot.frame
    if frame is None:
        return tuple(plan_move(robot, start, goal, payload=payload, profile='com_bangbang',
                               rate=rate, max_shaking_force=max_frame_force)
                     for start, goal in segments)
    budget, tolerance, lowest = max_frame_force * (1.0 - SERVO_MARGIN), \
        frame.residual_tolerance, 0.0
    for _ in range(MAX_TIGHTENINGS):
        problem = _ArchProblem(robot, segments, payload, budget, tolerance, rate, ringing,
                               max_frame_force)
        solution = shortest_durations(problem, lowest)
        plans = _plans(problem, solution, rate)
        needed = limit_factor(robot, plans)
        if needed is not None:
            lowest = needed * (solution.durations / problem.rigid_durations).max()
            continue
        joined = join_plans(plans)
        worst = frame_figures(frame, joined.t, joined.shaking_force)[
            'frame_worst_residual_amplitude']
        peak = peak_frame_reaction(frame, joined.t, joined.shaking_force, joined.moving_mass,
                                   ringing)
        if worst <= frame.residual_tolerance * (1.0 + CHECK_SLACK) and \
                peak <= max_frame_force * (1.0 + FRAME_MARGIN):
            return plans
        tolerance *= min(1.0, frame.residual_tolerance / worst * (1.0 - BAND_MARGIN))
        budget *= min(1.0, max_frame_force / peak)
    raise PlanningError(f'the shaped arch failed its exact check {MAX_TIGHTENINGS} times: '
                        f'worst residual {worst:.3g} m (tolerance '
                        f'{frame.residual_tolerance:g} m), force on the frame {peak:.1f} N '
                        f'(budget {max_frame_force:g} N)')


def limit_factor(robot, plans):
    """None if every plan keeps the joint limits, else the factor its durations need."""
    for plan in plans:
        try:
            check_limits(robot, plan)
        except LimitError as error:
            if error.shortest_duration is None:
                raise
            return error.shortest_duration / plan.duration
    return None


def _plans(problem, solution, rate):
    return tuple(plan_law(problem.robot, start, goal, float(duration), problem.payload,
                          PROFILE, piecewise_linear_law(nodes, sigma, np.abs(sigma).max(), ()),
                          rate)
                 for (start, goal), nodes, sigma, duration in zip(
                     problem.segments, problem.nodes, solution.accelerations,
                     solution.durations))
