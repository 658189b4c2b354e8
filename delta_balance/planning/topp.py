"""
Least-time timing of a platform path under the shaking-force budget and the joint limits.

Along a path P(s), with u = s'' and x = s'^2, the CoM acceleration is S'' = S_s u + S_ss x
and the point-mass joint torques are tau = a(s) u + b(s) x + c(s) (doc/method.md, "TOPP with a
force budget"): both linear in (u, x), the form of toppra's linear constraints.  The
coefficients come from the point-mass model evaluated with s as time: with the platform at
rest (c), moving at dP/ds with no acceleration of s (b + c), and accelerating along dP/ds
from rest (a + c).  toppra (reachability analysis) then gives the fastest rest-to-rest
parametrisation.
"""

import math

from delta_balance.model.dynamics import LinkMotion, point_mass_dynamics
from delta_balance.model.mass_model import PointMasses
from delta_balance.planning.planner import duration_bounds, plan_platform_path, platform_motion
from delta_balance.planning.sampling import as_positive, PlanningError, sample_times
import numpy as np
import toppra
from toppra.constraint import LinearConstraint
from toppra.parametrizer import ParametrizeConstAccel

# Sides of the polygon, in the plane of S_s and S_ss, that stands for the force ball; its
# vertices are on the ball, so the polygon is inside it, and one vertex points along S_s.
FORCE_SIDES = 64
GRID_STEP = 2e-4  # m of path between toppra's grid points
MIN_GRIDPOINTS = 200
STRETCH_ITERATIONS = 4  # re-samplings after a stretch, whose sample grid differs slightly
STRETCH_MARGIN = 1e-9  # relative, so that a stretched peak is within its limit past rounding


class PathCoefficients(LinearConstraint):
    """
    A toppra linear constraint given by its arrays on the grid (toppra's own notation).

    a u + b x + c = v, F v <= g at each grid point; x within ``xbound``.  Shapes follow
    ``LinearConstraint.compute_constraint_params``; unused parts are None.
    """

    def __init__(self, a=None, b=None, c=None, constraint_F=None, constraint_g=None,
                 xbound=None):
        super().__init__()
        self.dof = 3
        self._params = (a, b, c, constraint_F, constraint_g, None, xbound)

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        return self._params


def path_coefficients(robot, masses, path, gridpoints):
    """
    Coefficients of the force and of the torques along ``path`` at ``gridpoints``, (N, 3).

    Returns a dict: 'force_a', 'force_b' (M S_s, M S_ss, N), 'torque_a', 'torque_b',
    'torque_c' (N m) and 'joint_rate' (d alpha / ds, rad/m).
    """
    position, tangent, curvature = (path(gridpoints, order) for order in range(3))
    zeros = np.zeros_like(position)
    moving, legs = platform_motion(robot, position, tangent, curvature)
    starting, _ = platform_motion(robot, position, zeros, tangent)
    at_rest = LinkMotion(position, zeros, zeros, moving.joint_positions, zeros, zeros)
    rest, velocity_terms, acceleration_terms = (
        point_mass_dynamics(robot, masses, motion, legs)
        for motion in (at_rest, moving, starting))
    return {'force_a': masses.total * acceleration_terms.com_accelerations,
            'force_b': masses.total * velocity_terms.com_accelerations,
            'torque_a': acceleration_terms.joint_torques - rest.joint_torques,
            'torque_b': velocity_terms.joint_torques - rest.joint_torques,
            'torque_c': rest.joint_torques, 'joint_rate': moving.joint_velocities}


def force_polygon(force_a, force_b, max_shaking_force, sides=FORCE_SIDES):
    """
    F (N, sides, 3) and g (N, sides): the polygon in the plane of M S_s and M S_ss.

    The force M (S_s u + S_ss x) stays in that plane; the polygon's vertices lie on the
    circle of radius ``max_shaking_force``, one along S_s, so that F v <= g keeps |v| below.
    """
    first = force_a / np.linalg.norm(force_a, axis=1, keepdims=True)
    other = force_b - np.einsum('ni,ni->n', force_b, first)[:, None] * first
    size = np.linalg.norm(other, axis=1, keepdims=True)
    fallback = np.cross(first, np.where(np.abs(first[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]],
                                        [[1.0, 0.0, 0.0]]))
    other = np.where(size > 1e-9 * np.linalg.norm(force_b, axis=1, keepdims=True) + 1e-300,
                     other, fallback)
    second = other / np.linalg.norm(other, axis=1, keepdims=True)
    angles = 2.0 * np.pi * (np.arange(sides) + 0.5) / sides
    normals = (np.cos(angles)[None, :, None] * first[:, None, :]
               + np.sin(angles)[None, :, None] * second[:, None, :])
    facet = max_shaking_force * math.cos(math.pi / sides)
    return normals, np.full(normals.shape[:2], facet)


def time_optimal_plan(robot, path, payload, max_shaking_force, rate=1000.0,
                      profile='blended'):
    """
    Plan ``path`` rest to rest in least time with peak shaking force <= ``max_shaking_force``.

    Also under the joint velocity and torque limits: the checked Plan of
    :func:`time_optimal_timing`, sampled at ``rate``.
    """
    timing, duration = time_optimal_timing(robot, path, payload, max_shaking_force, rate,
                                           profile)
    return sampled_timing(robot, timing, duration, payload, profile, rate)


def time_optimal_timing(robot, path, payload, max_shaking_force, rate=1000.0,
                        profile='blended'):
    """
    Return toppra's parametrisation of ``path`` (ParametrizeConstAccel) and its duration, s.

    toppra enforces the constraints at its grid points; between them a sampled peak can pass
    a limit slightly, so the timing is then stretched uniformly by the closed-form factor
    that brings it back (planner.duration_bounds, and sqrt(F_peak / F) for the force),
    re-sampled at ``rate`` and checked again: the duration returned is the stretched one.
    """
    force = as_positive('max_shaking_force', max_shaking_force)
    masses = PointMasses.of(robot, payload)
    count = max(MIN_GRIDPOINTS, math.ceil(path.length / GRID_STEP) + 1)
    gridpoints = np.union1d(np.linspace(0.0, path.length, count), path.breaks)
    terms = path_coefficients(robot, masses, path, gridpoints)
    normals, facets = force_polygon(terms['force_a'], terms['force_b'], force)
    speed = robot.velocity_max / np.abs(terms['joint_rate']).max(axis=1)
    bounds = np.stack([np.zeros_like(speed), speed ** 2], axis=1)
    box = np.concatenate([np.eye(3), -np.eye(3)])
    constraints = [
        PathCoefficients(terms['force_a'], terms['force_b'], np.zeros_like(terms['force_a']),
                         normals, facets),
        PathCoefficients(terms['torque_a'], terms['torque_b'], terms['torque_c'],
                         np.broadcast_to(box, (len(gridpoints), 6, 3)),
                         np.full((len(gridpoints), 6), robot.torque_max)),
        PathCoefficients(xbound=bounds)]
    instance = toppra.algorithm.TOPPRA(constraints, path, gridpoints=gridpoints,
                                       solver_wrapper='seidel')
    _, speeds, _ = instance.compute_parameterization(0.0, 0.0)
    if speeds is None or not np.all(np.isfinite(speeds)):
        raise PlanningError(f'the {profile} path from {np.round(path(0.0)[0], 6).tolist()} m '
                            f'cannot be timed within max_shaking_force = {force:g} N and the '
                            f'joint limits (toppra: {instance.problem_data.return_code})')
    timing = ParametrizeConstAccel(path, gridpoints, speeds)
    duration = timing.duration
    for _ in range(STRETCH_ITERATIONS):
        stretch = _stretch(robot, sampled_timing(robot, timing, duration, payload, profile,
                                                 rate, check=False), force)
        if stretch <= 1.0:
            break
        duration *= stretch * (1.0 + STRETCH_MARGIN)
    return timing, duration


def _stretch(robot, plan, max_shaking_force):
    """Return the factor on the duration that brings the plan's peaks within the limits."""
    bounds = duration_bounds(robot, plan) or {}
    return max([math.sqrt(plan.peak_shaking_force / max_shaking_force)]
               + [bound / plan.duration for bound in bounds.values()])


def sampled_timing(robot, timing, duration, payload, profile, rate, check=True):
    """Plan ``timing`` slowed down uniformly to ``duration``, sampled at ``rate``."""
    t = sample_times(duration, rate)
    scale = timing.duration / duration
    local = np.minimum(t * scale, timing.duration)
    return plan_platform_path(robot, t, timing(local), timing(local, 1) * scale,
                              timing(local, 2) * scale ** 2, payload, profile, check=check)
