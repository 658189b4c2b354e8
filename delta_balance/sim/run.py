"""
simulate(): execute a plan on the simulated robot and return what the force plate saw.

Row k of every array belongs to the servo step that starts at t_k = k / rate: the
configuration at t_k, and the wrench and torques of that step.  With PyBullet's
semi-implicit integrator a step changes the velocity from (q_k - q_k-1) / dt to
(q_k+1 - q_k) / dt, so its impulse is the acceleration centred on t_k, not on t_k+1.  The
link accelerations and angular-momentum rates are the centred differences of the link
positions and orientations, for the same t_k: they give what Newton and Euler say the
wrench must be, independently of the force plate.  On a compliant frame the same holds, in
the world frame, and ``SimResult.frame`` records what the frame did.
"""

from dataclasses import dataclass
import math

from delta_balance.model.description import GRAVITY
from delta_balance.model.dynamics import ShakingPeaks
from delta_balance.planning.trajectory import make_trajectory
from delta_balance.sim.frame import FrameMotion, free_vibration_time
from delta_balance.sim.simulator import DeltaSim
from delta_balance.sim.urdf import loop_gaps
import numpy as np
from scipy.spatial.transform import Rotation

SETTLE_TIME = 0.01  # s at rest before the move, where the static force is read
HOLD_TIME = 0.02  # s at rest after the move, to see it stop


@dataclass(frozen=True)
class SimResult(ShakingPeaks):
    """
    Time series of one simulated move, one row per servo step (see the module doc).

    Per-link arrays (N, links, 3) follow ``link_masses``: arms, rods, platform last.
    ``frame`` is what a compliant frame did (:class:`FrameMotion`), None on the force plate.
    """

    payload: float
    rate: float
    t: np.ndarray
    commanded_positions: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    joint_torques: np.ndarray
    saturated: np.ndarray
    platform_positions: np.ndarray
    platform_orientations: np.ndarray
    base_force: np.ndarray
    base_moment: np.ndarray
    link_masses: np.ndarray
    link_com_positions: np.ndarray
    link_com_accelerations: np.ndarray
    link_angular_momentum_rates: np.ndarray
    loop_gaps: np.ndarray
    static_force: np.ndarray
    frame: FrameMotion = None

    @property
    def weight(self):
        """Weight of the robot and payload, N (the magnitude of the static base force)."""
        return float(self.link_masses.sum() * np.linalg.norm(GRAVITY))

    @property
    def static_moment(self):
        """Moment about O of the links' weight at each row's configuration (simulator CoMs)."""
        return np.cross(self._first_moments, GRAVITY)

    @property
    def shaking_force(self):
        """Measured base force minus the weight, (N, 3): the plan's shaking_force."""
        return self.base_force - self.link_masses.sum() * GRAVITY

    @property
    def shaking_moment(self):
        """Measured base moment minus the static moment of the same configuration, (N, 3)."""
        return self.base_moment - self.static_moment

    @property
    def newton_force(self):
        """-sum over links of m a, (N, 3): what the shaking force must be (Newton)."""
        return -np.einsum('l,nlk->nk', self.link_masses, self.link_com_accelerations)

    @property
    def newton_euler_moment(self):
        """-sum over links of (p x m a + dh/dt), (N, 3): what the shaking moment must be."""
        arms = np.einsum('l,nlk->nlk', self.link_masses, self.link_com_accelerations)
        return -(np.cross(self.link_com_positions, arms).sum(axis=1)
                 + self.link_angular_momentum_rates.sum(axis=1))

    @property
    def max_tracking_error(self):
        """Largest |measured - commanded| joint position over the move, rad."""
        return float(np.abs(self.joint_positions - self.commanded_positions).max())

    @property
    def max_loop_gap(self):
        """Largest distance between a rod's end and its platform joint, m."""
        return float(self.loop_gaps.max())

    @property
    def max_orientation_drift(self):
        """Largest rotation of the platform from its assembled orientation, rad."""
        w = np.clip(np.abs(self.platform_orientations[:, 3]), 0.0, 1.0)
        return float((2.0 * np.arccos(w)).max())

    @property
    def saturated_steps(self):
        """Count the steps in which at least one joint hit torque_max."""
        return int(self.saturated.any(axis=1).sum())

    @property
    def _first_moments(self):
        return np.einsum('l,nlk->nk', self.link_masses, self.link_com_positions)


def simulate(robot, plan, payload=None, rate=1000.0, hold=None, frame=None, **sim_options):
    """
    Run ``plan`` on a simulated ``robot`` carrying ``payload`` kg (default: the plan's).

    The servo follows the plan's joint trajectory sampled at ``rate``: at t_k it is given
    q(t_k) and (q(t_k+1) - q(t_k)) * rate.  The robot rests for SETTLE_TIME first (the
    static force is read there) and ``hold`` s after: HOLD_TIME by default, or on a
    compliant ``frame`` (see DeltaSim) long enough to see it vibrate freely.  Other options
    go to DeltaSim.
    """
    payload = plan.payload if payload is None else payload
    if hold is None:
        hold = HOLD_TIME if frame is None else max(HOLD_TIME, free_vibration_time(frame))
    trajectory = make_trajectory(robot, plan.joint_names, plan.t, plan.joint_positions,
                                 plan.joint_velocities, plan.joint_accelerations)
    steps = math.ceil((plan.duration + hold) * rate - 1e-9)
    commands = trajectory.sample(np.arange(steps + 1) / rate)[0]
    velocity_commands = np.diff(commands, axis=0) * rate
    with DeltaSim(robot, payload=payload, rate=rate, frame=frame, **sim_options) as sim:
        sim.reset(commands[0])
        for _ in range(max(1, round(SETTLE_TIME * rate))):
            at_rest = sim.step(commands[0], np.zeros(3))
        states, links = [at_rest], [sim.link_states()]
        for position, velocity in zip(commands[:-1], velocity_commands):
            states.append(sim.step(position, velocity))
            links.append(sim.link_states())
        bodies, masses, inertias = sim.bodies, sim.link_masses.copy(), sim.link_inertias.copy()
        modes = None if sim.frame is None else sim.frame.modes
    taken, before = states[1:], states[:-1]  # what each step did, where it started

    def stacked(items, name):
        return np.array([getattr(item, name) for item in items])

    positions = np.array([state.positions for state in links])
    orientations = np.array([state.orientations for state in links])
    platform_positions = stacked(before, 'platform_position')
    return SimResult(
        payload=float(payload), rate=float(rate), t=np.arange(steps) / rate,
        commanded_positions=commands[:-1],
        joint_positions=stacked(before, 'joint_positions'),
        joint_velocities=stacked(before, 'joint_velocities'),
        joint_torques=stacked(taken, 'joint_torques'),
        saturated=stacked(taken, 'saturated'),
        platform_positions=platform_positions,
        platform_orientations=stacked(before, 'platform_orientation'),
        base_force=stacked(taken, 'base_force'),
        base_moment=stacked(taken, 'base_moment'),
        link_masses=masses,
        link_com_positions=positions[:-1],
        # at rest before the move: the position one step earlier is the same
        link_com_accelerations=np.diff(np.concatenate([positions[:1], positions]), n=2,
                                       axis=0) * rate ** 2,
        link_angular_momentum_rates=_angular_momentum_rates(orientations, inertias, rate),
        loop_gaps=loop_gaps(bodies, positions[:-1], orientations[:-1]).max(axis=1),
        static_force=at_rest.base_force,
        frame=None if modes is None else FrameMotion(
            modes=modes, rate=float(rate), move_end=float(plan.duration),
            displacements=stacked(before, 'frame_displacement'),
            platform_positions=platform_positions))


def _angular_momentum_rates(orientations, inertias, rate):
    """
    dh/dt about each link's CoM at t_k, (N, links, 3), from orientations at t_0..t_N.

    Over step k the link turns by R_k+1 R_k^-1, at omega = its rotation vector * rate; its
    momentum h = R I R^T omega uses the mid-step orientation.  At rest before t_0, h = 0.
    """
    steps, count = orientations.shape[0] - 1, orientations.shape[1]
    start = Rotation.from_quat(orientations[:-1].reshape(-1, 4))
    turn = (Rotation.from_quat(orientations[1:].reshape(-1, 4)) * start.inv()).as_rotvec()
    middle = (Rotation.from_rotvec(turn / 2.0) * start).as_matrix()
    omega_body = np.einsum('nji,nj->ni', middle, turn * rate)
    momentum = np.einsum('nij,nj->ni', middle, np.tile(inertias, (steps, 1)) * omega_body)
    momentum = np.concatenate([np.zeros((1, count, 3)), momentum.reshape(steps, count, 3)])
    return np.diff(momentum, axis=0) * rate
