"""The planner on the paper's move, and the physics its predictions must obey."""

from delta_balance import plan_move, PlanningError
from delta_balance.model.description import GRAVITY
from delta_balance.model.kinematics import elbow_positions, forward_kinematics
from delta_balance.model.mass_model import PointMasses
from delta_balance.planning.paper import compare_profiles, PAPER_MOVE
from delta_balance.planning.planner import LimitError, shortest_duration
import numpy as np
import pytest


def paper_plan(robot, profile='com_bangbang', payload=0.0, rate=1000.0, duration=None):
    return plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, duration or PAPER_MOVE.duration,
                     payload=payload, profile=profile, rate=rate)


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_bangbang_peak_force_is_the_lower_bound(robot, payload):
    plan = paper_plan(robot, payload=payload)
    bound = 4 * plan.moving_mass * np.linalg.norm(plan.com_positions[-1]
                                                  - plan.com_positions[0]) / plan.duration ** 2
    assert plan.peak_shaking_force == pytest.approx(bound, rel=1e-3)


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_reduction_against_the_quintic_is_the_papers(robot, payload):
    comparison = compare_profiles(robot, PAPER_MOVE, payload=payload)
    assert 0.30 <= comparison['force_reduction'] <= 0.315


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_the_com_stays_on_its_straight_line(robot, payload):
    plan = paper_plan(robot, payload=payload)
    assert plan.max_com_path_deviation < 1e-9
    # ... and the platform does not: its path bends (doc/method.md, step 3).
    assert plan.max_platform_path_deviation > 1e-5


@pytest.mark.parametrize('profile', ['com_bangbang', 'platform_quintic'])
def test_plan_starts_and_ends_at_rest_at_the_given_points(robot, profile):
    plan = paper_plan(robot, profile=profile)
    ends = forward_kinematics(robot, plan.joint_positions[[0, -1]])
    assert ends == pytest.approx(np.array([PAPER_MOVE.start, PAPER_MOVE.goal]), abs=1e-9)
    assert np.abs(plan.joint_velocities[[0, -1]]).max() < 1e-9
    assert np.all(np.diff(plan.t) > 0) and plan.t[-1] == PAPER_MOVE.duration
    assert np.diff(plan.t).max() <= 1e-3 + 1e-12


def test_quintic_platform_peak_acceleration(robot):
    plan = paper_plan(robot, profile='platform_quintic', rate=20000.0)
    expected = 10 / np.sqrt(3) * np.linalg.norm(np.subtract(PAPER_MOVE.goal, PAPER_MOVE.start)) \
        / PAPER_MOVE.duration ** 2
    peak = np.linalg.norm(plan.platform_accelerations, axis=1).max()
    assert peak == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize('profile', ['com_bangbang', 'platform_quintic'])
def test_rates_are_the_derivatives_of_the_sampled_motion(robot, profile):
    plan = paper_plan(robot, profile=profile, rate=100000.0)
    dt = plan.t[1] - plan.t[0]
    inner = slice(1, -1)
    velocity = (plan.joint_positions[2:] - plan.joint_positions[:-2]) / (2 * dt)
    accel = (plan.joint_positions[2:] - 2 * plan.joint_positions[1:-1]
             + plan.joint_positions[:-2]) / dt ** 2
    smooth = np.abs(plan.t[inner] - plan.duration / 2) > 2 * dt  # off the bang-bang step
    assert np.abs(plan.joint_velocities[inner] - velocity)[smooth].max() < 1e-5
    assert np.abs(plan.joint_accelerations[inner] - accel)[smooth].max() < 1e-2
    com_accel = (plan.com_positions[2:] - 2 * plan.com_positions[1:-1]
                 + plan.com_positions[:-2]) / dt ** 2
    assert np.abs(-plan.moving_mass * com_accel - plan.shaking_force[inner])[smooth].max() < 0.1


def _point_masses(robot, plan):
    """Every moving point mass and its trajectory, built up without the library's dynamics."""
    masses = PointMasses.of(robot, plan.payload)
    elbows = elbow_positions(robot, plan.joint_positions)
    joints = plan.platform_positions[:, None, :] + robot.platform_radius * robot.leg_directions
    points = np.concatenate([elbows, joints, plan.platform_positions[:, None, :]], axis=1)
    weights = np.array([masses.elbow] * 3 + [masses.platform_joint] * 3 + [masses.platform])
    return points, weights


def test_moment_is_minus_the_rate_of_angular_momentum(robot):
    plan = paper_plan(robot, profile='platform_quintic', rate=100000.0)
    points, weights = _point_masses(robot, plan)
    dt = plan.t[1] - plan.t[0]
    velocities = np.gradient(points, dt, axis=0)
    momentum = np.einsum('k,nkj->nj', weights, np.cross(points, velocities))
    numeric = -np.gradient(momentum, dt, axis=0)
    assert np.abs(numeric - plan.shaking_moment)[2:-2].max() < 1e-3 * plan.peak_shaking_moment


def test_torques_balance_the_power_of_the_point_masses(robot):
    plan = paper_plan(robot, profile='platform_quintic', payload=4.0, rate=100000.0)
    points, weights = _point_masses(robot, plan)
    dt = plan.t[1] - plan.t[0]
    velocities = np.gradient(points, dt, axis=0)
    kinetic = 0.5 * np.einsum('k,nkj,nkj->n', weights, velocities, velocities)
    potential = -np.einsum('k,nkj,j->n', weights, points, GRAVITY)
    power = np.gradient(kinetic + potential, dt)
    actuator_power = np.sum(plan.joint_torques * plan.joint_velocities, axis=1)
    peak = np.abs(actuator_power).max()
    assert np.abs(power - actuator_power)[2:-2].max() < 1e-4 * peak


def test_static_torque_is_the_gradient_of_the_potential_energy(robot):
    plan = paper_plan(robot, duration=1000.0, rate=0.01)  # so slow that only gravity counts
    alpha = plan.joint_positions[0]
    masses = PointMasses.of(robot)

    def potential(angles):
        position = forward_kinematics(robot, angles)
        com_height = (masses.elbow * elbow_positions(robot, angles)[:, 2].sum()
                      + masses.at_platform * position[2])
        return -GRAVITY[2] * com_height

    step = 1e-6
    gradient = [(potential(alpha + step * np.eye(3)[i]) - potential(alpha - step * np.eye(3)[i]))
                / (2 * step) for i in range(3)]
    assert plan.joint_torques[0] == pytest.approx(gradient, rel=1e-6)


def test_ignoring_the_payload_bends_the_true_com_path(robot):
    planned_empty = paper_plan(robot, payload=0.0)
    true_masses = PointMasses.of(robot, 4.0)
    elbows = elbow_positions(robot, planned_empty.joint_positions).sum(axis=1)
    true_com = (true_masses.elbow * elbows + true_masses.at_platform
                * planned_empty.platform_positions) / true_masses.total
    ends = true_com[[0, -1]]
    direction = (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])
    offsets = true_com - ends[0]
    deviation = np.linalg.norm(offsets - np.outer(offsets @ direction, direction), axis=1)
    assert deviation.max() > 1e3 * paper_plan(robot, payload=4.0).max_com_path_deviation


def test_a_too_short_duration_is_refused_with_the_shortest_that_passes(robot):
    with pytest.raises(LimitError) as refused:
        paper_plan(robot, profile='platform_quintic', payload=4.0, duration=0.09)
    shortest = refused.value.shortest_duration
    assert refused.value.limit in ('joints.torque_max', 'joints.velocity_max')
    assert f'{shortest:.4f} s' in str(refused.value)
    passing = paper_plan(robot, profile='platform_quintic', payload=4.0, duration=shortest * 1.001)
    assert shortest_duration(robot, passing) == pytest.approx(shortest, rel=2e-2)
    with pytest.raises(LimitError):
        paper_plan(robot, profile='platform_quintic', payload=4.0, duration=shortest * 0.99)


@pytest.mark.parametrize('kwargs, message', [
    ({'start': (0, 0, float('nan'))}, 'start'),
    ({'goal': (0, 0)}, 'goal'),
    ({'goal': (0, 0, -2.5)}, r'goal: platform position \[0.0, 0.0, -2.5\]'),
    ({'duration': -1.0}, 'duration'),
    ({'duration': float('inf')}, 'duration'),
    ({'rate': 0.0}, 'rate'),
    ({'profile': 'platform_spline'}, 'unknown profile'),
    ({'payload': 50.0}, 'payload'),
])
def test_bad_input_is_refused_with_a_reason(robot, kwargs, message):
    arguments = {'start': PAPER_MOVE.start, 'goal': PAPER_MOVE.goal,
                 'duration': PAPER_MOVE.duration}
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=message):
        plan_move(robot, **arguments)


def test_a_joint_limit_is_refused_with_joint_value_and_time(robot):
    with pytest.raises(PlanningError, match=r'joint_\d position .* breaks joints.position_min'):
        plan_move(robot, (0, 0, -1), (0.6, 0.0, -0.8), 0.5)
