"""make_trajectory: every refusal with its reason, and Hermite sampling that is exact."""

import math

from delta_balance import load_robot, plan_move
from delta_balance.planning.paper import PAPER_MOVE
from delta_balance.planning.trajectory import make_trajectory, TrajectoryError
import numpy as np
import pytest


ROBOT = load_robot()
REST = np.array([-0.9, -0.8, -1.0])  # legal joint angles, in the robot's joint order


@pytest.fixture
def robot():
    return ROBOT


@pytest.fixture
def rest():
    return REST.copy()


def polynomial(coefficients, t):
    """Positions (N, 3) and velocities of the same polynomial for all three joints."""
    t = np.asarray(t, dtype=float)
    powers = np.arange(len(coefficients))
    position = np.polyval(coefficients[::-1], t)
    velocity = np.polyval((coefficients[1:] * powers[1:])[::-1], t)
    acceleration = np.polyval((coefficients[2:] * powers[2:] * (powers[2:] - 1))[::-1], t)
    return (REST + position[:, None], np.repeat(velocity[:, None], 3, axis=1),
            np.repeat(acceleration[:, None], 3, axis=1))


def call(**arguments):
    """Keyword arguments of make_trajectory, as written."""
    return arguments


def bad_cases(robot, rest):
    """(case, arguments of make_trajectory, a fragment of the reason)."""
    names = list(robot.joint_names)
    two = [rest, rest]
    beyond = rest.copy()
    beyond[1] = robot.position_min - 0.01
    nan_position = rest.copy()
    nan_position[1] = math.nan
    return [
        ('no points', call(joint_names=names, times=[], positions=np.empty((0, 3))),
         'no points'),
        ('unknown joint', call(joint_names=names[:2] + ['wrist'], times=[0.1],
                               positions=[rest]), "unknown joint 'wrist'"),
        ('missing joint', call(joint_names=names[:2], times=[0.1], positions=[rest[:2]]),
         f'joint {names[2]!r} is missing'),
        ('repeated joint', call(joint_names=names[:2] + names[:1], times=[0.1],
                                positions=[rest]), f'joint {names[0]!r} is named twice'),
        ('equal times', call(joint_names=names, times=[0.1, 0.1], positions=two),
         'point 1 time_from_start 0.1 s is not after point 0'),
        ('decreasing times', call(joint_names=names, times=[0.2, 0.1], positions=two),
         'is not after'),
        ('negative time', call(joint_names=names, times=[-0.1, 0.1], positions=two),
         'point 0 time_from_start -0.1 s is negative'),
        ('NaN time', call(joint_names=names, times=[0.0, math.nan], positions=two),
         'point 1 time_from_start is nan'),
        ('NaN position', call(joint_names=names, times=[0.0, 0.1],
                              positions=[rest, nan_position]),
         f'point 1 {names[1]} position is nan'),
        ('inf velocity', call(joint_names=names, times=[0.0, 0.1], positions=two,
                              velocities=[[0.0] * 3, [0.0, 0.0, math.inf]]),
         f'point 1 {names[2]} velocity is inf'),
        ('position limit', call(joint_names=names, times=[0.0, 0.1], positions=[rest, beyond]),
         f'{names[1]} position {beyond[1]:.6g} rad is below joints.position_min'),
        ('velocity limit', call(joint_names=names, times=[0.0, 0.1], positions=two,
                                velocities=[[0.0] * 3, [robot.velocity_max * 1.01, 0, 0]]),
         f'{names[0]} velocity {robot.velocity_max * 1.01:.6g} rad/s is beyond '
         'joints.velocity_max'),
        ('rows', call(joint_names=names, times=[0.0, 0.1, 0.2], positions=two),
         '2 positions rows for 3 points'),
        ('columns', call(joint_names=names, times=[0.0], positions=[rest[:2]]),
         'positions must have 3 values per point'),
        ('velocity rows', call(joint_names=names, times=[0.0, 0.1], positions=two,
                               velocities=[[0.0] * 3]), '1 velocities rows for 2 points'),
        ('not numbers', call(joint_names=names, times=[0.0], positions=[['a', 'b', 'c']]),
         'positions must be numbers'),
        ('accelerations alone', call(joint_names=names, times=[0.0, 0.1], positions=two,
                                     accelerations=[[0.0] * 3] * 2),
         'accelerations are given without velocities'),
        ('jump', call(joint_names=names, times=[0.5, 1.0], positions=[rest + [0, 0.2, 0]] * 2,
                      current_positions=rest),
         f'puts {names[1]} at {rest[1] + 0.2:.6g} rad, 0.2 rad from its current'),
    ]


@pytest.mark.parametrize('case, arguments, reason', bad_cases(ROBOT, REST),
                         ids=[case for case, _, _ in bad_cases(ROBOT, REST)])
def test_refuses_a_bad_trajectory_and_says_why(robot, case, arguments, reason):
    with pytest.raises(TrajectoryError) as refused:
        make_trajectory(robot, **arguments)
    assert reason in str(refused.value)


def test_accepts_a_start_within_the_tolerance(robot, rest):
    near = rest + [0.0, 0.049, 0.0]
    trajectory = make_trajectory(robot, robot.joint_names, [0.0, 0.5], [near, near],
                                 current_positions=rest)
    assert trajectory.duration == 0.5


def test_reorders_columns_to_the_robots_joint_order(robot, rest):
    order = [2, 0, 1]
    names = [robot.joint_names[i] for i in order]
    goal = rest + [0.1, 0.2, 0.3]
    trajectory = make_trajectory(robot, names, [0.0, 1.0], [rest[order], goal[order]])
    assert trajectory.sample(1.0)[0] == pytest.approx(goal)
    assert trajectory.sample(0.5)[0] == pytest.approx((rest + goal) / 2.0)


@pytest.mark.parametrize('degree, columns', [(1, 1), (3, 2), (5, 3)])
def test_interpolation_is_exact_for_its_own_degree(robot, degree, columns):
    """Linear without velocities, cubic with, quintic with accelerations too."""
    coefficients = np.array([0.0, 0.3, -0.4, 0.5, -0.2, 0.1])[:degree + 1]
    knots = np.array([0.0, 0.2, 0.5, 0.6, 1.0])
    given = polynomial(coefficients, knots)[:columns]
    trajectory = make_trajectory(robot, robot.joint_names, knots, *given)
    t = np.linspace(0.0, 1.0, 41)
    positions, velocities = trajectory.sample(t)
    expected = polynomial(coefficients, t)
    assert positions == pytest.approx(expected[0], abs=1e-12)
    assert velocities == pytest.approx(expected[1], abs=1e-11)


def test_a_quintic_is_not_exact_for_a_higher_degree(robot):
    """The exactness test can fail: a sixth-degree term is not reproduced."""
    coefficients = np.array([0.0, 0.3, -0.4, 0.5, -0.2, 0.1, 0.5])
    knots = np.array([0.0, 0.5, 1.0])
    trajectory = make_trajectory(robot, robot.joint_names, knots,
                                 *polynomial(coefficients, knots))
    t = np.linspace(0.0, 1.0, 41)
    assert np.abs(trajectory.sample(t)[0] - polynomial(coefficients, t)[0]).max() > 1e-5


def test_holds_the_last_point_at_rest_after_the_end(robot, rest):
    goal = rest + 0.1
    trajectory = make_trajectory(robot, robot.joint_names, [0.0, 0.4], [rest, goal],
                                 [[0.0] * 3, [0.0] * 3])
    positions, velocities = trajectory.sample([0.4, 0.5, 10.0])
    assert positions == pytest.approx(np.tile(goal, (3, 1)))
    assert velocities == pytest.approx(np.zeros((3, 3)))
    assert trajectory.final_positions == pytest.approx(goal)


def test_a_late_first_point_is_reached_from_the_current_positions(robot, rest):
    first = rest + [0.02, -0.03, 0.01]
    trajectory = make_trajectory(robot, robot.joint_names, [0.2, 0.4], [first, first],
                                 [[0.0] * 3] * 2, current_positions=rest)
    positions, velocities = trajectory.sample([0.0, 0.1, 0.2])
    assert positions[0] == pytest.approx(rest)
    assert positions[1] == pytest.approx((rest + first) / 2.0)  # symmetric cubic
    assert positions[2] == pytest.approx(first)
    assert velocities[[0, 2]] == pytest.approx(np.zeros((2, 3)))


def test_scalar_and_array_times_give_the_same_samples(robot, rest):
    trajectory = make_trajectory(robot, robot.joint_names, [0.0, 1.0], [rest, rest + 0.2])
    position, velocity = trajectory.sample(0.25)
    positions, velocities = trajectory.sample([0.25])
    assert position.shape == (3,) and positions.shape == (1, 3)
    assert position == pytest.approx(positions[0]) and velocity == pytest.approx(velocities[0])


def test_a_plan_sampled_at_its_own_times_is_the_plan(robot):
    plan = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                     profile='platform_quintic')
    trajectory = make_trajectory(robot, plan.joint_names, plan.t, plan.joint_positions,
                                 plan.joint_velocities, plan.joint_accelerations,
                                 current_positions=plan.joint_positions[0])
    positions, velocities = trajectory.sample(plan.t)
    assert trajectory.duration == pytest.approx(plan.duration)
    assert positions == pytest.approx(plan.joint_positions, abs=1e-12)
    assert velocities == pytest.approx(plan.joint_velocities, abs=1e-9)
