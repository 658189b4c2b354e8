"""Point-mass model: moving mass, centre of mass and its Jacobian, built up independently."""

from delta_balance.model.description import RobotDescriptionError
from delta_balance.model.kinematics import (elbow_positions, inverse_kinematics, joint_jacobian,
                                            leg_geometry)
from delta_balance.model.mass_model import centre_of_mass, com_jacobian, PointMasses
import numpy as np
import pytest


def test_moving_mass_is_every_link_but_the_base_shares(robot):
    # m1 lumped at the elbow: every kilogram of the links moves (doc/method.md).
    assert PointMasses.of(robot).total == pytest.approx(3 * (2.3 + 5.2) + 3.0)
    assert PointMasses.of(robot, payload=4.0).total == pytest.approx(3 * (2.3 + 5.2) + 7.0)


def test_centre_of_mass_is_the_mass_weighted_mean_of_the_points(robot):
    position = np.array([0.3, 0.2, -0.9])
    elbows = elbow_positions(robot, inverse_kinematics(robot, position))
    joints = position + robot.platform_radius * robot.leg_directions
    points = np.concatenate([elbows, joints, position[None]])
    weights = np.array([2.3 + 2.6] * 3 + [2.6] * 3 + [3.0 + 4.0])
    expected = weights @ points / weights.sum()
    masses = PointMasses.of(robot, payload=4.0)
    assert centre_of_mass(robot, position, masses) == pytest.approx(expected, abs=1e-14)


def test_the_payload_pulls_the_centre_of_mass_to_the_platform(robot):
    position = np.array([0.3, 0.2, -0.9])
    empty = centre_of_mass(robot, position, PointMasses.of(robot))
    loaded = centre_of_mass(robot, position, PointMasses.of(robot, payload=4.0))
    assert np.linalg.norm(loaded - position) < np.linalg.norm(empty - position)


def test_com_jacobian_matches_finite_differences(robot):
    masses = PointMasses.of(robot, payload=4.0)
    points = np.array([[0.0, 0.0, -1.0], [0.3, 0.2, -0.9], [-0.2, 0.25, -1.1]])
    alpha = inverse_kinematics(robot, points)
    legs = leg_geometry(robot, points, alpha)
    gain = com_jacobian(legs, joint_jacobian(legs), masses)
    step = 1e-6
    for axis in range(3):
        offset = np.zeros(3)
        offset[axis] = step
        numeric = (centre_of_mass(robot, points + offset, masses)
                   - centre_of_mass(robot, points - offset, masses)) / (2 * step)
        assert np.abs(gain[:, :, axis] - numeric).max() < 1e-8


@pytest.mark.parametrize('payload', [-1.0, float('nan'), 10.5])
def test_a_bad_payload_is_refused(robot, payload):
    with pytest.raises(RobotDescriptionError, match='payload'):
        PointMasses.of(robot, payload)
