"""The scene of the robot: its parts end where the kinematics and the planner say."""

from delta_balance import load_robot, plan_move
from delta_balance.kinematics import inverse_kinematics
from delta_balance.mass_model import centre_of_mass, PointMasses
from delta_balance.paper import BASELINE, PAPER_MOVE
from delta_balance.robot import default_robot_path, robot_from_dict
from delta_balance.sim import scene
from delta_balance.trajectory import make_trajectory
import numpy as np
import pytest
import yaml

# Platform positions across the workspace, m: home, the paper's move's ends, off to the sides.
POSITIONS = np.array([[0.0, 0.0, -1.0], [0.3, 0.2, -0.9], [-0.25, 0.1, -1.2],
                      [0.1, -0.3, -0.8], [0.0, 0.35, -1.3]])


@pytest.fixture(scope='module')
def robot():
    return load_robot()


@pytest.fixture(scope='module', params=['clockwise', 'counter-clockwise'])
def any_robot(request):
    """Yield the paper's robot, legs listed clockwise, and one listed the other way."""
    if request.param == 'clockwise':
        return load_robot()
    data = yaml.safe_load(default_robot_path().read_text(encoding='utf-8'))
    data['geometry']['leg_angles_deg'] = [0.0, 120.0, 240.0]
    return robot_from_dict(data)


def parts_of(robot, position, payload=0.0, **options):
    masses = PointMasses.of(robot, payload)
    alpha = inverse_kinematics(robot, position)
    return {part.name: part for part in scene.robot_scene(robot, alpha, masses, **options)}


@pytest.mark.parametrize('position', POSITIONS)
def test_the_rods_close_the_loops_of_the_legs(robot, position):
    parts = parts_of(robot, position)
    tops, ends = parts['rods'].points.reshape(6, 2, 3).transpose(1, 0, 2)
    assert parts['rods'].shape == scene.LINES
    # Closure of each leg, |B_i - C_i| = b, the inverse kinematics' equation, for both rods.
    assert np.linalg.norm(ends - tops, axis=1) == pytest.approx(
        np.full(6, robot.forearm_length), abs=1e-12)
    # The two rods of a leg are parallel, forearm_width apart, as in the PyBullet model.
    pairs = (ends - tops).reshape(3, 2, 3)
    assert pairs[:, 0] == pytest.approx(pairs[:, 1], abs=1e-12)
    assert np.linalg.norm(np.diff(tops.reshape(3, 2, 3), axis=1)[:, 0], axis=1) == \
        pytest.approx(np.full(3, robot.forearm_width))
    # Their lower ends sit on the platform, at distance r from P in the plane of P.
    centred = ends - position
    assert centred[:, 2] == pytest.approx(np.zeros(6), abs=1e-12)
    assert np.linalg.norm(centred, axis=1) == pytest.approx(np.full(6, np.hypot(
        robot.platform_radius, robot.forearm_width / 2.0)))


@pytest.mark.parametrize('position', POSITIONS)
def test_arms_hang_from_the_base_and_the_platform_joins_the_rods_ends(any_robot, position):
    robot = any_robot
    parts = parts_of(robot, position)
    segments = parts['upper_arms'].points.reshape(6, 2, 3)
    arms, bars = segments[:3], segments[3:]  # A_i B_i, then the cross bars at the elbows
    assert arms[:, 0] == pytest.approx(robot.base_radius * robot.leg_directions)
    assert np.linalg.norm(arms[:, 1] - arms[:, 0], axis=1) == pytest.approx(
        np.full(3, robot.upper_arm_length))
    assert bars.mean(axis=1) == pytest.approx(arms[:, 1], abs=1e-12)  # centred on B_i
    assert parts['base'].scale[0] == pytest.approx(2.0 * robot.base_radius)

    platform = parts['platform'].points
    ends = parts['rods'].points[1::2]
    assert parts['platform'].shape == scene.STRIP
    assert platform[0] == pytest.approx(platform[-1])  # closed
    assert sorted(map(tuple, platform[:-1].round(12))) == sorted(map(tuple, ends.round(12)))
    # Walked once around P, one way: the polygon does not cross itself.
    steps = np.diff(np.unwrap(np.arctan2(*(platform - position)[:, 1::-1].T)))
    assert np.all(steps > 0.0) or np.all(steps < 0.0)
    assert abs(steps.sum()) == pytest.approx(2.0 * np.pi)
    assert platform[:-1].mean(axis=0) == pytest.approx(position, abs=1e-12)


@pytest.mark.parametrize('payload', [0.0, 4.0])
def test_the_com_is_the_point_mass_model_s(robot, payload):
    masses = PointMasses.of(robot, payload)
    for position in POSITIONS:
        (com,) = parts_of(robot, position, payload)['com'].points
        # Through the inverse kinematics, where the scene goes through the forward one.
        assert com == pytest.approx(centre_of_mass(robot, position, masses), abs=1e-12)


def test_the_planned_com_path_is_the_planner_s(robot):
    plan = plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration,
                     payload=4.0, profile=BASELINE)
    assert plan.t == pytest.approx(np.linspace(0.0, plan.duration, len(plan.t)), abs=1e-12)
    trajectory = make_trajectory(robot, plan.joint_names, plan.t, plan.joint_positions,
                                 plan.joint_velocities, plan.joint_accelerations)
    path = scene.planned_com_path(robot, trajectory, PointMasses.of(robot, 4.0),
                                  count=len(plan.t))
    assert path == pytest.approx(plan.com_positions, abs=1e-9)
    parts = parts_of(robot, plan.platform_positions[0], 4.0, com_path=path)
    assert parts['com_path'].points == pytest.approx(path)


def test_the_shaking_force_arrow_starts_at_o_and_says_its_scale(robot):
    force = np.array([1200.0, -900.0, 500.0])
    parts = parts_of(robot, POSITIONS[0], shaking_force=force)
    tail, tip = parts['shaking_force'].points
    assert tail == pytest.approx(np.zeros(3))
    assert tip == pytest.approx(force / 5000.0)  # 1 m per 5 kN
    assert parts['shaking_force_label'].text == \
        f'shaking force {np.linalg.norm(force):.0f} N (arrow: 1 m per 5 kN)'
    assert 'shaking_force' not in parts_of(robot, POSITIONS[0])
