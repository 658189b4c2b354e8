"""
Arch moves of a pick-and-place cell: lift off, move across, set down.

The gate path is the polyline pick -> pick + lift -> place + lift -> place.  A
:class:`CornerPath` follows a polyline with its inner corners rounded by circular arcs, the
radius chosen so that the path stays within a clearance of the polyline: the blended arch.
"""

from dataclasses import dataclass, field
import math

from delta_balance.model.kinematics import inverse_kinematics, UnreachableError
from delta_balance.planning.sampling import as_point, as_positive, PlanningError
import numpy as np

REACH_STEP = 1e-3  # m between the points of the gate path checked against the workspace
_E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Arch:
    """
    The gate path from ``pick`` to ``place`` (m, base frame) over a ``lift`` (m).

    ``pick_velocity`` and ``place_velocity`` (m/s, horizontal) are the belts' there: the arch
    starts from the pick moving with its object and ends at the place moving with its belt
    (conveyor picks); zero for a pick or place at rest.
    """

    pick: np.ndarray
    place: np.ndarray
    lift: float
    pick_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    place_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def moving(self):
        """Whether either end is on a moving belt."""
        return bool(np.any(self.pick_velocity != 0.0) or np.any(self.place_velocity != 0.0))

    @property
    def corners(self):
        """Return the four corners of the gate path, (4, 3)."""
        return np.array([self.pick, self.pick + self.lift * _E_Z, self.place + self.lift * _E_Z,
                         self.place])

    @property
    def segments(self):
        """(start, goal) of the lift, the transfer and the set-down."""
        corners = self.corners
        return tuple(zip(corners[:-1], corners[1:]))

    def backwards(self):
        """Return the same gate path from the place back to the pick."""
        return Arch(self.place, self.pick, self.lift, self.place_velocity, self.pick_velocity)


def make_arch(robot, pick, place, lift, pick_velocity=None, place_velocity=None):
    """
    Check and return the arch of ``robot`` from ``pick`` to ``place`` over ``lift``.

    Refuses (PlanningError) a point that is not three finite numbers, a lift that is not a
    finite number > 0, a belt velocity (default 0) that is not horizontal, and a gate path
    that leaves the workspace or the joint range anywhere (checked every REACH_STEP m).
    """
    pick, place = as_point('pick', pick), as_point('place', place)
    arch = Arch(pick, place, as_positive('lift', lift),
                belt_velocity('pick_velocity', pick_velocity),
                belt_velocity('place_velocity', place_velocity))
    for name, point in (('pick', pick), ('place', place)):
        _check_reach(robot, f'{name} {np.round(point, 6).tolist()} m', point[None])
    points = polyline_points(arch.corners, REACH_STEP)
    _check_reach(robot, f'the arch from {pick.tolist()} to {place.tolist()} m over a lift of '
                 f'{lift:g} m', points)
    return arch


def belt_velocity(name, velocity):
    """Return a belt's velocity (m/s) as (3,), 0 for None; refuse one not finite and level."""
    if velocity is None:
        return np.zeros(3)
    try:
        velocity = np.array(velocity, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise PlanningError(f'{name} {velocity!r} must be three numbers (x, y, z) in m/s') \
            from None
    if not np.all(np.isfinite(velocity)):
        raise PlanningError(f'{name} {velocity.tolist()} m/s must be finite')
    if velocity[2] != 0.0:
        raise PlanningError(f'{name} = {velocity.tolist()} m/s: a belt moves horizontally, its '
                            'z must be 0')
    return velocity


def polyline_points(corners, step):
    """Points along a polyline, (N, 3), at most ``step`` apart, corners included."""
    pieces = [np.linspace(first, last, max(2, math.ceil(np.linalg.norm(last - first) / step)
                                           + 1))[:-1]
              for first, last in zip(corners[:-1], corners[1:])]
    return np.vstack(pieces + [corners[-1:]])


def distance_to_polyline(points, corners):
    """Distance of each point (N, 3) to the polyline through ``corners`` (K, 3), (N,)."""
    first, last = corners[:-1], corners[1:]
    direction = last - first
    offsets = np.asarray(points, dtype=float)[:, None, :] - first
    length_sq = np.maximum(np.einsum('kj,kj->k', direction, direction), 1e-300)
    along = np.clip(np.einsum('nkj,kj->nk', offsets, direction) / length_sq, 0.0, 1.0)
    gaps = offsets - along[..., None] * direction
    return np.sqrt(np.einsum('nkj,nkj->nk', gaps, gaps)).min(axis=1)


class CornerPath:
    """
    A polyline whose inner corners are rounded by circular arcs, by arc length s (m).

    An arc tangent to both sides of a corner that turns by theta, of radius rho, passes at
    rho (1 - cos(theta / 2)) from them: rho is what uses up ``clearance``, unless the arc's
    tangent length rho tan(theta / 2) would not fit (half of an inner side, all of an end
    side).  Called as toppra's geometric paths are: ``path(s, order)`` gives the position,
    the unit tangent dP/ds or the curvature vector d2P/ds2, (N, 3).
    """

    dof = 3

    def __init__(self, corners, clearance=0.0):
        corners = np.asarray(corners, dtype=float)
        sides = np.diff(corners, axis=0)
        lengths = np.linalg.norm(sides, axis=1)
        directions = sides / lengths[:, None]
        share = np.full(len(sides), 0.5)
        share[[0, -1]] = 1.0
        pieces = []  # (kind, start point, direction, normal, radius, length)
        point = corners[0]
        for k in range(1, len(corners) - 1):
            incoming, outgoing = directions[k - 1], directions[k]
            turn = math.acos(float(np.clip(incoming @ outgoing, -1.0, 1.0)))
            if turn < 1e-9 or clearance <= 0.0:
                continue
            tangent = min(clearance / (1.0 - math.cos(turn / 2.0)) * math.tan(turn / 2.0),
                          share[k - 1] * lengths[k - 1], share[k] * lengths[k])
            radius = tangent / math.tan(turn / 2.0)
            normal = outgoing - (outgoing @ incoming) * incoming
            entry = corners[k] - tangent * incoming
            pieces.append(('line', point, incoming, None, None,
                           float(np.linalg.norm(entry - point))))
            pieces.append(('arc', entry, incoming, normal / np.linalg.norm(normal), radius,
                           radius * turn))
            point = corners[k] + tangent * outgoing
        pieces.append(('line', point, directions[-1], None, None,
                       float(np.linalg.norm(corners[-1] - point))))
        self.corners = corners
        self.pieces = [piece for piece in pieces if piece[-1] > 0.0]
        self.breaks = np.concatenate([[0.0], np.cumsum([piece[-1] for piece in self.pieces])])

    @property
    def length(self):
        return float(self.breaks[-1])

    @property
    def path_interval(self):
        return np.array([0.0, self.length])

    def __call__(self, s, order=0):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        index = np.clip(np.searchsorted(self.breaks, s, side='right') - 1, 0,
                        len(self.pieces) - 1)
        out = np.zeros((len(s), 3))
        for number, (kind, start, direction, normal, radius, _) in enumerate(self.pieces):
            here = index == number
            local = (s[here] - self.breaks[number])[:, None]
            if kind == 'line':
                out[here] = (start + local * direction, direction, 0.0 * direction)[order]
                continue
            angle = local / radius
            cos, sin = np.cos(angle), np.sin(angle)
            if order == 0:
                out[here] = start + radius * (normal * (1.0 - cos) + direction * sin)
            elif order == 1:
                out[here] = direction * cos + normal * sin
            else:
                out[here] = (normal * cos - direction * sin) / radius
        return out


def _check_reach(robot, what, points):
    try:
        alpha = inverse_kinematics(robot, points)
    except UnreachableError as error:
        raise PlanningError(f'{what} leaves the workspace: {error}') from None
    outside = (alpha < robot.position_min) | (alpha > robot.position_max)
    if outside.any():
        sample, joint = np.argwhere(outside)[0]
        raise PlanningError(f'{what} leaves the joint range at {np.round(points[sample], 6)}'
                            f' m: {robot.joint_names[joint]} at {alpha[sample, joint]:.4f} rad, '
                            f'outside [{robot.position_min:g}, {robot.position_max:g}] '
                            '(joints.position_min/max)')
