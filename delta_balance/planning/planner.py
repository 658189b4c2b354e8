"""
Rest-to-rest moves planned as a straight line of either the CoM or the platform.

A profile is ``<path>_<law>``: the point that moves on a straight line ('com', the paper's
method, or 'platform', the usual way a Delta is commanded) and the time law of
:data:`time_laws.TIME_LAWS` it follows.  ``com_bangbang`` is the paper's method and
``platform_quintic`` its baseline (doc/method.md, "Planning a move").
"""

from dataclasses import dataclass, fields, replace
import math

from delta_balance.model.description import check_payload
from delta_balance.model.dynamics import (force_lower_bound, LinkMotion, peak_magnitude,
                                          point_mass_dynamics, PointMassDynamics)
from delta_balance.model.kinematics import (inverse_kinematics, joint_jacobian, joint_rates,
                                            leg_geometry, UnreachableError)
from delta_balance.model.mass_model import (centre_of_mass, com_acceleration_bias, com_jacobian,
                                            PointMasses)
from delta_balance.planning.sampling import as_point, PlanningError, sample_times
from delta_balance.planning.shaped import shaped_law
from delta_balance.planning.time_laws import TIME_LAWS
import numpy as np

PATHS = ('com', 'platform')
SHAPED = 'shaped'  # the law planned per move against the frame (planning/shaped.py)
PROFILES = tuple(f'{path}_{law}' for path in PATHS for law in (*TIME_LAWS, SHAPED))
NEWTON_TOLERANCE = 1e-12
NEWTON_MAX_ITERATIONS = 25


class LimitError(PlanningError):
    """A plan that breaks a joint limit: which limit, the value, where and when."""

    def __init__(self, message, limit, value, time, joint, shortest_duration=None):
        super().__init__(message)
        self.limit, self.value, self.time, self.joint = limit, value, time, joint
        self.shortest_duration = shortest_duration


@dataclass(frozen=True)
class Plan(LinkMotion, PointMassDynamics):
    """
    A sampled move: the motion and its point-mass dynamics, one row per sample time ``t``.

    The arrays of :class:`LinkMotion` and :class:`PointMassDynamics` are its fields too.
    """

    profile: str
    payload: float
    duration: float
    moving_mass: float
    joint_names: tuple
    t: np.ndarray

    @property
    def peak_com_acceleration(self):
        return peak_magnitude(self.com_accelerations)

    @property
    def peak_joint_torque(self):
        """Largest |tau_i| over the move, per joint."""
        return np.abs(self.joint_torques).max(axis=0)

    @property
    def force_lower_bound(self):
        """4 M |S_end - S_start| / T^2: no rest-to-rest law of this move shakes less."""
        return force_lower_bound(self.moving_mass, self.com_positions, self.duration)

    @property
    def max_platform_path_deviation(self):
        """Largest distance of the platform from the straight segment start-goal."""
        return _distance_to_segment(self.platform_positions, self.platform_positions[0],
                                    self.platform_positions[-1])

    @property
    def max_com_path_deviation(self):
        """Largest distance of the CoM from the straight segment between its end points."""
        return _distance_to_segment(self.com_positions, self.com_positions[0],
                                    self.com_positions[-1])


def parse_profile(profile):
    """('com' | 'platform', time law name) of a profile name such as 'com_bangbang'."""
    path, _, law = str(profile).partition('_')
    if path not in PATHS or (law not in TIME_LAWS and law != SHAPED):
        raise PlanningError(f'unknown profile {profile!r}; known: {", ".join(PROFILES)}')
    return path, law


def time_law(robot, masses, start, goal, duration, rate, name, jerk_max=None):
    """
    Return the law ``name`` of a move: one of TIME_LAWS, or the shaped law of this move.

    The shaped law is built from the CoM's displacement S(goal) - S(start) (exact for a CoM
    line, the first-order force direction of a platform line) and ``robot.frame``'s modes;
    without a frame it is the bang-bang, and a move of zero length needs no shaping.
    """
    if name != SHAPED:
        return TIME_LAWS[name]
    displacement = centre_of_mass(robot, goal, masses) - centre_of_mass(robot, start, masses)
    if not displacement.any():
        return TIME_LAWS['bangbang']
    frame = robot.frame
    return shaped_law(duration, rate, masses.total, displacement,
                      frame.modes if frame else (), frame.frequency_uncertainty if frame else 0.0,
                      frame.residual_tolerance if frame else 1.0, jerk_max)


def check_limits(robot, plan):
    """
    Refuse a plan with a non-finite value or a joint beyond a limit.

    The error names the limit, the value, the joint and the time.
    """
    for field in fields(plan):
        value = getattr(plan, field.name)
        if isinstance(value, np.ndarray) and not np.all(np.isfinite(value)):
            sample = np.argwhere(~np.isfinite(value))[0][0]
            raise PlanningError(f'the plan has a non-finite {field.name} at '
                                f't = {plan.t[sample]:.4f} s')
    checks = (
        ('joints.position_min', plan.joint_positions, robot.position_min, np.less, 'rad'),
        ('joints.position_max', plan.joint_positions, robot.position_max, np.greater, 'rad'),
        ('joints.velocity_max', np.abs(plan.joint_velocities), robot.velocity_max, np.greater,
         'rad/s'),
        ('joints.torque_max', np.abs(plan.joint_torques), robot.torque_max, np.greater, 'N m'),
    )
    for limit, values, bound, breaks, unit in checks:
        broken = breaks(values, bound)
        if broken.any():
            sample, joint = np.argwhere(broken)[0]
            shortest = None
            advice = ''
            if limit in ('joints.velocity_max', 'joints.torque_max'):
                shortest = shortest_duration(robot, plan)
                advice = ('; no duration passes' if shortest is None else
                          f'; the shortest duration that passes is {shortest:.4f} s')
            value = float(values[sample, joint])
            raise LimitError(
                f'{robot.joint_names[joint]} {limit.split(".")[1].split("_")[0]} '
                f'{value:.6g} {unit} breaks {limit} = {bound:g} at t = {plan.t[sample]:.4f} s'
                f'{advice}', limit, value, float(plan.t[sample]), robot.joint_names[joint],
                shortest)


def shortest_duration(robot, plan):
    """
    Return the shortest duration at which the same move keeps its velocity and torque limits.

    None when the static torque alone is too high (see :func:`duration_bounds`).
    """
    bounds = duration_bounds(robot, plan)
    return None if bounds is None else max(bounds.values())


def duration_bounds(robot, plan):
    """
    Return the shortest duration that each of the velocity and torque limits allows, s.

    The geometric path of either profile does not depend on the duration T, so joint
    velocities scale as 1/T and torques as tau_static + tau_dynamic (T0 / T)^2: the bounds
    follow in closed form from one plan.  A dict keyed by the limit's description key, or
    None when the static torque alone is too high.
    """
    static = _static_torques(robot, plan)
    dynamic = (plan.joint_torques - static) * plan.duration ** 2
    if np.any(np.abs(static) > robot.torque_max):
        return None
    with np.errstate(divide='ignore', invalid='ignore'):
        headroom = np.where(dynamic > 0.0, robot.torque_max - static, robot.torque_max + static)
        inverse_square = np.where(dynamic != 0.0, headroom / np.abs(dynamic), np.inf)
    torque_bound = 1.0 / math.sqrt(inverse_square.min()) if np.isfinite(
        inverse_square.min()) else 0.0
    velocity_bound = np.abs(plan.joint_velocities).max() * plan.duration / robot.velocity_max
    return {'joints.velocity_max': float(velocity_bound), 'joints.torque_max': torque_bound}


def _static_torques(robot, plan):
    zeros = np.zeros_like(plan.joint_positions)
    masses = PointMasses.of(robot, plan.payload)
    at_rest = LinkMotion(plan.platform_positions, zeros, zeros, plan.joint_positions, zeros,
                         zeros)
    legs = leg_geometry(robot, plan.platform_positions, plan.joint_positions)
    return point_mass_dynamics(robot, masses, at_rest, legs).joint_torques


def plan_platform_path(robot, t, positions, velocities, accelerations, payload=0.0,
                       profile='sampled', check=True):
    """
    Plan a platform path sampled at times ``t`` (from 0, s): positions, velocities, (N, 3).

    The seam for timings that the planner's laws do not make (a jerk-limited generator, a
    time-optimal parametrisation): the same dynamics and, unless not ``check``, the same
    limit check as plan_move.
    """
    t = np.asarray(t, dtype=float)
    check_payload(robot, payload)
    masses = PointMasses.of(robot, payload)
    try:
        motion, legs = platform_motion(robot, positions, velocities, accelerations)
    except UnreachableError as error:
        raise PlanningError(f'the {profile} path leaves the workspace: {error}') from None
    plan = _make_plan(robot, masses, profile, payload, t, motion, legs)
    if check:
        check_limits(robot, plan)
    return plan


def plan_unchecked(robot, start, goal, duration, payload, profile, rate, jerk_max=None):
    """Plan the move as plan_move does, without checking the robot's limits."""
    _, law_name = parse_profile(profile)
    start, goal = as_point('start', start), as_point('goal', goal)
    check_payload(robot, payload)
    law = time_law(robot, PointMasses.of(robot, payload), start, goal, duration, rate, law_name,
                   jerk_max)
    return plan_law(robot, start, goal, duration, payload, profile, law, rate)


def plan_law(robot, start, goal, duration, payload, profile, law, rate):
    """
    Plan the straight move of ``profile``'s path from ``start`` to ``goal`` under ``law``.

    ``law`` is any time law (time_laws' interface); the plan is not checked against limits.
    """
    path, _ = parse_profile(profile)
    t = sample_times(duration, rate)
    masses = PointMasses.of(robot, payload)
    sigma, sigma_rate, sigma_accel = law.evaluate(t / duration)
    if path == 'platform':
        motion, legs = _straight_platform(robot, start, goal, duration, sigma, sigma_rate,
                                          sigma_accel)
    else:
        motion, legs = _straight_com(robot, masses, start, goal, duration, sigma, sigma_rate,
                                     sigma_accel)
    return _make_plan(robot, masses, profile, payload, t, motion, legs)


def platform_motion(robot, positions, velocities, accelerations):
    """Return the LinkMotion and LegGeometry of sampled platform positions, velocities, accels."""
    positions = np.asarray(positions, dtype=float)
    alpha = inverse_kinematics(robot, positions)
    legs = leg_geometry(robot, positions, alpha)
    alpha_rate, alpha_accel = joint_rates(legs, velocities, accelerations)
    return LinkMotion(positions, np.asarray(velocities, dtype=float),
                      np.asarray(accelerations, dtype=float), alpha, alpha_rate,
                      alpha_accel), legs


def join_plans(plans):
    """
    Join rest-to-rest plans run back to back into one Plan, times from the first one's start.

    Where two plans meet (at rest, at the same point), the later one's first sample stands
    for the instant.
    """
    if len(plans) == 1:
        return plans[0]
    starts = np.cumsum([0.0] + [plan.duration for plan in plans[:-1]])
    keep = [slice(0, -1)] * (len(plans) - 1) + [slice(None)]
    joined = {field.name: np.concatenate([getattr(plan, field.name)[part]
                                          for plan, part in zip(plans, keep)])
              for field in fields(Plan) if isinstance(getattr(plans[0], field.name), np.ndarray)}
    joined['t'] = np.concatenate([plan.t[part] + start
                                  for plan, start, part in zip(plans, starts, keep)])
    return replace(plans[0], duration=float(sum(plan.duration for plan in plans)), **joined)


def _make_plan(robot, masses, profile, payload, t, motion, legs):
    dynamics = point_mass_dynamics(robot, masses, motion, legs)
    return Plan(profile=profile, payload=float(payload), duration=float(t[-1]),
                moving_mass=masses.total, joint_names=robot.joint_names, t=t, **vars(motion),
                **vars(dynamics))


def _straight_platform(robot, start, goal, duration, sigma, sigma_rate, sigma_accel):
    """Move the platform on its straight line: motion and leg geometry of every sample."""
    displacement = goal - start
    return platform_motion(robot, start + sigma[:, None] * displacement,
                           (sigma_rate / duration)[:, None] * displacement,
                           (sigma_accel / duration ** 2)[:, None] * displacement)


def _straight_com(robot, masses, start, goal, duration, sigma, sigma_rate, sigma_accel):
    """
    Move the CoM on its straight line from S(start) to S(goal) under the law sigma.

    The platform's straight line under the same law is the first guess (S is nearly affine
    in P) of :func:`follow_com`.
    """
    ends = centre_of_mass(robot, np.array([start, goal]), masses)
    displacement = ends[1] - ends[0]
    return follow_com(robot, masses, start + sigma[:, None] * (goal - start),
                      ends[0] + sigma[:, None] * displacement,
                      (sigma_rate / duration)[:, None] * displacement,
                      (sigma_accel / duration ** 2)[:, None] * displacement)


def follow_com(robot, masses, guess, com, com_velocity, com_accel):
    """
    Return the LinkMotion and LegGeometry of the platform that puts the CoM on ``com`` (N, 3).

    S(P) = S(t) is solved for P at every sample by one vectorised Newton iteration from the
    platform positions ``guess``; velocities and accelerations follow from the chain rule,
    P' = G^-1 S' and P'' = G^-1 (S'' - bias) with G = dS/dP (``com_per_platform``).
    """
    position = np.asarray(guess, dtype=float)
    for _ in range(NEWTON_MAX_ITERATIONS):
        alpha = inverse_kinematics(robot, position)
        legs = leg_geometry(robot, position, alpha)
        error = centre_of_mass(robot, position, masses, legs.elbows) - com
        com_per_platform = com_jacobian(legs, joint_jacobian(legs), masses)
        if np.abs(error).max() <= NEWTON_TOLERANCE:
            break
        position = position - np.linalg.solve(com_per_platform, error[..., None])[..., 0]
    else:
        raise PlanningError(f'the CoM path from {com[0].tolist()} to {com[-1].tolist()} could '
                            f'not be followed: |S(P) - S(t)| = {np.abs(error).max():.3g} m after '
                            f'{NEWTON_MAX_ITERATIONS} Newton steps (near a singularity?)')
    platform_per_com = np.linalg.inv(com_per_platform)
    velocity = (platform_per_com @ com_velocity[..., None])[..., 0]
    alpha_rate, alpha_bias = joint_rates(legs, velocity, np.zeros_like(velocity))
    bias = com_acceleration_bias(legs, alpha_rate, alpha_bias, masses)
    accel = (platform_per_com @ (com_accel - bias)[..., None])[..., 0]
    _, alpha_accel = joint_rates(legs, velocity, accel)
    return LinkMotion(position, velocity, accel, alpha, alpha_rate, alpha_accel), legs


def _distance_to_segment(points, first, last):
    direction = last - first
    length_sq = float(direction @ direction)
    offsets = points - first
    along = np.clip(offsets @ direction / length_sq, 0.0, 1.0) if length_sq > 0.0 else \
        np.zeros(len(points))
    return float(np.linalg.norm(offsets - along[:, None] * direction, axis=1).max())
