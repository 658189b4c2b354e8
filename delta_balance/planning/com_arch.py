"""
The arch as one LP in 3-D: the CoM free inside a corridor, the frame still (issue 20).

The unknown is the CoM trajectory S(t) of the whole arch, its S'' piecewise linear on KNOTS
intervals in each of x, y, z (in the gate search, in the vertical plane through its ends:
PLANE_SPAN).  The shaking force -M S'' is linear in the knots' values, so
is the force on the compliant frame F - M a (frame_response.axis_reaction_basis, at the
samples and halfway between them), every mode's residual at the arch's end and S(t) itself.
The tool P is a smooth function of S (the inverse of model/mass_model), linearised around
the last solution, P ~ P_ref + G^-1 (S - S_ref): the corridor is a set of linear
inequalities on the knots too.  For a fixed duration and fixed windows the arch is one LP
(least peak force on the frame), solved again around each new solution (a sequential LP);
the windows' gate and the shortest duration are searched outside it.  The sampled plan is
checked exactly afterwards.
"""

from dataclasses import dataclass, field
import functools
import math

from delta_balance.model.frame_response import (axis_reaction_basis, band_count,
                                                band_frequencies, frame_figures, frame_reaction,
                                                peak_frame_reaction, residual_weights,
                                                with_midpoints)
from delta_balance.model.kinematics import inverse_kinematics, joint_jacobian, leg_geometry
from delta_balance.model.mass_model import centre_of_mass, com_jacobian, PointMasses
from delta_balance.planning.planner import follow_com, plan_platform_path
from delta_balance.planning.sampling import PlanningError, sample_times
from delta_balance.planning.shaped import BAND_DENSITY, CHECK_SLACK, on_rest, POLYGON_SIDES
from delta_balance.planning.shaped_arch import (band_cuts, BAND_MARGIN, band_rows, blas_pools,
                                                complex_product, dense_rows, FORCE_CUT_TOLERANCE,
                                                FRAME_MARGIN, keep_latest, limit_factor,
                                                load_lp, MAX_ROUNDS, MAX_TIGHTENINGS, PEAK_SLACK,
                                                run_lp, shortest_durations, START_SCALE)
import highspy
import numpy as np

PROFILE = 'com_arch'
KNOTS = 18
"""
Intervals of S'' over the arch, in time.  Fewer plan faster (every LP row is as long as the
knot values are many, and the dual simplex works on every row at every iteration) and shape
the arch less freely: doc/cycles.md has the trade.
"""
WALL_MARGIN = 1e-4
"""m the linearised tool keeps inside a column's wall, for the linearisation's error."""
CORRIDOR_TOLERANCE = 1e-6
"""m: the sampled tool may be this far outside the corridor (Newton's and rounding's error)."""
ARCH_FORCE_TOLERANCE = 3.0 * FORCE_CUT_TOLERANCE
"""The polyhedral norm's error (as shaped_arch.FORCE_CUT_TOLERANCE) in 3-D, within FRAME_MARGIN."""
CUT_TOLERANCE = 1e-9
"""m: the LP's tool is cut where it is this far outside the corridor, walls WALL_MARGIN in."""
SLP_ROUNDS = 4
"""LPs solved again around the last solution, at the found duration, to put the tool inside."""
GATE_RANGE = (0.0, 0.5)
"""The fractions of the arch's duration searched for the end of the lift column, t1 / T."""
GATE_STEPS = 8
"""Golden-section steps of the gate search."""
ROW_TOLERANCE = 1e-9
"""A held-back row broken by more than this (its own units) joins the LP's working set."""
INITIAL_ROW_STEP = 4
"""
The LP's first corridor rows are on a grid this many times finer than the knots, its first
force rows at the knots.  Each force row costs the dual simplex on every iteration; the
denser corridor keeps the first linearisations' tool off the walls, and the sequential LP
then ends on shorter arches.
"""
FORCE_CUT_STRIDE = 4
"""
Of the points whose force breaks the LP's peak, the local maxima of its norm and every this
many points are cut: broken neighbours would add nearly the same rows, each costing the dual
simplex on every later iteration.
"""
PLANE_SPAN = 1e-3
"""
m: the gate search keeps S in the vertical plane through CoM ends this far apart or more.
Its 2 (KNOTS + 1) unknowns, not 3 (KNOTS + 1), solve several times as fast, and the gate it
finds serves the arches in 3-D as well.  The arches themselves stay in 3-D: out of the plane
the LP shapes the x and y modes apart, and the arches come out shorter (doc/cycles.md).
"""
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Corridor:
    """
    The gate of an arch for the tool (m): two columns of radius ``clearance`` and a floor.

    Over [0, t1] the tool is inside the column above ``pick`` and not below it; over
    [t1, t2] it is at or above the floor, the plane through the two lift points (``lift``
    above pick and place) that is level across the transfer; over [t2, T] it is inside the
    column above ``place`` and not below it.  A slanted transfer has a slanted floor.  A
    column on a belt moves with it, at ``pick_velocity`` from the pick at 0 and at
    ``place_velocity`` to the place at T (m/s, horizontal): the tool lifts off and sets down
    in its object's frame.  The floor stays.
    """

    pick: np.ndarray
    place: np.ndarray
    lift: float
    clearance: float
    pick_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    place_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @functools.cached_property
    def floor(self):
        """Return (g, h) of the floor g . P <= h, g = (slope u, -1) with u the unit xy step."""
        step = self.place - self.pick
        across = np.linalg.norm(step[:2])
        direction, slope = np.zeros(3), 0.0
        start = max(self.pick, self.place, key=lambda point: point[2]) + self.lift * _E_Z
        if across > 1e-9:  # else level, at the higher lift point
            direction[:2], slope = step[:2] / across, step[2] / across
            start = self.pick + self.lift * _E_Z
        normal = slope * direction - _E_Z
        return normal, float(normal @ start)

    @property
    def corners(self):
        """Return the gate path's four corners, (4, 3): pick, the lift points, place."""
        return np.array([self.pick, self.pick + self.lift * _E_Z, self.place + self.lift * _E_Z,
                         self.place])

    def gate_path(self, gate, duration):
        """Return the corners at t = 0, t1, t2, T of an arch of ``duration`` s, columns moved."""
        return self.corners + np.array([0.0, gate, -gate, 0.0])[:, None] * duration * np.array(
            [self.pick_velocity, self.pick_velocity, self.place_velocity, self.place_velocity])

    def drifts(self, tau, duration):
        """Return how far each column has moved at ``tau`` (N,) of ``duration`` s, (2, N, 3)."""
        return np.array([self.pick_velocity * (tau * duration)[:, None],
                         self.place_velocity * ((tau - 1.0) * duration)[:, None]])

    def windows(self, tau, gate):
        """
        Return which window each point at ``tau`` (N,) is in, (3, N): pick, floor, place.

        Over [0, t1] the pick column's, over [t1, t2] the floor's, over [t2, T] the place
        column's: a point at a gate, t1 / T = ``gate`` or t2 / T = 1 - ``gate``, is in both
        windows it separates.
        """
        return np.array([tau <= gate, (tau >= gate) & (tau <= 1.0 - gate), tau >= 1.0 - gate])

    def outside(self, points, windows, wall_margin=0.0, drifts=None):
        """
        Return how far (m) each point (N, 3) is outside the corridor, (N,), and each part.

        The parts, (4, N): beyond a column's wall (by ``wall_margin`` less), below a column's
        foot, below the floor; 0 inside.  ``windows`` as :meth:`windows` returns them, the
        columns moved by ``drifts`` as :meth:`drifts` returns them (None: at rest).
        """
        parts = np.zeros((3, len(points)))
        drifts = np.zeros((2, len(points), 3)) if drifts is None else drifts
        for window, centre in ((windows[0], self.pick + drifts[0]),
                               (windows[2], self.place + drifts[1])):
            radius = np.linalg.norm(points[:, :2] - centre[:, :2], axis=1)
            parts[0] = np.where(window, np.maximum(parts[0], radius - self.clearance
                                                   + wall_margin), parts[0])
            parts[1] = np.where(window, np.maximum(parts[1], centre[:, 2] - points[:, 2]),
                                parts[1])
        normal, bound = self.floor
        parts[2] = np.where(windows[1], points @ normal - bound, 0.0)
        parts = np.maximum(parts, 0.0)
        return parts.max(axis=0), parts

    def cuts(self, points, windows, tau, duration=0.0):
        """
        Return the half-spaces g . P <= h that the ``points`` break, as (tau, g, h) arrays.

        A column's wall is cut by its tangent plane at the point's direction, WALL_MARGIN
        inside; its foot and the floor are planes already.  The points are at ``tau`` of an
        arch of ``duration`` s.  Each h is (h0, h1), the bound h0 + h1 T at any duration T:
        a moving column's wall moves with it.
        """
        drifts = self.drifts(tau, duration)
        _, parts = self.outside(points, windows, WALL_MARGIN, drifts)
        parts = parts > CUT_TOLERANCE
        taus, normals, bounds = [], [], []
        for window, centre, drift, velocity, since in (
                (windows[0], self.pick, drifts[0], self.pick_velocity, tau),
                (windows[2], self.place, drifts[1], self.place_velocity, tau - 1.0)):
            offset = points[:, :2] - (centre + drift)[:, :2]
            wall = window & parts[0] & (np.linalg.norm(offset, axis=1)
                                        > self.clearance - WALL_MARGIN)
            normal = np.zeros((wall.sum(), 3))
            normal[:, :2] = offset[wall] / np.linalg.norm(offset[wall], axis=1)[:, None]
            taus.append(tau[wall])
            normals.append(normal)
            bounds.append(np.column_stack([normal @ centre + self.clearance - WALL_MARGIN,
                                           normal @ velocity * since[wall]]))
            foot = window & (points[:, 2] < centre[2] - CUT_TOLERANCE)
            taus.append(tau[foot])
            normals.append(np.tile(-_E_Z, (foot.sum(), 1)))
            bounds.append(np.column_stack([np.full(foot.sum(), -centre[2]),
                                           np.zeros(foot.sum())]))
        normal, bound = self.floor
        low = parts[2]
        taus.append(tau[low])
        normals.append(np.tile(normal, (low.sum(), 1)))
        bounds.append(np.column_stack([np.full(low.sum(), bound), np.zeros(low.sum())]))
        return np.concatenate(taus), np.vstack(normals), np.vstack(bounds)

    def walls(self, windows, tau, sides=8):
        """
        Return the rows of the corridor at ``tau`` as :meth:`cuts` does: the LP's first rows.

        A column's wall is a polygon of ``sides`` inside its circle by WALL_MARGIN.
        """
        angles = 2.0 * np.pi * np.arange(sides) / sides
        normals = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(sides)])
        radius = (self.clearance - WALL_MARGIN) * math.cos(math.pi / sides)
        floor, height = self.floor
        rows = []  # (window, normals (R, 3), static bounds (R,), bounds per s of duration)
        for window, centre, velocity, since in ((windows[0], self.pick, self.pick_velocity, tau),
                                                (windows[2], self.place, self.place_velocity,
                                                 tau - 1.0)):
            rows += [(window, normals, normals @ centre + radius,
                      np.outer(since, normals @ velocity)),
                     (window, -_E_Z[None], np.array([-centre[2]]), np.zeros((len(tau), 1)))]
        rows.append((windows[1], floor[None], np.array([height]), np.zeros((len(tau), 1))))
        return (np.concatenate([np.repeat(tau[part], len(g)) for part, g, _, _ in rows]),
                np.vstack([np.tile(g, (part.sum(), 1)) for part, g, _, _ in rows]),
                np.vstack([np.column_stack([np.tile(h, part.sum()), rate[part].ravel()])
                           for part, _, h, rate in rows]))


def arch_corridor(arch, clearance):
    """Return the Corridor of a planning.arch.Arch: its gate path, ``clearance`` m wide."""
    return Corridor(np.asarray(arch.pick, dtype=float), np.asarray(arch.place, dtype=float),
                    float(arch.lift), float(clearance), np.asarray(arch.pick_velocity, float),
                    np.asarray(arch.place_velocity, float))


def knot_integrals(t, duration, knots):
    """
    Return S'', S' and S - S(0) at times ``t`` (N,) per unit knot value, (N, knots + 1) each.

    S'' is linear between the knots k T / knots, from rest; exact (cubic between knots).
    """
    step = duration / knots
    unit = np.eye(knots + 1)
    rise = 0.5 * step * (unit[:-1] + unit[1:])
    knot_rates = np.vstack([np.zeros(knots + 1), np.cumsum(rise, axis=0)])
    moves = step * knot_rates[:-1] + step ** 2 * (unit[:-1] / 3.0 + unit[1:] / 6.0)
    knot_positions = np.vstack([np.zeros(knots + 1), np.cumsum(moves, axis=0)])
    left = np.minimum(np.floor(t / step).astype(int), knots - 1)
    s = (t - left * step)[:, None]
    slope = (unit[left + 1] - unit[left]) / step
    accelerations = unit[left] + s * slope
    rates = knot_rates[left] + s * unit[left] + s ** 2 / 2.0 * slope
    positions = (knot_positions[left] + s * knot_rates[left] + s ** 2 / 2.0 * unit[left]
                 + s ** 3 / 6.0 * slope)
    return accelerations, rates, positions


def _per_axis(matrix):
    """Return a (N, K) matrix on each axis's knots as (N, 3, 3 K), knots k * 3 + axis."""
    return np.einsum('nk,ad->nakd', matrix, np.eye(3)).reshape(len(matrix), 3, -1)


@dataclass(frozen=True)
class _Solution:
    """
    One LP's answer: its duration (1,) s and peak force on the frame (1,) N.

    Unless the duration failed, also the knot values (V,) of S'' and the motion.
    """

    durations: np.ndarray
    peaks: np.ndarray
    t: np.ndarray
    values: object
    motion: object


@dataclass(frozen=True)
class _Model:
    """
    The arch's linear maps at one duration, on the V = 3 (KNOTS + 1) knot values of S''.

    ``reaction`` (2N - 1, 3, V) and ``free`` (2N - 1, 3): the force on the frame over the
    budget, and the ringing's part, at the N samples and the midpoints between them, whose
    fractions of the duration are ``points``; ``tool`` (M, 3, V) and ``tool_offset`` (M, 3):
    the linearised tool at the samples and at the gates' instants, whose fractions are
    ``tool_tau`` (M,), the samples' among them at ``samples`` (N,), in the corridor's
    ``windows`` (3, M);
    ``rest`` (6, V) and ``rest_values`` (6,): S'(T) - S'(0) and S(T) - S(0) - S'(0) T,
    which the knot values must meet; ``bands``, ``residuals`` and ``checked`` as in
    shaped_arch.
    """

    t: np.ndarray
    points: np.ndarray
    tool_tau: np.ndarray
    samples: np.ndarray
    windows: np.ndarray
    kinematics: tuple
    rest: np.ndarray
    rest_values: np.ndarray
    reaction: np.ndarray
    free: np.ndarray
    tool: np.ndarray
    tool_offset: np.ndarray
    bands: list
    residuals: list
    checked: list


def force_cut_points(norms, bound):
    """Return which points to cut: those with the force's ``norms`` (P,) over ``bound``."""
    peaks = np.ones(len(norms), dtype=bool)
    peaks[1:] &= norms[1:] >= norms[:-1]
    peaks[:-1] &= norms[:-1] >= norms[1:]
    peaks[::FORCE_CUT_STRIDE] = True
    return np.flatnonzero(peaks & (norms > bound))


def _nearest(grid, values):
    """Return the index of the nearest point of the sorted ``grid`` to each of ``values``."""
    right = np.clip(np.searchsorted(grid, values), 1, len(grid) - 1)
    return right - (values - grid[right - 1] < grid[right] - values)


def _row_counts(cuts):
    """Return how many LP rows each cut has: a row a point, or POLYGON_SIDES a frequency."""
    return [len(cut[2]) * POLYGON_SIDES if cut[0] == 'band' else len(cut[1]) for cut in cuts]


class _ArchLP:
    """The LP of one arch through ``corridor`` at a budget (N), its cuts and its working set."""

    def __init__(self, robot, corridor, payload, budget, tolerance, rate, ringing, gate):
        self.robot, self.frame, self.rate, self.ringing = robot, robot.frame, rate, ringing
        self.corridor, self.payload, self.cuts = corridor, payload, []
        self.masses = PointMasses.of(robot, payload)
        ends = np.array([corridor.pick, corridor.place])
        self.ends = centre_of_mass(robot, ends, self.masses)
        legs = leg_geometry(robot, ends, inverse_kinematics(robot, ends))
        # S' at the ends, the platform moving with the belts there: G v, G = dS/dP
        self.end_rates = np.einsum('nrd,nd->nr', com_jacobian(legs, joint_jacobian(legs),
                                                              self.masses),
                                   np.array([corridor.pick_velocity, corridor.place_velocity]))
        self.budget, self.tolerance = budget, tolerance * (1.0 - BAND_MARGIN)
        self.asked = budget  # N, the budget asked for, which refusals name
        mass = self.masses.total
        length = np.linalg.norm(self.ends[1] - self.ends[0]) + 2.0 * corridor.lift
        self.rigid_durations = np.array([2.0 * math.sqrt(mass * length / budget)])
        displacement = self.ends[1] - self.ends[0]
        across = np.hypot(*displacement[:2])
        self.plane = None
        if across >= PLANE_SPAN:
            in_plane = np.column_stack([np.r_[displacement[:2] / across, 0.0], _E_Z])
            leaving = self.end_rates - self.end_rates @ in_plane @ in_plane.T
            if np.abs(leaving).max() < 1e-12:  # belts out of the plane: S leaves it
                self.plane = np.kron(np.eye(KNOTS + 1), in_plane)  # knot values per unknown
        self.use_plane(False)
        self.displacement = displacement
        if self.frame is not None:
            uncertainty, duration = self.frame.frequency_uncertainty, self.rigid_durations[0]
            self.cuts += [('band', index, band_frequencies(mode.frequency, uncertainty, band_count(
                mode.frequency, uncertainty, duration, BAND_DENSITY)), None)
                for index, mode in enumerate(self.frame.modes)]
        self.active = None
        self.use_gate(gate)
        self.highs = highspy.Highs()
        self.highs.setOptionValue('output_flag', False)
        self.highs.setOptionValue('presolve', 'off')
        self.highs.setOptionValue('threads', 1)
        # Devex pricing: on these dense rows steepest edge's weights cost more than they save.
        self.highs.setOptionValue('simplex_dual_edge_weight_strategy', 1)

    def use_plane(self, planar):
        """Keep S in the vertical plane through its ends (if they are apart), or free it."""
        self.columns = self.plane if planar else None
        self.count = 3 * (KNOTS + 1) if self.columns is None else self.columns.shape[1]

    def use_gate(self, gate):
        """
        Set the gate t1 / T = 1 - t2 / T of the corridor's windows, and its first rows.

        The band cuts hold whatever the windows and stay.  So do the force cuts binding at
        the last solution, as the next working set; the other force cuts start again, as the
        LP's time grows with its rows.  The tool is linearised around the gate path again.
        """
        carried = [cut for cut in self.binding_cuts() if cut[0] == 'force']
        self.gate = gate
        self.reference = (np.array([0.0, gate, 1.0 - gate, 1.0]), self.corridor.gate_path(
            gate, START_SCALE * self.rigid_durations[0]))
        knots = np.linspace(0.0, 1.0, KNOTS + 1)
        tau = np.union1d(np.linspace(0.0, 1.0, KNOTS * INITIAL_ROW_STEP + 1), (gate, 1.0 - gate))
        directions = np.vstack([np.eye(3), -np.eye(3)])
        bands = [cut for cut in self.cuts if cut[0] == 'band']
        box = ('force', np.repeat(knots, len(directions)), np.tile(directions, (len(knots), 1)),
               None)
        first = sum(_row_counts(bands))
        self.box_rows = np.arange(first, first + len(box[1]))
        self.cuts = bands + [box, ('corridor', *self.corridor.walls(
            self.corridor.windows(tau, gate), tau))]
        self.active = None
        if carried:
            self.carry(carried)

    def model(self, duration):
        """Return the arch's linear maps at ``duration`` s."""
        robot, frame, mass = self.robot, self.frame, self.masses.total
        t = sample_times(duration, self.rate, KNOTS)  # the knots on samples: S'' is exact
        tau = t / duration
        kinematics = knot_integrals(t, duration, KNOTS)
        accelerations = kinematics[0]
        forces = -mass / self.budget * accelerations  # along each axis in turn
        points = with_midpoints(t)[0]
        free = np.zeros((len(points), 3))
        if frame is None:
            reaction = with_midpoints(t, _per_axis(forces))[1]
        else:
            reaction = axis_reaction_basis(frame, t, forces, mass, midpoints=True)
            if self.ringing is not None:
                free = frame_reaction(frame, points, free, mass, self.ringing) / self.budget
        tool_tau = np.union1d(tau, (self.gate, 1.0 - self.gate))
        known_tau, known_points = self.reference
        platform = np.column_stack([np.interp(tool_tau, known_tau, axis)
                                    for axis in known_points.T])
        legs = leg_geometry(robot, platform, inverse_kinematics(robot, platform))
        platform_per_com = np.linalg.inv(com_jacobian(legs, joint_jacobian(legs), self.masses))
        com = centre_of_mass(robot, platform, self.masses, legs.elbows)
        positions = knot_integrals(tool_tau * duration, duration, KNOTS)[2]
        tool = (platform_per_com[:, :, None, :] * positions[:, None, :, None]).reshape(
            len(tool_tau), 3, -1)
        offset = platform + np.einsum('nrd,nd->nr', platform_per_com, self.ends[0] - com
                                      + np.outer(tool_tau * duration, self.end_rates[0]))
        checked, bands, residuals = [], [], []
        if frame is not None:
            for index, mode in enumerate(frame.modes):
                grid = band_frequencies(mode.frequency, frame.frequency_uncertainty, band_count(
                    mode.frequency, frame.frequency_uncertainty, duration))
                band = np.concatenate([grid] + [cut[2] for cut in self.cuts
                                                if cut[0] == 'band' and cut[1] == index])
                load = (-mass / mode.modal_mass * accelerations[:, :, None]
                        * mode.direction).reshape(len(t), -1)
                checked.append(len(grid))
                bands.append(band)
                residuals.append(complex_product(residual_weights(t, 2.0 * np.pi * band,
                                                                  mode.damping), load))
        _, rates, positions = knot_integrals(t[-1:], duration, KNOTS)
        rest = np.vstack([_per_axis(rates)[0], _per_axis(positions)[0]])  # S'(T), S(T) - S(0)
        start_rate, end_rate = self.end_rates
        return _Model(t, points / duration, tool_tau, np.searchsorted(tool_tau, tau),
                      self.corridor.windows(tool_tau, self.gate), kinematics, rest,
                      np.r_[end_rate - start_rate, self.displacement - start_rate * duration],
                      reaction, free, tool, offset, bands, residuals, checked)

    def solve(self, durations, decide=True):
        """
        Return the LP's solution in ``durations`` (1,) s, or None: the least peak of the force.

        The LP holds a working set of the cuts' rows: every row at the first solve, then
        the rows binding at the last solution (a vertex binds about one row a knot value)
        and the knots' box, which keeps the first LP's force from escaping where no row
        binds it.  Each round adds the rows of the new cuts and the held-back rows that the
        solution breaks, until the exact figures need no new cut.

        With ``decide``, the rounds stop once they decide the duration against the budget:
        the LP's peak over it fails it (a lower bound of the least: rounds only add rows);
        a solution inside the corridor and the band whose exact peak is within it passes it.
        While the LP's peak is within the budget, every point over the budget is cut, not
        only those over the polyhedral norm's error: within that error the rounds converged
        over the budget and failed the duration.  Either reports the LP's peak, the least's
        estimate for the duration search's step (a failed one without its motion).
        """
        model = self.model(float(durations[0]))
        self._merge_cuts()
        pool, upper = self._pool(model, self.cuts)
        working = np.arange(len(pool)) if self.active is None else np.union1d(
            self.active, self.box_rows)
        self._load(model, pool[working], upper[working])
        for _ in range(MAX_ROUNDS):
            values, peak = self._run(model)
            if values is None:
                self.active = None
                return None
            force = model.reaction @ values + model.free
            tool = model.tool @ values + model.tool_offset
            known = len(self.cuts)
            norms = np.linalg.norm(force, axis=1)
            bound = peak * (1.0 + ARCH_FORCE_TOLERANCE)
            if decide:
                bound = min(bound, max(peak, 1.0 + PEAK_SLACK))
            broken = force_cut_points(norms, bound)
            if len(broken):
                self.cuts.append(('force', model.points[broken],
                                  force[broken] / norms[broken, None], None))
            bands = band_cuts(model, values, self.tolerance)
            self.cuts += bands
            corridor = self.corridor.cuts(tool, model.windows, model.tool_tau, model.t[-1])
            if len(corridor[0]):
                self.cuts.append(('corridor', *corridor))
            converged = len(self.cuts) == known
            failed = decide and peak > 1.0 + PEAK_SLACK
            passed = decide and not bands and not len(corridor[0]) and \
                norms.max() <= 1.0 + PEAK_SLACK
            if converged or failed or passed:
                self.active = working[self._binding(len(model.rest))]
                reported = norms.max() if converged else peak
                if failed:
                    return _Solution(np.asarray(durations, dtype=float),
                                     np.array([reported * self.budget]), model.t, None, None)
                return self._solution(model, durations, values, reported, tool)
            held = pool @ np.r_[values, peak] > upper + ROW_TOLERANCE
            held[working] = False
            new, new_upper = self._pool(model, self.cuts[known:])
            added = np.r_[np.flatnonzero(held), len(pool) + np.arange(len(new))]
            pool, upper = np.vstack([pool, new]), np.r_[upper, new_upper]
            working = np.r_[working, added]
            rows = self._on_unknowns(pool[added])
            self.highs.addRows(len(added), np.full(len(added), -highspy.kHighsInf),
                               upper[added], rows.size, *dense_rows(rows))
        self.active = None
        return None

    def binding_cuts(self):
        """
        Return the force and band cuts of the last solution's binding rows, or [].

        They hold whatever the corridor, so they start the next arch alike as its working set.
        """
        if self.active is None:
            return []
        counts = _row_counts(self.cuts)
        owners = np.repeat(np.arange(len(self.cuts)), counts)
        starts = np.r_[0, np.cumsum(counts)[:-1]]
        kept = []
        for index in np.unique(owners[self.active]):
            kind, first, second, third = self.cuts[index]
            rows = self.active[owners[self.active] == index] - starts[index]
            if kind == 'force':
                kept.append((kind, first[rows], second[rows], third))
            elif kind == 'band':
                kept.append((kind, first, second[np.unique(rows // POLYGON_SIDES)], third))
        return kept

    def _merge_cuts(self):
        """
        Merge the cuts of a kind (a mode's, for the band) into one, their rows in order.

        The rows are the same; a duration's first rows are built a kind at a time, not a
        round's cut at a time.  The working set and the knots' box follow their rows.
        """
        counts = _row_counts(self.cuts)
        keys = [cut[:2] if cut[0] == 'band' else cut[:1] for cut in self.cuts]
        order = list(dict.fromkeys(keys))
        if len(order) == len(self.cuts):
            return
        starts = np.r_[0, np.cumsum(counts)]
        merged, moved = [], []
        for key in order:
            members = [index for index, other in enumerate(keys) if other == key]
            if key[0] == 'band':
                merged.append(('band', key[1], np.concatenate([self.cuts[index][2]
                                                               for index in members]), None))
            else:  # each field of the members' (points, normals, bounds or None), joined
                fields = zip(*(self.cuts[index][1:] for index in members))
                merged.append((key[0], *(None if field[0] is None else np.concatenate(field)
                                         for field in fields)))
            moved += [np.arange(starts[index], starts[index + 1]) for index in members]
        position = np.empty(starts[-1], dtype=int)
        position[np.concatenate(moved)] = np.arange(starts[-1])
        self.cuts, self.box_rows = merged, position[self.box_rows]
        if self.active is not None:
            self.active = position[self.active]

    def carry(self, cuts):
        """Start the working set with ``cuts`` (binding_cuts of an arch alike), its rows all in."""
        start = sum(_row_counts(self.cuts))
        self.cuts += cuts
        self.active = start + np.arange(sum(_row_counts(cuts)))

    def _pool(self, model, cuts):
        """Return the rows of ``cuts`` at the duration of ``model``, stacked, and their bounds."""
        blocks = [self._rows(model, cut) for cut in cuts]
        return (np.vstack([block for block, _ in blocks]),
                np.concatenate([upper for _, upper in blocks]))

    def _binding(self, equalities):
        """Return which inequality rows of the LP just solved bind (are not basic)."""
        status = np.array([int(row) for row in self.highs.getBasis().row_status[equalities:]])
        return status != int(highspy.HighsBasisStatus.kBasic)

    def _solution(self, model, durations, values, peak, tool):
        """Follow the LP's CoM with the platform, and keep it as the next linearisation's."""
        accelerations, rates, positions = (_per_axis(matrix) @ values
                                           for matrix in model.kinematics)
        start_rate = self.end_rates[0]
        motion, _ = follow_com(self.robot, self.masses, tool[model.samples],
                               self.ends[0] + positions + np.outer(model.t, start_rate),
                               rates + start_rate, accelerations)
        self.reference = (model.tool_tau[model.samples], motion.platform_positions)
        return _Solution(np.asarray(durations, dtype=float), np.array([peak * self.budget]),
                         model.t, values, motion)

    def _rows(self, model, cut):
        """Return the LP rows of ``cut`` at the duration of ``model`` and their upper bounds."""
        kind, first, second, third = cut
        if kind == 'band':
            block, upper = band_rows(model.bands[first], model.residuals[first], second,
                                     self.tolerance)
            return np.hstack([block, np.zeros((len(block), 1))]), upper
        if kind == 'force':  # n . f(t) / budget - p <= 0 at the point nearest tau
            points = np.rint(first * (len(model.points) - 1)).astype(int)
            return (np.hstack([np.einsum('rd,rdv->rv', second, model.reaction[points]),
                               -np.ones((len(points), 1))]),
                    -np.einsum('rd,rd->r', second, model.free[points]))
        points = _nearest(model.tool_tau, first)
        # g . P(t) <= h0 + h1 T in mm, P linearised around the last solution
        return (1e3 * np.hstack([np.einsum('rd,rdv->rv', second, model.tool[points]),
                                 np.zeros((len(points), 1))]),
                1e3 * (third[:, 0] + third[:, 1] * model.t[-1]
                       - np.einsum('rd,rd->r', second, model.tool_offset[points])))

    def _load(self, model, rows, upper):
        """Pass HiGHS the LP of the rest equalities and ``rows`` (<= ``upper``), cold."""
        rest = np.hstack([model.rest, np.zeros((len(model.rest), 1))])
        load_lp(self.highs, self._on_unknowns(np.vstack([rest, rows])),
                np.r_[np.zeros(self.count), 1.0], 1, model.rest_values, upper, None)

    def _on_unknowns(self, rows):
        """Return rows on the knot values and the peak as rows on the LP's unknowns."""
        if self.columns is None:
            return rows
        return np.hstack([rows[:, :-1] @ self.columns, rows[:, -1:]])

    def _run(self, model):
        """Solve the LP as it stands: the knot values exactly on its ends, and the peak."""
        x, _ = run_lp(self.highs)
        if x is None:
            return None, None
        values = x[:self.count] if self.columns is None else self.columns @ x[:self.count]
        return on_rest(values, model.rest, model.rest_values), x[self.count]


_LAST_GATES = {}
"""
The gate searched for the last arch of each payload, lift, mount (a frame or none) and belt
velocities at its ends: the next arch alike takes it unsearched, as a cell plans arches alike
one after another (the latest KEPT_KEYS).  Any gate is feasible; only the least duration
depends on it.
"""


_LAST_CUTS = {}
"""The binding force and band cuts of the last arch of each key of _LAST_GATES."""


def _gate(problem):
    """
    Set the gate t1 / T (t2 / T = 1 - t1 / T) whose LP has the least peak, at T's first guess.

    A golden-section search over GATE_RANGE, the CoM in the plane of its ends (PLANE_SPAN).
    """
    duration = START_SCALE * problem.rigid_durations
    problem.use_plane(True)

    def peak(gate):
        problem.use_gate(gate)
        solution = problem.solve(duration, decide=False)
        return math.inf if solution is None else float(solution.peaks[0])

    low, high = GATE_RANGE
    first, second = high - _GOLDEN * (high - low), low + _GOLDEN * (high - low)
    first_peak, second_peak = peak(first), peak(second)
    for _ in range(GATE_STEPS):
        if first_peak <= second_peak:
            high, second, second_peak = second, first, first_peak
            first = high - _GOLDEN * (high - low)
            first_peak = peak(first)
        else:
            low, first, first_peak = first, second, second_peak
            second = low + _GOLDEN * (high - low)
            second_peak = peak(second)
    problem.use_plane(False)
    problem.use_gate(first if first_peak <= second_peak else second)


def com_arch(robot, arch, payload, max_frame_force, clearance, rate=1000.0, ringing=None,
             gate=None):
    """
    Plan the arch (planning.arch.Arch) as one CoM trajectory through its corridor.

    The tool stays in the Corridor of ``arch`` ``clearance`` m wide; ``payload`` kg rides on
    the platform.  The force on the frame stays within ``max_frame_force`` (N), counting the
    free vibration of the FrameState ``ringing`` the frame starts with; every mode of
    ``robot.frame`` is left within its residual_tolerance over its band at the end.  Without
    a frame the shaking force itself is kept within the budget.  The windows end at ``gate``
    t1 / T and start again at t2 / T = 1 - ``gate``: searched when None.  Returns (Plan,).
    """
    if not clearance > WALL_MARGIN:
        raise PlanningError(f'clearance = {clearance!r} m: the com_arch corridor must be wider '
                            f'than its WALL_MARGIN = {WALL_MARGIN:g} m')
    with blas_pools().limit(limits=1, user_api='blas'):
        return (_com_arch(robot, arch_corridor(arch, clearance), payload, max_frame_force,
                          rate, ringing, gate),)


def _com_arch(robot, corridor, payload, max_frame_force, rate, ringing, gate):
    frame = robot.frame
    tolerance = frame.residual_tolerance if frame is not None else math.inf
    lowest = 0.0
    problem = _ArchLP(robot, corridor, payload, max_frame_force, tolerance, rate, ringing,
                      GATE_RANGE[0])
    key = (round(float(payload), 6), round(corridor.lift, 4), frame is None,
           *np.round(np.r_[corridor.pick_velocity, corridor.place_velocity], 4))
    if gate is not None or key in _LAST_GATES:
        problem.use_gate(_LAST_GATES[key] if gate is None else gate)
    else:
        _gate(problem)
        keep_latest(_LAST_GATES, key, problem.gate)
    gate = problem.gate
    problem.carry(_LAST_CUTS.get(key, []))
    for _ in range(MAX_TIGHTENINGS):
        solution = shortest_durations(problem, lowest)
        for _ in range(SLP_ROUNDS):
            tau = solution.t / solution.t[-1]
            outside = corridor.outside(solution.motion.platform_positions,
                                       corridor.windows(tau, gate), 0.0,
                                       corridor.drifts(tau, solution.t[-1]))[0].max()
            if outside <= CORRIDOR_TOLERANCE:
                break
            solution = problem.solve(solution.durations, decide=False)
            if solution is None:
                raise PlanningError(f'the com_arch LP failed at the duration it had found, '
                                    f'the tool {outside:.3g} m outside the corridor')
        if outside > CORRIDOR_TOLERANCE:
            raise PlanningError(f'the com_arch tool stays {outside:.3g} m outside the corridor '
                                f'after {SLP_ROUNDS} linearisations (CORRIDOR_TOLERANCE = '
                                f'{CORRIDOR_TOLERANCE:g} m)')
        motion = solution.motion
        plan = plan_platform_path(robot, solution.t, motion.platform_positions,
                                  motion.platform_velocities, motion.platform_accelerations,
                                  payload, PROFILE, check=False)
        needed = limit_factor(robot, (plan,))
        if needed is not None:
            lowest = needed * solution.durations[0] / problem.rigid_durations[0]
            continue
        if frame is None:
            peak, worst = plan.peak_shaking_force, 0.0
        else:
            worst = frame_figures(frame, plan.t, plan.shaking_force)[
                'frame_worst_residual_amplitude']
            peak = peak_frame_reaction(frame, plan.t, plan.shaking_force, plan.moving_mass,
                                       ringing)
        if worst <= tolerance * (1.0 + CHECK_SLACK) and \
                peak <= max_frame_force * (1.0 + FRAME_MARGIN):
            keep_latest(_LAST_CUTS, key, problem.binding_cuts())
            return plan
        if frame is not None:
            problem.tolerance *= min(1.0, frame.residual_tolerance / worst)
        problem.budget *= min(1.0, max_frame_force / peak)
    raise PlanningError(f'the com_arch failed its exact check {MAX_TIGHTENINGS} times: worst '
                        f'residual {worst:.3g} m, force on the frame {peak:.1f} N (budget '
                        f'{max_frame_force:g} N)')
