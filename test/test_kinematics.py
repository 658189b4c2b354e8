"""Closed-form kinematics against independent constructions of the same geometry."""

from delta_balance.model.kinematics import (elbow_positions, forward_kinematics,
                                            inverse_kinematics, joint_jacobian, joint_rates,
                                            leg_geometry, platform_joint_positions,
                                            UnreachableError)
import numpy as np
import pytest
from scipy.optimize import brentq

# Written out here, not taken from the description, so that a wrong leg order fails.
PAPER_LEG_ANGLES_DEG = (-30.0, 210.0, 90.0)


@pytest.fixture(scope='module')
def workspace(robot):
    """Grid a cylinder of radius 0.35 m, 0.5 m high, around the paper's move."""
    x, y, z = np.meshgrid(np.linspace(-0.35, 0.35, 15), np.linspace(-0.35, 0.35, 15),
                          np.linspace(-1.2, -0.7, 11), indexing='ij')
    grid = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    return grid[np.hypot(grid[:, 0], grid[:, 1]) <= 0.35]


def _leg_angle_by_root_finding(position, theta_deg, robot):
    """Solve |B - C| = b for one leg by bracketing, with B_z = +a sin(alpha)."""
    theta = np.radians(theta_deg)
    u = np.array([np.cos(theta), np.sin(theta), 0.0])
    a, b = robot.upper_arm_length, robot.forearm_length
    joint = np.asarray(position) + robot.platform_radius * u

    def closure(alpha):
        elbow = robot.base_radius * u + a * (np.cos(alpha) * u + np.array([0, 0, np.sin(alpha)]))
        return np.linalg.norm(elbow - joint) - b
    return brentq(closure, -np.pi / 2, np.pi / 2, xtol=1e-15)


def test_ik_matches_root_finding_with_the_papers_sign_leg_order_and_branch(robot):
    for position in ([0.0, 0.0, -1.0], [0.3, 0.2, -0.9], [-0.25, 0.1, -1.15]):
        expected = [_leg_angle_by_root_finding(position, theta, robot)
                    for theta in PAPER_LEG_ANGLES_DEG]
        assert inverse_kinematics(robot, position) == pytest.approx(expected, abs=1e-12)


def test_paper_goal_legs_are_not_interchangeable(robot):
    alpha = inverse_kinematics(robot, [0.3, 0.2, -0.9])
    assert len(set(np.round(alpha, 6))) == 3
    alpha = inverse_kinematics(robot, [0.0, 0.2, -1.0])  # legs 1 and 2 mirror each other
    assert alpha[0] == pytest.approx(alpha[1], abs=1e-12)
    assert abs(alpha[2] - alpha[0]) > 0.05


def test_elbows_close_the_forearm_loop_only_with_plus_a_sin_alpha(robot, workspace):
    alpha = inverse_kinematics(robot, workspace)
    elbows = elbow_positions(robot, alpha)
    joints = platform_joint_positions(robot, workspace)
    assert np.abs(np.linalg.norm(elbows - joints, axis=-1) - robot.forearm_length).max() < 1e-12
    mirrored = elbows * np.array([1.0, 1.0, -1.0])  # the paper's misprinted -a sin(alpha)
    gap = np.abs(np.linalg.norm(mirrored - joints, axis=-1) - robot.forearm_length)
    assert gap.min() > 0.05


def test_the_elbow_out_branch_keeps_the_elbows_outside_the_base_circle(robot, workspace):
    alpha = inverse_kinematics(robot, workspace)
    assert np.all(np.abs(alpha) < np.pi / 2)
    radial = np.einsum('nij,ij->ni', elbow_positions(robot, alpha), robot.leg_directions)
    assert np.all(radial > robot.base_radius)


def test_ik_then_fk_returns_the_point(robot, workspace):
    alpha = inverse_kinematics(robot, workspace)
    assert np.abs(forward_kinematics(robot, alpha) - workspace).max() < 1e-12
    assert np.abs(inverse_kinematics(robot, forward_kinematics(robot, alpha)) - alpha).max() \
        < 1e-10


def test_an_unreachable_point_is_named(robot):
    points = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -2.0]])
    with pytest.raises(UnreachableError, match=r'\[0.0, 0.0, -2.0\]'):
        inverse_kinematics(robot, points)
    with pytest.raises(UnreachableError):
        forward_kinematics(robot, [0.0, 0.0, 0.0])  # elbows 1.99 m apart, forearms 0.95 m


def test_jacobian_matches_finite_differences(robot, workspace):
    points = workspace[::17]
    step = 1e-6
    alpha = inverse_kinematics(robot, points)
    jacobian = joint_jacobian(leg_geometry(robot, points, alpha))
    for axis in range(3):
        offset = np.zeros(3)
        offset[axis] = step
        numeric = (inverse_kinematics(robot, points + offset)
                   - inverse_kinematics(robot, points - offset)) / (2 * step)
        assert np.abs(jacobian[:, :, axis] - numeric).max() < 1e-7


def test_joint_rates_match_differences_along_a_curved_path(robot):
    t = np.linspace(0.0, 1.0, 20001)
    path = np.stack([0.2 * np.sin(3 * t), 0.1 * np.cos(2 * t), -1.0 + 0.1 * t ** 2], axis=1)
    velocity = np.stack([0.6 * np.cos(3 * t), -0.2 * np.sin(2 * t), 0.2 * t], axis=1)
    accel = np.stack([-1.8 * np.sin(3 * t), -0.4 * np.cos(2 * t), 0.2 + 0 * t], axis=1)
    alpha = inverse_kinematics(robot, path)
    rate, accel_joint = joint_rates(leg_geometry(robot, path, alpha), velocity, accel)
    dt = t[1] - t[0]
    assert np.abs(rate[1:-1] - (alpha[2:] - alpha[:-2]) / (2 * dt)).max() < 1e-6
    second = (alpha[2:] - 2 * alpha[1:-1] + alpha[:-2]) / dt ** 2
    assert np.abs(accel_joint[1:-1] - second).max() < 1e-4
