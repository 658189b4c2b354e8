"""
Objects on a belt in the PyBullet world, which the gripper takes (no ROS).

Each object is a kinematic body: a sphere with no mass and no collision shape.  It cannot push
the robot or its frame, so the wrench on the base is the robot's alone.  Its weight reaches
the frame through the payload once the gripper holds it (DeltaSim.set_payload).

An object moves at its belt's velocity from where it was put, rides with the platform once
taken, and stays where it is let go.  Its body's position is its grasp point, where the tool
meets it.
"""

from delta_balance.sim.bullet import pybullet
from delta_balance.sim.scene import COLOURS, OBJECT_DIAMETER
import numpy as np

_IDENTITY = (0.0, 0.0, 0.0, 1.0)


class BeltObjects:
    """The objects of one PyBullet client, by handle: put, taken, let go, removed."""

    def __init__(self, client):
        self.client = client
        # handle -> [where it was put or let go (m), its belt's velocity (m/s), s since,
        # where it is now (m)]; the velocity None while the gripper holds it
        self._motions = {}
        self._visual = None

    def put(self, position, velocity):
        """Put an object at ``position`` (m) on a belt at ``velocity`` (m/s); return its handle."""
        if self._visual is None:
            self._visual = pybullet.createVisualShape(
                pybullet.GEOM_SPHERE, radius=OBJECT_DIAMETER / 2.0,
                rgbaColor=list(COLOURS['objects']), physicsClientId=self.client)
        position = np.array(position, dtype=float)
        handle = pybullet.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1,
                                          baseVisualShapeIndex=self._visual,
                                          basePosition=position.tolist(),
                                          physicsClientId=self.client)
        self._motions[handle] = [position, np.array(velocity, dtype=float), 0.0, position]
        return handle

    def take(self, handle):
        """Hold the object in the gripper: it rides with the platform from the next step on."""
        self._motions[handle][1] = None

    def let_go(self, handle):
        """Open the gripper on the object: it stays where it is."""
        position = self.state(handle)[0]
        self._motions[handle] = [position, np.zeros(3), 0.0, position]

    def remove(self, handle):
        del self._motions[handle]
        pybullet.removeBody(handle, physicsClientId=self.client)

    @property
    def handles(self):
        return tuple(self._motions)

    def state(self, handle):
        """Return where the object's body is (m) and its velocity (m/s; None: held)."""
        position, _ = pybullet.getBasePositionAndOrientation(handle,
                                                             physicsClientId=self.client)
        return np.array(position), self._motions[handle][1]

    def positions(self):
        """Return where every object is, (N, 3) m, in handle order: as last moved, unqueried."""
        return np.array([motion[3] for motion in self._motions.values()]).reshape(-1, 3)

    def advance(self, step, platform_position):
        """Move every object over ``step`` s: along its belt, or to the platform holding it."""
        for handle, motion in self._motions.items():
            origin, velocity, elapsed, _ = motion
            if velocity is not None and not velocity.any():
                continue
            motion[2] = elapsed + step
            motion[3] = np.array(platform_position if velocity is None
                                 else origin + motion[2] * velocity)
            pybullet.resetBasePositionAndOrientation(handle, motion[3].tolist(), _IDENTITY,
                                                     physicsClientId=self.client)
