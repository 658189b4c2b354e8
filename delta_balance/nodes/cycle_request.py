"""
The cycle request of the ``cycle`` topic: build one, and read one back (or say what is wrong).

A sensor_msgs/MultiDOFJointState in the base frame, whose ``joint_names`` are
:data:`protocol.CYCLE_ENTRIES`: the pick and the place (tool positions, m), the lift above
them (translation (0, 0, lift)), every rotation the identity, the object's weight as the
pick's wrench (force.z = -object_mass g; an empty ``wrench`` means no object), and the
pick's belt velocity as its twist (linear, horizontal; an empty ``twist`` or a zero one means
a pick at rest), the pick's position then being the object's at ``header.stamp``.  The
contract is in doc/cycles.md, "Cycles over the topics".
"""

import math

from delta_balance import protocol
from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import GRAVITY
from geometry_msgs.msg import Transform, Twist, Wrench
import numpy as np
from sensor_msgs.msg import MultiDOFJointState

STANDARD_GRAVITY = -float(GRAVITY[2])  # m/s^2: the object's weight over its mass
ROTATION_TOLERANCE = 1e-6  # of a unit quaternion's components from the identity's


def cycle_message(pick, place, lift, object_mass=0.0, frame_id=protocol.BASE_FRAME,
                  belt_velocity=None):
    """
    Build the request for one pick of ``object_mass`` kg at ``pick`` set down at ``place``.

    ``belt_velocity`` (m/s, 3 values) is the pick's twist; None leaves the twist empty.
    """
    message = MultiDOFJointState(joint_names=list(protocol.CYCLE_ENTRIES))
    message.header.frame_id = frame_id
    for point in (pick, place, (0.0, 0.0, lift)):
        transform = Transform()
        transform.translation.x, transform.translation.y, transform.translation.z = (
            float(value) for value in point)
        message.transforms.append(transform)
    message.wrench = [Wrench() for _ in protocol.CYCLE_ENTRIES]
    message.wrench[0].force.z = -float(object_mass) * STANDARD_GRAVITY
    if belt_velocity is not None:
        message.twist = [Twist() for _ in protocol.CYCLE_ENTRIES]
        linear = message.twist[0].linear
        linear.x, linear.y, linear.z = (float(value) for value in belt_velocity)
    return message


def read_cycle_message(message, frame_id):
    """
    Return (pick, place, lift, object_mass, belt) of a request in ``frame_id`` (m, kg, m/s).

    ``belt`` is the pick's belt velocity (3,), None for a pick at rest.  Refuses
    (DeltaBalanceError) another frame, other entries, a value that is not finite, a
    rotation, a wrench or a twist the contract has no use for (a place on a belt among
    them), a lift that is not vertical and a belt velocity that is not.  The planner refuses
    what is out of reach, masses out of range and a belt too fast to ride.
    """
    if message.header.frame_id not in ('', frame_id):
        raise DeltaBalanceError(f'cycle frame {message.header.frame_id!r} is not {frame_id!r}')
    names = tuple(message.joint_names)
    if names != protocol.CYCLE_ENTRIES or len(message.transforms) != len(names):
        raise DeltaBalanceError(
            f'a cycle request has joint_names {list(protocol.CYCLE_ENTRIES)} and a transform '
            f'each; got joint_names {list(names)} and {len(message.transforms)} transforms')
    if len(message.wrench) not in (0, len(names)):
        raise DeltaBalanceError(f'a cycle request has no wrench or one per joint name; got '
                                f'{len(message.wrench)}')
    points = {}
    for name, transform in zip(names, message.transforms):
        translation, rotation = transform.translation, transform.rotation
        point = (translation.x, translation.y, translation.z)
        quaternion = (rotation.x, rotation.y, rotation.z, rotation.w)
        if not all(math.isfinite(value) for value in point + quaternion):
            raise DeltaBalanceError(f'the {name} transform has a value that is not finite: '
                                    f'translation {list(point)}, rotation {list(quaternion)}')
        if max(abs(value) for value in quaternion[:3]) > ROTATION_TOLERANCE \
                or abs(abs(quaternion[3]) - 1.0) > ROTATION_TOLERANCE:
            raise DeltaBalanceError(
                f'the {name} rotation (x, y, z, w) = {list(quaternion)} is not the identity: a '
                'Delta robot has 3 degrees of freedom and keeps its tool parallel to the base, '
                'it cannot turn it')
        points[name] = point
    if points['lift'][:2] != (0.0, 0.0):
        raise DeltaBalanceError(f'the lift {list(points["lift"])} m is not vertical: give it '
                                'as the translation (0, 0, lift)')
    object_mass = 0.0
    if message.wrench:
        components = [(wrench.force.x, wrench.force.y, wrench.force.z, wrench.torque.x,
                       wrench.torque.y, wrench.torque.z) for wrench in message.wrench]
        if not all(math.isfinite(value) for row in components for value in row):
            raise DeltaBalanceError(f'a wrench has a value that is not finite: {components}')
        others = [value for row in components for value in row]
        del others[2]  # the pick's force.z: the object's weight
        if any(others):
            raise DeltaBalanceError(
                "only the pick's wrench force.z (= -object_mass g, N) is read; the other "
                f'components must be 0: {components}')
        object_mass = -components[0][2] / STANDARD_GRAVITY
    belt = _belt_velocity(message.twist, len(names))
    return points['pick'], points['place'], points['lift'][2], object_mass, belt


def _belt_velocity(twists, entries):
    """Return the pick's belt velocity (3,) of the request's twists, None at rest."""
    if len(twists) not in (0, entries):
        raise DeltaBalanceError(f'a cycle request has no twist or one per joint name; got '
                                f'{len(twists)}')
    components = [(twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x,
                   twist.angular.y, twist.angular.z) for twist in twists]
    if not all(math.isfinite(value) for row in components for value in row):
        raise DeltaBalanceError(f'a twist has a value that is not finite: {components}')
    others = [value for row in components for value in row]
    if others and others[2]:
        raise DeltaBalanceError(f"the pick's belt velocity {list(components[0][:3])} m/s is not "
                                'horizontal: a belt moves in the base plane')
    del others[:2]  # the pick's linear x and y: the belt velocity
    if len(components) > 1 and any(components[1][:3]):
        raise DeltaBalanceError(
            f'a place on a belt ({list(components[1][:3])} m/s) is not planned over the topics '
            'yet: each request ends at rest, and none plans the way off a moving place to rest '
            '(the steady cycle on two belts: delta-balance cycle --place-conveyor-speed)')
    if any(others):
        raise DeltaBalanceError("only the pick's twist linear x and y (the belt velocity, m/s) "
                                f'are read; the other components must be 0: {components}')
    if components and any(components[0][:2]):
        return np.array([components[0][0], components[0][1], 0.0])
    return None
