"""
The robot as simple primitives at given joint positions: what RViz 2, Foxglove and a GIF draw.

No ROS and no renderer: line segments, polylines, spheres, a disc, an arrow and a label in the
base frame (m, z up), each with an RGBA colour and a ``scale`` as visualization_msgs/Marker
reads it, from the closed-form kinematics and the point-mass model.  The rods sit where the
PyBullet model has them (sim/urdf.py): two per leg, ``forearm_width`` apart and parallel.
"""

from dataclasses import dataclass

from delta_balance.model.kinematics import elbow_positions, forward_kinematics
from delta_balance.model.mass_model import centre_of_mass
from delta_balance.sim.urdf import rod_attachments
import numpy as np

FORCE_SCALE = 1.0 / 5000.0  # m of arrow per N of shaking force: 1 m per 5 kN
COM_PATH_POINTS = 50  # samples of a planned CoM path
LINES, STRIP, SPHERE, DISC, ARROW, TEXT = 'lines', 'strip', 'sphere', 'disc', 'arrow', 'text'
COLOURS = {'base': (0.35, 0.35, 0.4, 1.0), 'upper_arms': (0.85, 0.45, 0.1, 1.0),
           'rods': (0.6, 0.6, 0.65, 1.0), 'platform': (0.15, 0.45, 0.8, 1.0),
           'com': (0.85, 0.1, 0.1, 1.0), 'com_path': (0.85, 0.1, 0.1, 0.8),
           'shaking_force': (0.6, 0.1, 0.7, 1.0), 'objects': (0.1, 0.6, 0.2, 1.0)}
OBJECT_DIAMETER = 0.04  # m: a belt's object as drawn


@dataclass(frozen=True)
class Part:
    """
    One primitive of the scene.

    ``points`` (N, 3): segment ends in pairs (LINES), a polyline (STRIP), the centre (SPHERE,
    DISC, TEXT) or tail and tip (ARROW).  ``scale`` is Marker's: line width; diameters;
    disc diameters and thickness; shaft and head diameters and head length; text height.
    """

    name: str
    shape: str
    points: np.ndarray
    scale: tuple
    colour: tuple
    text: str = ''


def com_positions(robot, joint_positions, masses):
    """Return the CoM S (..., 3) at joint positions (..., 3), by forward kinematics."""
    alpha = np.asarray(joint_positions, dtype=float)
    return centre_of_mass(robot, forward_kinematics(robot, alpha), masses,
                          elbows=elbow_positions(robot, alpha))


def planned_com_path(robot, trajectory, masses, count=COM_PATH_POINTS):
    """Return the CoM path (count, 3) of a sampled joint trajectory, evenly in time."""
    times = np.linspace(0.0, trajectory.duration, count)
    return com_positions(robot, trajectory.sample(times)[0], masses)


def robot_scene(robot, joint_positions, masses, com_path=None, shaking_force=None):
    """
    Parts of the robot at ``joint_positions`` (3,) carrying ``masses``, in the base frame.

    Base disc, upper arms (A_i B_i and the elbow's cross bar), the six rods, the platform
    (the polygon through the rods' lower ends) and the CoM; ``com_path`` (N, 3) adds the
    planned CoM path, ``shaking_force`` (3,) N an arrow from O of FORCE_SCALE m per N and
    its magnitude as a label.
    """
    alpha = np.asarray(joint_positions, dtype=float)
    platform = forward_kinematics(robot, alpha)
    elbows = elbow_positions(robot, alpha)
    anchors = robot.base_radius * robot.leg_directions
    rod_tops = np.repeat(elbows, 2, axis=0) + rod_attachments(robot, 0.0)
    joints = rod_attachments(robot, robot.platform_radius)
    rod_ends = platform + joints
    around = np.argsort(np.arctan2(joints[:, 1], joints[:, 0]))  # a polygon, not a zigzag
    parts = [
        Part('base', DISC, np.zeros((1, 3)),
             (2.0 * robot.base_radius, 2.0 * robot.base_radius, 0.02), COLOURS['base']),
        Part('upper_arms', LINES, np.concatenate([np.stack([anchors, elbows], axis=1),
                                                  rod_tops.reshape(3, 2, 3)]).reshape(-1, 3),
             (0.03, 0.0, 0.0), COLOURS['upper_arms']),
        Part('rods', LINES, np.stack([rod_tops, rod_ends], axis=1).reshape(-1, 3),
             (0.015, 0.0, 0.0), COLOURS['rods']),
        Part('platform', STRIP, rod_ends[np.append(around, around[0])], (0.02, 0.0, 0.0),
             COLOURS['platform']),
        Part('com', SPHERE, com_positions(robot, alpha, masses)[None], (0.05, 0.05, 0.05),
             COLOURS['com']),
    ]
    if com_path is not None:
        parts.append(Part('com_path', STRIP, np.asarray(com_path, dtype=float),
                          (0.012, 0.0, 0.0), COLOURS['com_path']))
    if shaking_force is not None:
        tip = FORCE_SCALE * np.asarray(shaking_force, dtype=float)
        parts += [Part('shaking_force', ARROW, np.stack([np.zeros(3), tip]), (0.02, 0.05, 0.08),
                       COLOURS['shaking_force']),
                  Part('shaking_force_label', TEXT, tip[None] + [0.0, 0.0, 0.05],
                       (0.0, 0.0, 0.05), COLOURS['shaking_force'],
                       f'shaking force {np.linalg.norm(tip) / FORCE_SCALE:.0f} N '
                       f'(arrow: 1 m per {1e-3 / FORCE_SCALE:g} kN)')]
    return parts


def objects_part(positions):
    """Return the Part of a belt's objects at ``positions`` (N, 3), one sphere each."""
    return Part('objects', SPHERE, np.asarray(positions, dtype=float).reshape(-1, 3),
                (OBJECT_DIAMETER,) * 3, COLOURS['objects'])
