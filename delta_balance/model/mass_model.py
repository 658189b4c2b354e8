"""
Point-mass model of the moving links (doc/method.md, "Mass model").

Each elbow B_i carries m_B = m1B + m2B, each platform joint C_i carries m2C, and the
platform centre P carries mp = m_platform + payload.  The masses left at A_i never move.
"""

from dataclasses import dataclass

from delta_balance.model.kinematics import elbow_positions, inverse_kinematics, sum_legs
import numpy as np


@dataclass(frozen=True)
class PointMasses:
    """The moving point masses of one robot carrying one payload, in kg."""

    elbow: float
    platform_joint: float
    platform: float
    base_joint: float

    @classmethod
    def of(cls, robot, payload=0.0):
        return cls(elbow=robot.upper_arm_at_elbow * robot.upper_arm_mass
                   + robot.forearm_at_elbow * robot.forearm_mass,
                   platform_joint=(1.0 - robot.forearm_at_elbow) * robot.forearm_mass,
                   platform=robot.platform_mass_with(payload),
                   base_joint=(1.0 - robot.upper_arm_at_elbow) * robot.upper_arm_mass)

    @property
    def total(self):
        """M, the moving mass."""
        return 3.0 * (self.elbow + self.platform_joint) + self.platform

    @property
    def at_platform(self):
        """3 m2C + mp: every mass that translates with P."""
        return 3.0 * self.platform_joint + self.platform

    @property
    def weight(self):
        """Mass of the whole robot below the base, the shares at A_i included, in kg."""
        return self.total + 3.0 * self.base_joint


def centre_of_mass(robot, position, masses, elbows=None):
    """
    S(P) = [m_B sum B_i + m2C sum C_i + mp P] / M, shape (..., 3).

    ``elbows`` (B_i, (..., 3, 3)) saves the inverse kinematics when they are known.
    """
    position = np.asarray(position, dtype=float)
    if elbows is None:
        elbows = elbow_positions(robot, inverse_kinematics(robot, position))
    return (masses.elbow * sum_legs(elbows)
            + platform_first_moment(robot, masses, position)) / masses.total


def platform_first_moment(robot, masses, position):
    """(3 m2C + mp) P + m2C sum_i r u_i: the first moment of the masses that move with P."""
    joints_offset = robot.platform_radius * robot.leg_directions.sum(axis=0)
    return masses.at_platform * position + masses.platform_joint * joints_offset


def com_jacobian(legs, joint_jacobian, masses):
    """
    G = dS/dP = [m_B sum_i B_i' (outer) J_i + (3 m2C + mp) I] / M, shape (..., 3, 3).

    ``legs`` and ``joint_jacobian`` (d alpha / d P) come from :mod:`kinematics`.
    """
    elbow_part = np.swapaxes(legs.elbow_rate, -1, -2) @ joint_jacobian
    return (masses.elbow * elbow_part + masses.at_platform * np.eye(3)) / masses.total


def com_acceleration_bias(legs, alpha_rate, alpha_accel_bias, masses):
    """
    Return the part of S'' that is not G P'' (the velocity terms), shape (..., 3).

    S'' = G P'' + (m_B / M) sum_i (B_i' c_i + B_i'' alpha_i'^2), where c_i is the part of
    alpha_i'' that does not depend on P'' (``alpha_accel_bias``).
    """
    terms = (legs.elbow_rate * alpha_accel_bias[..., None]
             + legs.elbow_curvature * (alpha_rate ** 2)[..., None])
    return masses.elbow * sum_legs(terms) / masses.total
