"""
Closed-form kinematics of the Delta robot, vectorised over any number of points.

Conventions (doc/method.md, "Geometry"): base frame O at the centre of the base, z up; leg i
at angle theta_i with radial unit vector u_i; A_i = R u_i; C_i = P + r u_i; the actuated
angle alpha_i is the upper arm's elevation, so B_i = A_i + a (cos alpha_i u_i + sin alpha_i e_z).
Arrays of points have shape (..., 3); per-leg arrays have shape (..., 3 legs, 3).
"""

from dataclasses import dataclass

from delta_balance.errors import DeltaBalanceError
import numpy as np


class UnreachableError(DeltaBalanceError):
    """A platform position or a set of joint angles that the legs cannot assemble."""


def elbow_positions(robot, alpha):
    """B_i(alpha_i), shape (..., 3, 3)."""
    alpha = np.asarray(alpha, dtype=float)
    u = robot.leg_directions
    a = robot.upper_arm_length
    radial = robot.base_radius + a * np.cos(alpha)
    return radial[..., None] * u + (a * np.sin(alpha))[..., None] * _E_Z


def platform_joint_positions(robot, position):
    """C_i = P + r u_i, shape (..., 3, 3)."""
    return np.asarray(position, dtype=float)[..., None, :] + robot.platform_radius * \
        robot.leg_directions


def inverse_kinematics(robot, position):
    """
    Joint angles alpha (..., 3) of the elbow-out branch for platform positions P (..., 3).

    Each leg's closure |B_i - C_i| = b reads A cos(alpha) + B sin(alpha) + D = 0 (paper
    eq. 10) with A = 2a (Q_i - lambda), B = 2a z, D = K_i + 2 lambda Q_i; writing
    A cos + B sin = rho cos(alpha - phi) gives alpha = phi + arccos(-D / rho).  The '+' root
    is the elbow-out branch: the elbows stay outside the base circle.
    """
    position = np.asarray(position, dtype=float)
    a, b, lam = robot.upper_arm_length, robot.forearm_length, robot.radius_offset
    q = position @ robot.leg_directions.T
    z = position[..., 2:3]
    coef_cos = 2.0 * a * (q - lam)
    coef_sin = 2.0 * a * z
    k = b * b - dot(position, position)[..., None] - lam * lam - a * a
    constant = k + 2.0 * lam * q
    ratio = -constant / np.hypot(coef_cos, coef_sin)
    bad = ~(np.abs(ratio) <= 1.0)
    if bad.any():
        index = np.argwhere(bad)[0]
        point = position[tuple(index[:-1])] if position.ndim > 1 else position
        raise UnreachableError(
            f'platform position {np.round(point, 6).tolist()} m is out of reach of leg '
            f'{index[-1] + 1} (|cos| = {abs(ratio[tuple(index)]):.4f} > 1)')
    alpha = np.arctan2(np.broadcast_to(coef_sin, q.shape), coef_cos) + np.arccos(ratio)
    return (alpha + np.pi) % (2.0 * np.pi) - np.pi


def forward_kinematics(robot, alpha):
    """
    Platform positions P (..., 3) from joint angles (..., 3), closed form.

    P is the lower intersection of the three spheres of radius b about E_i = B_i - r u_i
    (the parallelograms keep the platform's orientation, so it moves like a point).
    """
    centres = elbow_positions(robot, alpha) - robot.platform_radius * robot.leg_directions
    e1, e2, e3 = centres[..., 0, :], centres[..., 1, :], centres[..., 2, :]
    normal = np.cross(e2 - e1, e3 - e1)
    square1 = np.sum(e1 * e1, axis=-1)
    matrix = np.stack([2.0 * (e2 - e1), 2.0 * (e3 - e1), normal], axis=-2)
    rhs = np.stack([np.sum(e2 * e2, axis=-1) - square1, np.sum(e3 * e3, axis=-1) - square1,
                    np.sum(normal * e1, axis=-1)], axis=-1)
    foot = np.linalg.solve(matrix, rhs[..., None])[..., 0]
    height_sq = robot.forearm_length ** 2 - np.sum((foot - e1) ** 2, axis=-1)
    if not np.all(height_sq >= 0.0):
        raise UnreachableError(f'joint angles {np.round(np.asarray(alpha), 6).tolist()} rad '
                               'cannot be assembled: the forearms do not meet')
    unit = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    unit = unit * np.where(unit[..., 2:3] > 0.0, -1.0, 1.0)
    return foot + np.sqrt(height_sq)[..., None] * unit


@dataclass(frozen=True)
class LegGeometry:
    """
    Per-leg vectors of one or many configurations, each of shape (..., 3, 3) or (..., 3).

    ``elbow_rate`` and ``elbow_curvature`` are dB_i/dalpha_i and d2B_i/dalpha_i^2;
    ``forearm`` is d_i = B_i - C_i and ``lever`` is d_i . dB_i/dalpha_i, which vanishes at a
    serial singularity.
    """

    elbows: np.ndarray
    elbow_rate: np.ndarray
    elbow_curvature: np.ndarray
    forearm: np.ndarray
    lever: np.ndarray


def leg_geometry(robot, position, alpha):
    """Compute once the vectors that the Jacobians and the dynamics share."""
    alpha = np.asarray(alpha, dtype=float)
    radial = robot.upper_arm_length * robot.leg_directions
    vertical = robot.upper_arm_length * _E_Z
    cos, sin = np.cos(alpha)[..., None], np.sin(alpha)[..., None]
    arm = cos * radial + sin * vertical
    elbow_rate = cos * vertical - sin * radial
    forearm = arm + robot.radius_offset * robot.leg_directions \
        - np.asarray(position, dtype=float)[..., None, :]
    return LegGeometry(arm + robot.base_radius * robot.leg_directions, elbow_rate, -arm,
                       forearm, dot(forearm, elbow_rate))


def joint_jacobian(legs):
    """
    J = d alpha / d P, shape (..., 3, 3): row i is d_i / (d_i . B_i').

    Differentiating |B_i - C_i|^2 = b^2 gives d_i . (B_i' alpha_i' - P') = 0.  Its inverse,
    dP/d alpha, is the platform Jacobian; J blows up at a serial singularity (d_i . B_i' = 0).
    """
    return legs.forearm / legs.lever[..., None]


def joint_rates(legs, velocity, acceleration):
    """
    Joint velocities and accelerations from the platform's, by the analytic chain rule.

    The closure differentiated twice gives, with d_i' = B_i' alpha_i' - P',
    alpha_i'' = (d_i . P'' - alpha_i'^2 d_i . B_i'' - |d_i'|^2) / (d_i . B_i').
    Returns (alpha', alpha''), each (..., 3).
    """
    velocity = np.asarray(velocity, dtype=float)[..., None, :]
    acceleration = np.asarray(acceleration, dtype=float)[..., None, :]
    alpha_rate = dot(legs.forearm, velocity) / legs.lever
    forearm_rate = legs.elbow_rate * alpha_rate[..., None] - velocity
    alpha_accel = (dot(legs.forearm, acceleration)
                   - alpha_rate ** 2 * dot(legs.forearm, legs.elbow_curvature)
                   - dot(forearm_rate, forearm_rate)) / legs.lever
    return alpha_rate, alpha_accel


def dot(first, second):
    """Row-wise dot product over the last axis; np.sum of a product is twice as slow here."""
    return np.einsum('...i,...i->...', first, second)


def sum_legs(per_leg):
    """Sum over the leg axis of a (..., 3, 3) array, cheaper than a reduction for 3 terms."""
    return per_leg[..., 0, :] + per_leg[..., 1, :] + per_leg[..., 2, :]


_E_Z = np.array([0.0, 0.0, 1.0])
