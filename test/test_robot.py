"""The robot description: the paper's robot by default, every bad description refused."""

import copy

from delta_balance.model.description import (default_robot_path, load_robot, robot_from_dict,
                                             RobotDescriptionError)
import pytest
import yaml


@pytest.fixture(scope='module')
def paper_data():
    with open(default_robot_path(), encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def test_default_is_the_papers_example_robot():
    robot = load_robot()
    assert (robot.upper_arm_length, robot.forearm_length) == (0.75, 0.95)
    assert (robot.upper_arm_mass, robot.forearm_mass, robot.platform_mass) == (2.3, 5.2, 3.0)
    assert robot.radius_offset == pytest.approx(0.4)
    assert robot.leg_directions[2] == pytest.approx([0.0, 1.0, 0.0])
    assert robot.leg_directions[0] == pytest.approx([3 ** 0.5 / 2, -0.5, 0.0])
    assert (robot.upper_arm_at_elbow, robot.forearm_at_elbow) == (1.0, 0.5)


def test_a_description_loads_from_any_path(tmp_path, paper_data):
    data = copy.deepcopy(paper_data)
    data['name'] = 'copy'
    data['masses']['platform'] = 1.5
    path = tmp_path / 'copy.yaml'
    path.write_text(yaml.safe_dump(data))
    robot = load_robot(path)
    assert (robot.name, robot.platform_mass, robot.source) == ('copy', 1.5, str(path))


@pytest.mark.parametrize('section, key, value, expected', [
    ('geometry', 'upper_arm_length', -0.75, 'geometry.upper_arm_length = -0.75'),
    ('geometry', 'base_radius', 0.0, 'geometry.base_radius = 0.0'),
    ('geometry', 'forearm_length', 0.3, 'geometry.forearm_length = 0.3'),
    ('masses', 'forearm', 0.0, 'masses.forearm = 0.0'),
    ('masses', 'platform', -3.0, 'masses.platform = -3.0'),
    ('mass_split', 'forearm_at_elbow', 1.5, 'mass_split.forearm_at_elbow = 1.5'),
    ('mass_split', 'upper_arm_at_elbow', -0.1, 'mass_split.upper_arm_at_elbow = -0.1'),
    ('joints', 'velocity_max', 'fast', "joints.velocity_max = 'fast'"),
    ('joints', 'names', ['j1', 'j1', 'j3'], "joints.names = ['j1', 'j1', 'j3']"),
    ('geometry', 'leg_angles_deg', [0.0, 90.0], 'geometry.leg_angles_deg = [0.0, 90.0]'),
    ('geometry', 'leg_angles_deg', [0.0, 0.0, 180.0], 'collinear'),
])
def test_a_bad_value_is_refused_naming_key_and_value(paper_data, section, key, value,
                                                     expected):
    data = copy.deepcopy(paper_data)
    data[section][key] = value
    with pytest.raises(RobotDescriptionError, match=expected.replace('[', r'\[')
                       .replace(']', r'\]')):
        robot_from_dict(data)


def test_unknown_and_missing_keys_are_refused(paper_data):
    data = copy.deepcopy(paper_data)
    data['masses']['payload'] = 4.0
    with pytest.raises(RobotDescriptionError, match='unknown key masses.payload = 4.0'):
        robot_from_dict(data)
    data = copy.deepcopy(paper_data)
    del data['geometry']['forearm_length']
    with pytest.raises(RobotDescriptionError, match='missing key geometry.forearm_length'):
        robot_from_dict(data)


def test_a_home_outside_the_joint_limits_is_refused(paper_data):
    data = copy.deepcopy(paper_data)
    data['joints']['position_min'] = -0.5
    with pytest.raises(RobotDescriptionError, match='joints.position_min'):
        robot_from_dict(data)


def test_an_unreadable_file_is_an_error_that_names_it(tmp_path):
    with pytest.raises(RobotDescriptionError, match='missing.yaml'):
        load_robot(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('geometry: [unclosed')
    with pytest.raises(RobotDescriptionError, match='not valid YAML'):
        load_robot(bad)
