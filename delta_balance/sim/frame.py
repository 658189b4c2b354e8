"""
The compliant frame of the simulator: the robot's base held by the frame's modes.

Mode k (unit direction d_k, frequency f_k, damping zeta_k, modal mass m_k; doc/method.md, "Frame
mode") is a prismatic joint along d_k in a chain from a fixed root, and the robot's base is
fixed to the chain's last link.  The links only translate along orthogonal directions, so
the joint-space mass matrix is diagonal: root first in falling modal mass, joint j carries
its link, the links after it and everything that rides on the frame (the base and the robot),
m_k in all.  Directions without a mode stay rigid and the base never turns.  The modal
masses are the frame as installed: a payload changes what rides, not m_k.

The spring-damper is a joint force set before each step from the state at its start.
PyBullet integrates semi-implicitly (v += h a, then x += h v); with k = m w^2 and
c = 2 zeta w m it would vibrate about (w h)^2 / 24 too fast and decay too fast.  Instead k'
and c' give the discrete free vibration exactly the continuous eigenvalues
exp((-zeta w +- i w_d) h), so its frequency and decay are exact at any rate.  A force still
acts through the one step: the impulse of a step leaves w_d h exp(zeta w h) / sin(w_d h)
times the amplitude that the same impulse leaves on the continuous mode.
"""

from dataclasses import dataclass
import math

from delta_balance.model.description import GRAVITY, RobotDescriptionError
from delta_balance.sim.bullet import pybullet
import numpy as np

STEPS_PER_PERIOD = 10  # fewest steps per period of a mode's highest frequency, f (1 + u)
EQUAL_MASS_GAP = 1e-6  # share of modal mass a chain link gets where two modal masses tie
FREE_VIBRATION_PERIODS = 8.0  # periods of the slowest mode that simulate() holds after a move
FREE_AFTER_STEPS = 2  # steps after the plan ends before the robot's force has stopped


def frame_modes(frame):
    """Return (modes, frequency_uncertainty) of a Frame, or of a plain sequence of modes (0)."""
    if hasattr(frame, 'modes'):
        return tuple(frame.modes), float(frame.frequency_uncertainty)
    return tuple(frame), 0.0


def free_vibration_time(frame):
    """Return how long, s, simulate() holds after a move to see ``frame`` vibrate freely."""
    return FREE_VIBRATION_PERIODS / min(mode.frequency for mode in frame_modes(frame)[0])


def check_frame(frame, rate, riding_mass):
    """
    Refuse a frame the simulator cannot hold at ``rate`` Hz with ``riding_mass`` kg on it.

    The chain needs one to three mutually orthogonal unit directions; every mode needs at
    least STEPS_PER_PERIOD steps per period at its highest frequency f (1 + u), and a modal
    mass larger than what rides on the frame.
    """
    modes, uncertainty = frame_modes(frame)
    directions = _directions(modes)
    if not (modes and np.allclose(directions @ directions.T, np.eye(len(modes)), rtol=0.0,
                                  atol=1e-6)):
        raise RobotDescriptionError(
            f'frame.modes directions {directions.tolist()!r} must be 1 to 3 mutually '
            'orthogonal unit vectors')
    for index, mode in enumerate(modes):
        fastest = mode.frequency * (1.0 + uncertainty)
        if not fastest <= rate / STEPS_PER_PERIOD:
            raise RobotDescriptionError(
                f'frame.modes[{index}].frequency = {mode.frequency!r} Hz is too fast for the '
                f'simulator at {rate:g} Hz: f (1 + frequency_uncertainty {uncertainty:g}) = '
                f'{fastest:g} Hz must be <= rate / {STEPS_PER_PERIOD} = '
                f'{rate / STEPS_PER_PERIOD:g} Hz')
    _check_riding_mass(modes, riding_mass)


class CompliantFrame:
    """
    The frame's modes in PyBullet ``client`` at ``rate`` Hz with ``riding_mass`` kg on it.

    Per-mode arrays follow ``modes``.  :attr:`mount` is the (body, link) to fix the robot's
    base to.  Call :meth:`push` before each step and :meth:`read` after it.
    """

    def __init__(self, client, frame, rate, riding_mass):
        check_frame(frame, rate, riding_mass)
        self.modes = frame_modes(frame)[0]
        self.client, self.time_step = client, 1.0 / rate
        self.directions = _directions(self.modes)
        # joint j of the chain (root first) carries the modal mass of mode order[j]
        order = np.argsort([-mode.modal_mass for mode in self.modes], kind='stable')
        carried = np.array([self.modes[k].modal_mass for k in order])
        for j in range(len(carried) - 2, -1, -1):  # a link of a tie still needs some mass
            carried[j] = max(carried[j], carried[j + 1] * (1.0 + EQUAL_MASS_GAP))
        self._last_carried, count = carried[-1], len(order)
        self.body = pybullet.createMultiBody(
            baseMass=0.0,  # a fixed root
            linkMasses=np.append(-np.diff(carried), 1.0).tolist(),  # last: set_riding_mass
            linkCollisionShapeIndices=[-1] * count, linkVisualShapeIndices=[-1] * count,
            linkPositions=[[0, 0, 0]] * count, linkOrientations=[[0, 0, 0, 1]] * count,
            linkInertialFramePositions=[[0, 0, 0]] * count,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * count,
            linkParentIndices=list(range(count)),
            linkJointTypes=[pybullet.JOINT_PRISMATIC] * count,
            linkJointAxis=self.directions[order].tolist(), physicsClientId=client)
        for link in range(-1, count):
            pybullet.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0,
                                    jointDamping=0.0, physicsClientId=client)
        self.mount = (self.body, count - 1)
        joints = np.empty(count, dtype=int)
        joints[order] = np.arange(count)
        self.joints = joints.tolist()
        pybullet.setJointMotorControlArray(self.body, self.joints, pybullet.VELOCITY_CONTROL,
                                           forces=[0.0] * count, physicsClientId=client)
        self.set_riding_mass(riding_mass)
        masses = np.empty(count)
        masses[order] = carried
        omega = 2.0 * np.pi * np.array([mode.frequency for mode in self.modes])
        damping = np.array([mode.damping for mode in self.modes], dtype=float)
        decay = np.exp(-damping * omega * self.time_step)
        turn = omega * np.sqrt(1.0 - damping ** 2) * self.time_step
        # One step under -k' x - c' v maps (x, v) by a matrix of determinant 1 - h c' / m and
        # trace 2 - h c' / m - h^2 k' / m: set them to the exact exp(-2 zeta w h), 2 exp(..) cos
        self._damper = masses * (1.0 - decay ** 2) / self.time_step
        self._spring = masses * (1.0 - 2.0 * decay * np.cos(turn) + decay ** 2) / \
            self.time_step ** 2
        self._preload = -masses * (self.directions @ GRAVITY)  # x = 0 carries the weight
        self.reset()

    def reset(self, displacements=None):
        """Put the modes at rest at ``displacements`` (m, default 0); return the base's offset."""
        x = np.zeros(len(self.modes)) if displacements is None else \
            np.asarray(displacements, dtype=float).reshape(-1)
        if x.shape != (len(self.modes),) or not np.all(np.isfinite(x)):
            raise ValueError(f'frame displacements {np.asarray(displacements).tolist()!r} '
                             f'must be {len(self.modes)} finite numbers, one per mode')
        for joint, value in zip(self.joints, x):
            pybullet.resetJointState(self.body, joint, value, 0.0, physicsClientId=self.client)
        self._x, self._v = x, np.zeros_like(x)
        return x @ self.directions

    def set_riding_mass(self, kg):
        """Keep every modal mass with ``kg`` riding on the frame (the last link makes it up)."""
        _check_riding_mass(self.modes, kg)
        pybullet.changeDynamics(self.body, len(self.modes) - 1, mass=self._last_carried - kg,
                                physicsClientId=self.client)

    def push(self):
        """Set the spring-damper force of each mode for the coming step."""
        forces = self._preload - self._spring * self._x - self._damper * self._v
        pybullet.setJointMotorControlArray(self.body, self.joints, pybullet.TORQUE_CONTROL,
                                           forces=forces.tolist(), physicsClientId=self.client)

    def read(self):
        """After a step: the displacements (modes,), the base's offset (3,) and acceleration."""
        states = pybullet.getJointStates(self.body, self.joints, physicsClientId=self.client)
        values = np.array([state[column] for column in (0, 1) for state in states])
        x, v = values[:len(states)], values[len(states):]
        acceleration = (v - self._v) @ self.directions / self.time_step
        self._x, self._v = x, v
        return x, x @ self.directions, acceleration


@dataclass(frozen=True)
class FrameMotion:
    """
    What the compliant frame did in one simulated move, row k at t_k = k / rate (SimResult).

    ``displacements`` (N, modes), m, along each mode's direction; ``platform_positions``
    (N, 3) the platform's centre in the world, m (minus ``offsets``: in the base frame);
    ``move_end``, s, when the plan ends.
    """

    modes: tuple
    rate: float
    move_end: float
    displacements: np.ndarray
    platform_positions: np.ndarray

    @property
    def offsets(self):
        """Where the base is, (N, 3), m: the sum of the modes' displacements along d_k."""
        return self.displacements @ _directions(self.modes)

    @property
    def residual_amplitudes(self):
        """
        Amplitude per mode (modes,), m, of the free vibration the move leaves, at its end.

        A = sqrt(x^2 + ((x' + zeta w x) / w_d)^2) once the robot's force has stopped, with x'
        the velocity of the free vibration through that sample and the one before (PyBullet's
        velocity is their difference, half a step late), carried back to ``move_end``.
        """
        omega, damping = self._omega_damping
        k = self._free_row
        now, before = self.displacements[k], self.displacements[k - 1]
        decay, turn = np.exp(-damping * omega / self.rate), self._damped_omega / self.rate
        velocity = self._damped_omega * (now * np.cos(turn) - before * decay) / np.sin(turn) \
            - damping * omega * now
        return free_vibration_amplitude(omega, damping, now, velocity) * \
            np.exp(damping * omega * (k / self.rate - self.move_end))

    @property
    def envelope_amplitudes(self):
        """
        Read the same amplitudes off the free vibration's peaks after the move, (modes,), m.

        Each peak of |x| (refined by a parabola through its three samples) is the envelope
        times sqrt(1 - zeta^2); carried back to ``move_end`` by exp(zeta w t), the median.
        """
        omega, damping = self._omega_damping
        after = np.abs(self.displacements[self._free_row:])
        left, middle, right = after[:-2], after[1:-1], after[2:]
        amplitudes = np.full(len(self.modes), np.nan)  # no peak: the hold was too short
        for mode in range(len(self.modes)):
            peaks = np.flatnonzero((middle[:, mode] >= left[:, mode])
                                   & (middle[:, mode] > right[:, mode]))
            if not len(peaks):
                continue
            y0, y1, y2 = left[peaks, mode], middle[peaks, mode], right[peaks, mode]
            shift = 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2)
            times = (self._free_row + 1 + peaks + shift) / self.rate - self.move_end
            amplitudes[mode] = np.median((y1 - 0.25 * (y0 - y2) * shift)
                                         * np.exp(damping[mode] * omega[mode] * times)) \
                / math.sqrt(1.0 - damping[mode] ** 2)
        return amplitudes

    @property
    def residual_amplitude(self):
        """Return the worst residual amplitude over the modes, m."""
        return float(self.residual_amplitudes.max())

    @property
    def platform_residual(self):
        """Largest distance, m, of the platform in the world from its rest point after the move."""
        after = np.arange(len(self.displacements)) / self.rate >= self.move_end
        rest = self.platform_positions[-1] - self.offsets[-1]
        return float(np.linalg.norm(self.platform_positions[after] - rest, axis=1).max())

    @property
    def _omega_damping(self):
        return (2.0 * np.pi * np.array([mode.frequency for mode in self.modes]),
                np.array([mode.damping for mode in self.modes], dtype=float))

    @property
    def _damped_omega(self):
        omega, damping = self._omega_damping
        return omega * np.sqrt(1.0 - damping ** 2)

    @property
    def _free_row(self):
        """Row r from which the robot's force has stopped: rows r - 1 and r fix the vibration."""
        return math.ceil(self.move_end * self.rate - 1e-9) + FREE_AFTER_STEPS


def free_vibration_amplitude(omega, damping, displacement, velocity):
    """Return the free vibration's envelope A = sqrt(x^2 + ((x' + zeta w x) / w_d)^2), m."""
    damped = omega * np.sqrt(1.0 - damping ** 2)
    return np.hypot(displacement, (velocity + damping * omega * displacement) / damped)


def _check_riding_mass(modes, riding_mass):
    for index, mode in enumerate(modes):
        if not mode.modal_mass > riding_mass:
            raise RobotDescriptionError(
                f'frame.modes[{index}].modal_mass = {mode.modal_mass!r} kg must exceed the '
                f'{riding_mass:.1f} kg that ride on the frame (the robot, its base and payload)')


def _directions(modes):
    return np.array([mode.direction for mode in modes], dtype=float).reshape(-1, 3)
