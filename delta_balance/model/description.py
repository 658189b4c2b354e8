"""
The robot description: one YAML file that the planner, the simulator and the monitor share.

The format is documented in ``config/paper_delta.yaml``.  Every key is required and
no other key is accepted, so that a typo is an error instead of a silently used default;
the one optional section, ``frame``, is read by :mod:`delta_balance.model.frame`.
"""

from dataclasses import dataclass
from functools import cached_property
import math
from pathlib import Path
import sys

from delta_balance.model.frame import frame_from_dict
from delta_balance.model.kinematics import inverse_kinematics, UnreachableError
from delta_balance.model.schema import check_keys, float_list, RobotDescriptionError
import numpy as np
import yaml

PACKAGE = 'delta_balance'
DEFAULT_ROBOT_FILE = 'paper_delta.yaml'

GRAVITY = np.array([0.0, 0.0, -9.80665])

_SCHEMA = {
    'name': str,
    'geometry': {
        'base_radius': float,
        'platform_radius': float,
        'upper_arm_length': float,
        'forearm_length': float,
        'leg_angles_deg': list,
        'forearm_width': float,
    },
    'joints': {
        'names': list,
        'position_min': float,
        'position_max': float,
        'velocity_max': float,
        'torque_max': float,
    },
    'home': list,
    'masses': {
        'upper_arm': float,
        'forearm': float,
        'platform': float,
        'payload_max': float,
    },
    'mass_split': {
        'upper_arm_at_elbow': float,
        'forearm_at_elbow': float,
    },
}


@dataclass(frozen=True)
class Robot:
    """
    A three-legged Delta robot with parallelogram forearms (doc/method.md, "Geometry").

    Lengths in m, angles in rad, masses in kg.  ``leg_angles`` are theta_i; the
    point-mass split puts ``m1B = upper_arm_at_elbow * m1`` at each elbow B_i and
    ``m2B = forearm_at_elbow * m2`` there too, ``m2C = m2 - m2B`` at each C_i.
    """

    name: str
    base_radius: float
    platform_radius: float
    upper_arm_length: float
    forearm_length: float
    leg_angles: np.ndarray
    forearm_width: float
    joint_names: tuple
    position_min: float
    position_max: float
    velocity_max: float
    torque_max: float
    home: np.ndarray
    upper_arm_mass: float
    forearm_mass: float
    platform_mass: float
    payload_max: float
    upper_arm_at_elbow: float
    forearm_at_elbow: float
    source: str = '<built in>'
    frame: object = None  # model.frame.Frame; None for a rigid frame

    @property
    def radius_offset(self):
        """Lambda = R - r, the only radius that the kinematics depends on."""
        return self.base_radius - self.platform_radius

    @cached_property
    def leg_directions(self):
        """Return the unit radial vectors u_i, shape (3, 3), one row per leg."""
        return np.stack([np.cos(self.leg_angles), np.sin(self.leg_angles),
                         np.zeros(3)], axis=1)

    def platform_mass_with(self, payload):
        """Return mp = m_platform + m_payload (doc/method.md, "Payload")."""
        check_payload(self, payload)
        return self.platform_mass + payload


def check_payload(robot, payload):
    """Refuse a payload that is not a number in [0, payload_max]."""
    if not (isinstance(payload, (int, float)) and math.isfinite(payload)
            and 0.0 <= payload <= robot.payload_max):
        raise RobotDescriptionError(
            f'payload {payload!r} kg is outside [0, {robot.payload_max}] kg '
            f'(masses.payload_max of {robot.name})')


def config_directory():
    """
    Find the package's config/ folder: the source tree's, else the installed share/ one.

    An installed package (colcon, ``ros2 run``) is found through the ament index; a pip
    install into a prefix without one through ``<prefix>/share``.
    """
    candidates = [Path(__file__).resolve().parents[2] / 'config', _ament_share_config(),
                  Path(sys.prefix) / 'share' / PACKAGE / 'config']
    for folder in candidates:
        if folder is not None and (folder / DEFAULT_ROBOT_FILE).is_file():
            return folder
    raise FileNotFoundError(f'the built-in {DEFAULT_ROBOT_FILE} was not found in '
                            + ', '.join(str(folder) for folder in candidates if folder))


def _ament_share_config():
    """share/delta_balance/config of the ament index (AMENT_PREFIX_PATH), if it has one."""
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:  # the library works without ROS
        return None
    try:
        return Path(get_package_share_directory(PACKAGE)) / 'config'
    except (LookupError, OSError):  # not in the index, or no index at all
        return None


def default_robot_path():
    """Where the built-in description lives (see :func:`config_directory`)."""
    return config_directory() / DEFAULT_ROBOT_FILE


def load_robot(path=None):
    """Read and validate a robot description; without a path, the built-in paper robot."""
    path = Path(path) if path else default_robot_path()
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as error:
        raise RobotDescriptionError(f'cannot read robot description {path}: '
                                    f'{error.strerror}') from error
    except yaml.YAMLError as error:
        raise RobotDescriptionError(f'{path} is not valid YAML: {error}') from error
    return robot_from_dict(data, source=str(path))


def robot_from_dict(data, source='<dict>'):
    """Build a Robot from the parsed YAML, naming the key and value of anything wrong."""
    check_keys(data, _SCHEMA, '', optional=('frame',))
    geometry, joints, masses, split = (data['geometry'], data['joints'], data['masses'],
                                       data['mass_split'])

    def positive(section, key):
        value = data[section][key]
        if not value > 0.0:
            raise RobotDescriptionError(f'{section}.{key} = {value!r} must be > 0')
        return float(value)

    def share(key):
        value = split[key]
        if not 0.0 <= value <= 1.0:
            raise RobotDescriptionError(f'mass_split.{key} = {value!r} must be in [0, 1]')
        return float(value)

    lengths = {key: positive('geometry', key) for key in
               ('base_radius', 'platform_radius', 'upper_arm_length', 'forearm_length',
                'forearm_width')}
    angles = float_list(geometry['leg_angles_deg'], 'geometry.leg_angles_deg', 3)
    names = tuple(joints['names'])
    if len(names) != 3 or len(set(names)) != 3 or not all(
            isinstance(name, str) and name for name in names):
        raise RobotDescriptionError(
            f'joints.names = {joints["names"]!r} must be three distinct non-empty strings')
    home = np.array(float_list(data['home'], 'home', 3))
    robot = Robot(
        name=data['name'],
        base_radius=lengths['base_radius'],
        platform_radius=lengths['platform_radius'],
        upper_arm_length=lengths['upper_arm_length'],
        forearm_length=lengths['forearm_length'],
        leg_angles=np.radians(angles),
        forearm_width=lengths['forearm_width'],
        joint_names=names,
        position_min=float(joints['position_min']),
        position_max=float(joints['position_max']),
        velocity_max=positive('joints', 'velocity_max'),
        torque_max=positive('joints', 'torque_max'),
        home=home,
        upper_arm_mass=positive('masses', 'upper_arm'),
        forearm_mass=positive('masses', 'forearm'),
        platform_mass=positive('masses', 'platform'),
        payload_max=float(masses['payload_max']),
        upper_arm_at_elbow=share('upper_arm_at_elbow'),
        forearm_at_elbow=share('forearm_at_elbow'),
        source=source,
        frame=_frame(data),
    )
    if robot.payload_max < 0.0:
        raise RobotDescriptionError(
            f'masses.payload_max = {masses["payload_max"]!r} must be >= 0')
    if not robot.position_min < robot.position_max:
        raise RobotDescriptionError(
            f'joints.position_min = {joints["position_min"]!r} must be below '
            f'joints.position_max = {joints["position_max"]!r}')
    directions = robot.leg_directions[:, :2]
    if abs(np.linalg.det(np.stack([directions[1] - directions[0],
                                   directions[2] - directions[0]]))) < 1e-3:
        raise RobotDescriptionError(
            f'geometry.leg_angles_deg = {angles!r}: the three legs must not be collinear')
    _check_reach(robot)
    return robot


def _check_reach(robot):
    """Refuse a geometry whose home position the legs cannot reach."""
    try:
        alpha = inverse_kinematics(robot, robot.home)
    except UnreachableError as error:
        raise RobotDescriptionError(
            f'geometry.forearm_length = {robot.forearm_length!r} and '
            f'geometry.upper_arm_length = {robot.upper_arm_length!r} cannot reach '
            f'home = {robot.home.tolist()!r}: {error}') from error
    outside = (alpha < robot.position_min) | (alpha > robot.position_max)
    if outside.any():
        raise RobotDescriptionError(
            f'home = {robot.home.tolist()!r} needs joint angles {alpha.round(4).tolist()} rad, '
            f'outside [{robot.position_min}, {robot.position_max}] (joints.position_min/max)')


def _frame(data):
    if 'frame' not in data:
        return None
    return frame_from_dict(data['frame'])
