"""
DeltaSim: the simulated Delta robot on a force plate, stepped one servo period at a time.

The base is pinned to the world by a fixed constraint at O; its reaction, read after every
step, is the wrench that the robot puts on its frame (the force plate), rather than
PyBullet's joint force/torque sensors, which are less accurate in motion.  The base frame
is the world frame.  With a compliant ``frame`` (:mod:`delta_balance.sim.frame`) the base
is fixed to the frame's modes instead and moves with them, unrotated; positions stay in
the world frame.  The constraints are solved exactly by the Dantzig LCP solver, where the
default iterative solver leaves the loops and the weight measurably off.
"""

from dataclasses import dataclass
import time as wall_clock

from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import check_payload, GRAVITY
from delta_balance.model.dynamics import cross
from delta_balance.model.kinematics import inverse_kinematics
from delta_balance.sim.belt_objects import BeltObjects
from delta_balance.sim.bullet import pybullet, quiet
from delta_balance.sim.frame import CompliantFrame
from delta_balance.sim.urdf import (assemble, base_mass, build_delta, link_inertia, loop_gaps,
                                    platform_inertia)
import numpy as np

SOLVER_ITERATIONS = 50  # for PyBullet's fallback when the Dantzig solver fails
SATURATION_MARGIN = 1e-6  # a torque within this share of torque_max counts as saturated


class SimError(DeltaBalanceError):
    """A simulator option or command that cannot be simulated."""


@dataclass(frozen=True)
class SimStep:
    """
    The state at the end of one step (``time``, s since reset) and the wrench of the step.

    The wrench is what the robot puts on its frame, about O, in the base frame, its weight
    included; ``saturated`` flags the joints whose servo torque hit ``torque_max``.
    ``frame_displacement`` (modes,), m, is each frame mode's (empty on the force plate).
    """

    time: float
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    joint_torques: np.ndarray
    saturated: np.ndarray
    platform_position: np.ndarray
    platform_orientation: np.ndarray
    base_force: np.ndarray
    base_moment: np.ndarray
    frame_displacement: np.ndarray


@dataclass(frozen=True)
class LinkStates:
    """
    CoM positions (links, 3) and orientations (links, 4, xyzw) of the moving links.

    Links are in the order of ``DeltaSim.link_masses``: arms, rods, platform last.
    """

    positions: np.ndarray
    orientations: np.ndarray


class DeltaSim:
    """
    A PyBullet Delta robot built from ``robot``, carrying ``payload`` kg, at ``rate`` Hz.

    Headless unless ``gui``; as fast as possible unless ``real_time``, which paces
    :meth:`step` to the wall clock.  Use as a context manager, or call :meth:`close`.
    The base is pinned to the world (the force plate) unless ``frame`` gives the modes of a
    compliant frame (a Frame, or a sequence of modes) to hang it from.  ``objects`` are the
    belts' objects in its world (BeltObjects), which each step moves.
    """

    def __init__(self, robot, payload=0.0, rate=1000.0, gui=False, real_time=False,
                 frame=None):
        check_payload(robot, payload)
        if not (isinstance(rate, (int, float)) and np.isfinite(rate) and rate > 0.0):
            raise SimError(f'rate {rate!r} Hz must be a finite number > 0')
        self.robot, self.rate, self.real_time = robot, float(rate), bool(real_time)
        self.time_step = 1.0 / self.rate
        with quiet():
            self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        if self.client < 0:
            raise RuntimeError('PyBullet could not start' + (' a GUI' if gui else ''))
        pybullet.setGravity(*GRAVITY, physicsClientId=self.client)
        with quiet():  # it announces the solver switch on stdout
            pybullet.setPhysicsEngineParameter(
                fixedTimeStep=self.time_step, numSubSteps=0,
                constraintSolverType=pybullet.CONSTRAINT_SOLVER_LCP_DANTZIG,
                numSolverIterations=SOLVER_ITERATIONS, physicsClientId=self.client)
        self.payload = float(payload)
        self.objects = BeltObjects(self.client)
        self.frame = None
        try:
            if frame is not None:
                self.frame = CompliantFrame(self.client, frame, self.rate,
                                            _riding_mass(robot, payload))
            self.bodies = build_delta(self.client, robot, robot.platform_mass_with(payload),
                                      mount=(-1, -1) if self.frame is None else self.frame.mount)
        except BaseException:
            self.close()
            raise
        self.link_masses = self.bodies.link_masses.copy()
        self.link_inertias = self.bodies.link_inertias.copy()
        self.steps = 0
        self._wall_start = None
        self.reset()

    def reset(self, joint_positions=None, frame_displacements=None):
        """
        Re-assemble the robot at rest at ``joint_positions`` (default: IK of home).

        A compliant frame is put at rest at ``frame_displacements`` (m per mode, default 0).
        """
        alpha = inverse_kinematics(self.robot, self.robot.home) if joint_positions is None \
            else _vector('joint_positions', joint_positions)
        if self.frame is None and frame_displacements is not None:
            raise ValueError('frame_displacements need a compliant frame (DeltaSim frame=)')
        origin = np.zeros(3) if self.frame is None else self.frame.reset(frame_displacements)
        assemble(self.client, self.bodies, self.robot, alpha, origin)
        self._command(alpha, np.zeros(3))
        self.steps = 0
        self._wall_start = None

    def set_payload(self, kg):
        """Carry ``kg`` on the platform from now on (masses.payload_max applies)."""
        check_payload(self.robot, kg)
        if self.frame is not None:
            self.frame.set_riding_mass(_riding_mass(self.robot, kg))
        mass = self.robot.platform_mass_with(kg)
        inertia = platform_inertia(self.robot, mass)
        pybullet.changeDynamics(self.bodies.platform_id, -1, mass=mass,
                                localInertiaDiagonal=inertia.tolist(),
                                physicsClientId=self.client)
        self.payload = float(kg)
        self.link_masses[-1], self.link_inertias[-1] = mass, inertia

    def step(self, position_command, velocity_command):
        """
        Advance exactly one step of 1 / rate s under the servo and return the state.

        The servo (PyBullet POSITION_CONTROL, position and velocity gains 1, torque capped
        at ``torque_max``) moves each joint to ``position_command + velocity_command / rate``
        by the end of the step: give the position wanted now and the velocity to hold.
        """
        self._command(_vector('position_command', position_command),
                      _vector('velocity_command', velocity_command))
        if self.frame is not None:
            self.frame.push()
        pybullet.stepSimulation(physicsClientId=self.client)
        self.steps += 1
        if self.real_time:
            self._pace()
        state = self._read()
        self.objects.advance(self.time_step, state.platform_position)
        return state

    @property
    def time(self):
        """Return the simulated time since the last reset, s."""
        return self.steps / self.rate

    def link_states(self):
        """
        Where the moving links are now (their CoM frames), see :class:`LinkStates`.

        Forward kinematics is recomputed: PyBullet's cached link frames lag a step behind.
        """
        states = pybullet.getLinkStates(self.bodies.robot_id, self.bodies.links,
                                        computeForwardKinematics=1,
                                        physicsClientId=self.client)
        platform = pybullet.getBasePositionAndOrientation(self.bodies.platform_id,
                                                          physicsClientId=self.client)
        frames = [state[:2] for state in states] + [platform]
        return LinkStates(positions=np.array([frame[0] for frame in frames]),
                          orientations=np.array([frame[1] for frame in frames]))

    def platform_velocity(self):
        """Return the platform's velocity in the world (m/s), its frame's motion with it."""
        linear, _ = pybullet.getBaseVelocity(self.bodies.platform_id, physicsClientId=self.client)
        return np.array(linear)

    def loop_gap(self):
        """Largest distance, m, between a rod's lower end and its point on the platform."""
        links = self.link_states()
        return float(loop_gaps(self.bodies, links.positions, links.orientations).max())

    def close(self):
        """Disconnect from PyBullet (safe to call twice)."""
        if self.client is not None:
            pybullet.disconnect(physicsClientId=self.client)
            self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

    def _command(self, positions, velocities):
        count = len(self.bodies.arm_joints)
        pybullet.setJointMotorControlArray(
            self.bodies.robot_id, self.bodies.arm_joints, pybullet.POSITION_CONTROL,
            targetPositions=positions.tolist(), targetVelocities=velocities.tolist(),
            forces=[self.robot.torque_max] * count, positionGains=[1.0] * count,
            velocityGains=[1.0] * count, physicsClientId=self.client)

    def _read(self):
        joints = pybullet.getJointStates(self.bodies.robot_id, self.bodies.arm_joints,
                                         physicsClientId=self.client)
        platform = pybullet.getBasePositionAndOrientation(self.bodies.platform_id,
                                                          physicsClientId=self.client)
        reaction = pybullet.getConstraintState(self.bodies.base_constraint,
                                               physicsClientId=self.client)
        # one array for everything, then views: this runs at every step
        values = np.array([joint[column] for column in (0, 1, 3) for joint in joints]
                          + [*platform[0], *platform[1], *reaction])
        n = len(joints)
        torques = values[2 * n:3 * n]
        # The base plate is part of the frame: at rest, reaction + its weight + the
        # robot's push = 0.  Its CoM is at O, so its weight has no moment about O.
        force = -values[3 * n + 7:3 * n + 10] - self.bodies.base_mass * GRAVITY
        moment, displacement = -values[3 * n + 10:], np.zeros(0)
        if self.frame is not None:
            # On a compliant frame the base accelerates with it, and the constraint's
            # moment is about the base's centre, which has moved off O.
            displacement, offset, acceleration = self.frame.read()
            force = force + self.bodies.base_mass * acceleration
            moment = moment + cross(offset, force)
        return SimStep(
            time=self.time, joint_positions=values[:n], joint_velocities=values[n:2 * n],
            joint_torques=torques,
            saturated=np.abs(torques) >= self.robot.torque_max * (1.0 - SATURATION_MARGIN),
            platform_position=values[3 * n:3 * n + 3],
            platform_orientation=values[3 * n + 3:3 * n + 7],
            base_force=force, base_moment=moment, frame_displacement=displacement)

    def _pace(self):
        now = wall_clock.perf_counter()
        if self._wall_start is None:
            self._wall_start = now - self.time
        delay = self._wall_start + self.time - now
        if delay > 0.0:
            wall_clock.sleep(delay)


def _riding_mass(robot, payload):
    """Mass that rides on a compliant frame, kg: the base, the links, the platform, payload."""
    return base_mass(robot) + link_inertia(robot, robot.platform_mass_with(payload))[0].sum()


def _vector(name, values):
    vector = np.asarray(values, dtype=float).reshape(-1)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise SimError(f'{name} {np.asarray(values).tolist()!r} must be 3 finite numbers')
    return vector
