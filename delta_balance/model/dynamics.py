"""
Point-mass dynamics: joint torques and the wrench that the robot puts on its frame.

Sign convention: the *shaking* force and moment are the wrench that the moving links put
on the base, about the base centre O, minus the static (gravity) wrench of the same
configuration: F_sh = -M S'' and M_sh = -sum_k m_k p_k x p_k''.  Rotational inertia of the
links is not in the point-mass model (doc/method.md, "Mass model"); the simulator has it.
"""

from dataclasses import dataclass

from delta_balance.model.description import GRAVITY
from delta_balance.model.kinematics import dot, joint_jacobian, sum_legs
from delta_balance.model.mass_model import centre_of_mass, platform_first_moment
import numpy as np


@dataclass(frozen=True)
class LinkMotion:
    """Positions, velocities and accelerations of the platform and of the joints, (N, 3)."""

    platform_positions: np.ndarray
    platform_velocities: np.ndarray
    platform_accelerations: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    joint_accelerations: np.ndarray


class ShakingPeaks:
    """The peak magnitudes of a series' ``shaking_force`` (N) and ``shaking_moment`` (N m)."""

    @property
    def peak_shaking_force(self):
        return peak_magnitude(self.shaking_force)

    @property
    def peak_shaking_moment(self):
        return peak_magnitude(self.shaking_moment)


@dataclass(frozen=True)
class PointMassDynamics(ShakingPeaks):
    """What the point-mass model predicts for one motion, each (N, 3)."""

    com_positions: np.ndarray
    com_velocities: np.ndarray
    com_accelerations: np.ndarray
    shaking_force: np.ndarray
    shaking_moment: np.ndarray
    joint_torques: np.ndarray


def point_mass_dynamics(robot, masses, motion, legs):
    """
    Centre of mass, shaking wrench and actuator torques of ``motion``.

    ``legs`` is :func:`kinematics.leg_geometry` of the motion's configurations.  Torques
    come from virtual work on the point masses, tau_i = m_B B_i' . (B_i'' - g)
    + [J^-T (3 m2C + mp)(P'' - g)]_i with J = d alpha / d P: the elbow mass moves with its
    own arm only, the platform masses with every arm through dP/d alpha = J^-1.
    """
    alpha_rate, alpha_accel = motion.joint_velocities, motion.joint_accelerations
    position, velocity, accel = (motion.platform_positions, motion.platform_velocities,
                                 motion.platform_accelerations)
    elbow_velocity = legs.elbow_rate * alpha_rate[..., None]
    elbow_accel = (legs.elbow_rate * alpha_accel[..., None]
                   + legs.elbow_curvature * (alpha_rate ** 2)[..., None])
    total = masses.total
    platform_moment_arm = platform_first_moment(robot, masses, position)
    com = centre_of_mass(robot, position, masses, legs.elbows)
    com_velocity = (masses.elbow * sum_legs(elbow_velocity)
                    + masses.at_platform * velocity) / total
    com_accel = (masses.elbow * sum_legs(elbow_accel) + masses.at_platform * accel) / total
    moment = -(masses.elbow * sum_legs(cross(legs.elbows, elbow_accel))
               + cross(platform_moment_arm, accel))
    platform_load = masses.at_platform * (accel - GRAVITY)
    torques = (masses.elbow * dot(legs.elbow_rate, elbow_accel - GRAVITY)
               + np.linalg.solve(np.swapaxes(joint_jacobian(legs), -1, -2),
                                 platform_load[..., None])[..., 0])
    return PointMassDynamics(com, com_velocity, com_accel, -total * com_accel, moment, torques)


def static_wrench(robot, masses, com):
    """
    Force and moment about O that the robot's weight puts on the base at CoM ``com``.

    The shares of link mass left at the base joints A_i weigh on the base too.
    """
    fixed = masses.base_joint * robot.base_radius * robot.leg_directions.sum(axis=0)
    moment = cross(masses.total * np.asarray(com, dtype=float) + fixed, GRAVITY)
    return np.broadcast_to(masses.weight * GRAVITY, moment.shape), moment


def force_lower_bound(moving_mass, com_positions, duration):
    """4 M |S_end - S_start| / T^2: no rest-to-rest law of the move shakes less (N)."""
    displacement = np.linalg.norm(com_positions[-1] - com_positions[0])
    return 4.0 * moving_mass * float(displacement) / duration ** 2


def peak_magnitude(vectors):
    """Return the largest Euclidean norm of the rows of an (N, 3) series."""
    return float(np.linalg.norm(vectors, axis=1).max())


def cross(first, second):
    """np.cross for (..., 3) arrays without its axis bookkeeping, a third of its cost here."""
    x1, y1, z1 = first[..., 0], first[..., 1], first[..., 2]
    x2, y2, z2 = second[..., 0], second[..., 1], second[..., 2]
    return np.stack([y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2], axis=-1)
