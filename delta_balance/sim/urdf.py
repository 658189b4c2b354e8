"""
The PyBullet multibody of a Delta robot, generated from its description at run time.

One multibody holds the base and, per leg, the actuated upper arm (revolute joint at A_i)
and the two rods of the parallelogram forearm (ball joints at the elbow, ``forearm_width``
apart along the arm's axis).  The platform is a separate body; each rod's lower end is tied
to it by a point-to-point constraint, which closes the loops.  Because the two rods of a leg
stay parallel, the platform keeps its orientation, as on a real Delta.

Link masses and centres of mass follow the description's point-mass split (doc/method.md,
"Mass model"): an upper arm of mass m1 has its CoM at ``upper_arm_at_elbow * a`` from A_i,
each rod of mass m2 / 2 at ``(1 - forearm_at_elbow) * b`` from the elbow, so the linear
momentum of the simulated robot is that of the model.  The description has no rotational
inertia; each link gets that of a uniform tube of its own length about its CoM (radius
length / LINK_SLENDERNESS), the platform that of a disc of radius r.
"""

from dataclasses import dataclass
import os
import tempfile

from delta_balance.model.kinematics import elbow_positions, forward_kinematics
from delta_balance.sim.bullet import pybullet, quiet
import numpy as np
from scipy.spatial.transform import Rotation

LINK_SLENDERNESS = 40.0
SIDES = (1.0, -1.0)  # the two rods of a forearm, at +-forearm_width / 2 along v_i
UNBREAKABLE = 1e9  # N: constraint force cap (PyBullet's default, 500 N, would give way)
_COLOURS = {'base': '0.35 0.35 0.4 1', 'upper_arm': '0.85 0.45 0.1 1',
            'rod': '0.6 0.6 0.65 1', 'platform': '0.15 0.45 0.8 1'}


@dataclass(frozen=True)
class DeltaBodies:
    """
    Ids and local geometry of one built Delta, what the simulator needs to read it.

    Per-link arrays follow ``links`` (joint indices of the multibody: the three upper
    arms, then the six rods, leg-major in SIDES order) and end with the platform.
    Inertias are principal, kg m^2, in each link's CoM frame.
    """

    robot_id: int
    platform_id: int
    arm_joints: tuple
    rod_joints: tuple
    base_constraint: int
    link_masses: np.ndarray
    link_inertias: np.ndarray
    rod_tip_offsets: np.ndarray
    platform_joint_offsets: np.ndarray
    base_mass: float

    @property
    def links(self):
        return self.arm_joints + self.rod_joints


def build_delta(client, robot, platform_mass, mount=(-1, -1)):
    """
    Create the robot and its platform in ``client`` and close the loops.

    The base is a free body fixed at O by a constraint to ``mount`` (body id, link index):
    the world by default (the force plate, :meth:`DeltaSim.step` reads its reaction), or a
    link of a compliant frame.  No joint has a motor, damping or friction, and the inertias
    are those written in the generated files.
    """
    with tempfile.TemporaryDirectory() as folder:
        ids = []
        for name, text in (('delta', robot_urdf(robot)),
                           ('platform', platform_urdf(robot, platform_mass))):
            path = os.path.join(folder, f'{name}.urdf')
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(text)
            with quiet():
                ids.append(pybullet.loadURDF(
                    path, useFixedBase=False, physicsClientId=client,
                    flags=pybullet.URDF_USE_INERTIA_FROM_FILE |
                    pybullet.URDF_MAINTAIN_LINK_ORDER))
    robot_id, platform_id = ids
    kinds = [pybullet.getJointInfo(robot_id, joint, physicsClientId=client)[2]
             for joint in range(pybullet.getNumJoints(robot_id, physicsClientId=client))]
    arm_joints = tuple(j for j, kind in enumerate(kinds) if kind == pybullet.JOINT_REVOLUTE)
    rod_joints = tuple(j for j, kind in enumerate(kinds) if kind == pybullet.JOINT_SPHERICAL)
    for body, link in [(robot_id, link) for link in range(-1, len(kinds))] + [(platform_id, -1)]:
        pybullet.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0,
                                jointDamping=0.0, physicsClientId=client)
    _switch_off_motors(client, robot_id, arm_joints, rod_joints)
    base_constraint = pybullet.createConstraint(
        robot_id, -1, *mount, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 0],
        physicsClientId=client)
    rod_tip = np.array([robot.forearm_at_elbow * robot.forearm_length, 0.0, 0.0])
    platform_offsets = rod_attachments(robot, robot.platform_radius)
    constraints = [base_constraint] + [
        pybullet.createConstraint(robot_id, rod, platform_id, -1, pybullet.JOINT_POINT2POINT,
                                  [0, 0, 0], rod_tip.tolist(), offset.tolist(),
                                  physicsClientId=client)
        for rod, offset in zip(rod_joints, platform_offsets)]
    for constraint in constraints:
        pybullet.changeConstraint(constraint, maxForce=UNBREAKABLE, physicsClientId=client)
    masses, inertias = link_inertia(robot, platform_mass)
    return DeltaBodies(robot_id=robot_id, platform_id=platform_id, arm_joints=arm_joints,
                       rod_joints=rod_joints, base_constraint=base_constraint,
                       link_masses=masses, link_inertias=inertias,
                       rod_tip_offsets=np.tile(rod_tip, (len(rod_joints), 1)),
                       platform_joint_offsets=platform_offsets, base_mass=base_mass(robot))


def assemble(client, bodies, robot, alpha, origin=(0.0, 0.0, 0.0)):
    """
    Put the robot at rest at joint angles ``alpha``, loops closed (forward kinematics).

    Its base is put at ``origin`` (world, m), unrotated.
    """
    alpha = np.asarray(alpha, dtype=float)
    platform = forward_kinematics(robot, alpha)
    origin = np.asarray(origin, dtype=float)
    for body, position in ((bodies.robot_id, origin), (bodies.platform_id, platform + origin)):
        pybullet.resetBasePositionAndOrientation(body, list(position), [0, 0, 0, 1],
                                                 physicsClientId=client)
        pybullet.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=client)
    for joint, angle in zip(bodies.arm_joints, alpha):
        pybullet.resetJointState(bodies.robot_id, joint, angle, 0.0, physicsClientId=client)
    quaternions = _rod_quaternions(robot, alpha, elbow_positions(robot, alpha), platform)
    for joint, quaternion in zip(bodies.rod_joints, quaternions):
        pybullet.resetJointStateMultiDof(bodies.robot_id, joint, quaternion.tolist(),
                                         [0.0, 0.0, 0.0], physicsClientId=client)


def link_inertia(robot, platform_mass):
    """Masses (10,) and principal inertias (10, 3) of the arms, the rods and the platform."""
    rod_mass = robot.forearm_mass / 2.0
    masses = np.array([robot.upper_arm_mass] * 3 + [rod_mass] * 6 + [platform_mass])
    inertias = np.array([_tube_inertia(robot.upper_arm_mass, robot.upper_arm_length)] * 3
                        + [_tube_inertia(rod_mass, robot.forearm_length)] * 6
                        + [platform_inertia(robot, platform_mass)])
    return masses, inertias


def platform_inertia(robot, mass):
    """Principal inertia of the platform (with its payload) about P, kg m^2."""
    return _disc_inertia(mass, robot.platform_radius)


def base_mass(robot):
    """
    Return the base plate's mass: that of the links, which keeps the solver well scaled.

    It is part of the frame, not of the robot: its weight is taken out of the wrench.
    """
    return 3.0 * (robot.upper_arm_mass + robot.forearm_mass) + robot.platform_mass


def loop_gaps(bodies, positions, orientations):
    """
    Distance, m, from each rod's lower end to its point on the platform, (..., 6).

    ``positions`` (..., links, 3) and ``orientations`` (..., links, 4, xyzw) are the CoM
    frames of ``bodies.links`` followed by the platform's, as :meth:`DeltaSim.link_states`.
    """
    rods = slice(len(bodies.arm_joints), len(bodies.links))
    tips = positions[..., rods, :] + rotate(orientations[..., rods, :], bodies.rod_tip_offsets)
    sockets = positions[..., -1:, :] + rotate(orientations[..., -1:, :],
                                              bodies.platform_joint_offsets)
    return np.linalg.norm(tips - sockets, axis=-1)


def rotate(quaternions, vectors):
    """Rotate ``vectors`` (..., 3) by unit ``quaternions`` (..., 4, xyzw), broadcast."""
    axis, scalar = quaternions[..., :3], quaternions[..., 3:]
    twice = 2.0 * np.cross(axis, vectors)
    return vectors + scalar * twice + np.cross(axis, twice)


def robot_urdf(robot):
    """
    URDF text of the base, the arms and the rods (no collision shapes: none can touch).

    Each leg's joint frame has x = u_i, so the arm turns about -y = -v_i: a positive angle
    lifts it, as alpha_i does (doc/method.md, "Geometry").
    """
    a, b = robot.upper_arm_length, robot.forearm_length
    masses, inertias = link_inertia(robot, robot.platform_mass)
    mass = base_mass(robot)
    parts = [f'<?xml version="1.0"?><robot name="{robot.name}">',
             _link('base', mass, [0, 0, 0], _disc_inertia(mass, robot.base_radius),
                   _disc_visual(robot.base_radius, robot.base_radius / 10.0, 'base'))]
    for leg, (name, theta) in enumerate(zip(robot.joint_names, robot.leg_angles)):
        arm = f'upper_arm_{leg + 1}'
        anchor = robot.base_radius * robot.leg_directions[leg]
        parts.append(_link(arm, masses[leg], [robot.upper_arm_at_elbow * a, 0, 0],
                           inertias[leg], _tube_visual(a, 'upper_arm')))
        parts.append(
            f'<joint name="{name}" type="revolute"><parent link="base"/><child link="{arm}"/>'
            f'<origin xyz="{_numbers(anchor)}" rpy="0 0 {_numbers([theta])}"/>'
            f'<axis xyz="0 -1 0"/><limit lower="{_numbers([robot.position_min])}" '
            f'upper="{_numbers([robot.position_max])}" effort="{_numbers([robot.torque_max])}" '
            f'velocity="{_numbers([robot.velocity_max])}"/>'
            '<dynamics damping="0" friction="0"/></joint>')
        for index, side in enumerate(SIDES):
            rod, link = f'rod_{leg + 1}_{index + 1}', 3 + 2 * leg + index
            parts.append(_link(rod, masses[link], [(1.0 - robot.forearm_at_elbow) * b, 0, 0],
                               inertias[link], _tube_visual(b, 'rod')))
            parts.append(
                f'<joint name="elbow_{leg + 1}_{index + 1}" type="spherical">'
                f'<parent link="{arm}"/><child link="{rod}"/>'
                f'<origin xyz="{_numbers([a, side * robot.forearm_width / 2.0, 0.0])}"/>'
                '<dynamics damping="0" friction="0"/></joint>')
    parts.append('</robot>')
    return '\n'.join(parts)


def platform_urdf(robot, mass):
    """URDF text of the platform, a free body whose CoM is its centre P."""
    radius = robot.platform_radius
    return '\n'.join(['<?xml version="1.0"?><robot name="platform">',
                      _link('platform', mass, [0, 0, 0], platform_inertia(robot, mass),
                            _disc_visual(radius, radius / 4.0, 'platform')), '</robot>'])


def _switch_off_motors(client, robot_id, arm_joints, rod_joints):
    """Switch off the motors PyBullet puts on every joint: passive joints move freely."""
    pybullet.setJointMotorControlArray(robot_id, arm_joints, pybullet.VELOCITY_CONTROL,
                                       forces=[0.0] * len(arm_joints), physicsClientId=client)
    for joint in rod_joints:
        pybullet.setJointMotorControlMultiDof(robot_id, joint, pybullet.POSITION_CONTROL,
                                              targetPosition=[0, 0, 0, 1],
                                              positionGain=0.0, velocityGain=0.0,
                                              force=[0.0, 0.0, 0.0], physicsClientId=client)


def _leg_frames(robot):
    """(u_i, v_i): radial and tangential unit vectors, (3, 3) each."""
    u = robot.leg_directions
    return u, np.stack([-u[:, 1], u[:, 0], np.zeros(3)], axis=1)


def rod_attachments(robot, radius):
    """Where the rods meet a body of ``radius``: r u_i +- w/2 v_i, (6, 3), leg-major."""
    u, v = _leg_frames(robot)
    sides = np.array(SIDES)[None, :, None] * (robot.forearm_width / 2.0)
    return (radius * u[:, None, :] + sides * v[:, None, :]).reshape(-1, 3)


def _rod_quaternions(robot, alpha, elbows, platform):
    """Ball-joint quaternions (6, 4) that point each rod (its x) from elbow to platform."""
    u, v = _leg_frames(robot)
    arm_x = np.cos(alpha)[:, None] * u + np.sin(alpha)[:, None] * np.array([0.0, 0.0, 1.0])
    arm = Rotation.from_matrix(np.stack([arm_x, v, np.cross(arm_x, v)], axis=2))
    along = platform + robot.platform_radius * u - elbows
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    across = v - np.sum(v * along, axis=1, keepdims=True) * along
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    rod = Rotation.from_matrix(np.stack([along, across, np.cross(along, across)], axis=2))
    return np.repeat((arm.inv() * rod).as_quat(), len(SIDES), axis=0)


def _tube_inertia(mass, length):
    radius = length / LINK_SLENDERNESS
    transverse = mass * (length ** 2 / 12.0 + radius ** 2 / 4.0)
    return np.array([mass * radius ** 2 / 2.0, transverse, transverse])


def _disc_inertia(mass, radius):
    return mass * radius ** 2 * np.array([0.25, 0.25, 0.5])


def _link(name, mass, com, inertia, visual):
    ixx, iyy, izz = _numbers(inertia).split()
    return (f'<link name="{name}"><inertial><origin xyz="{_numbers(com)}"/>'
            f'<mass value="{_numbers([mass])}"/><inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" '
            f'ixy="0" ixz="0" iyz="0"/></inertial>{visual}</link>')


def _tube_visual(length, colour):
    """Draw a cylinder along the link's x from its origin to ``length``."""
    return (f'<visual><origin xyz="{_numbers([length / 2.0, 0, 0])}" '
            f'rpy="0 {_numbers([np.pi / 2.0])} 0"/><geometry><cylinder '
            f'radius="{_numbers([length / LINK_SLENDERNESS])}" length="{_numbers([length])}"/>'
            f'</geometry>{_material(colour)}</visual>')


def _disc_visual(radius, thickness, colour):
    return (f'<visual><geometry><cylinder radius="{_numbers([radius])}" '
            f'length="{_numbers([thickness])}"/></geometry>{_material(colour)}</visual>')


def _material(colour):
    return f'<material name="{colour}"><color rgba="{_COLOURS[colour]}"/></material>'


def _numbers(values):
    """Space-separated numbers at full precision (repr of a numpy float is not URDF)."""
    return ' '.join(repr(float(value)) for value in values)
