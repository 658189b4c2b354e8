"""
Joint trajectories, checked against the robot and sampled like joint_trajectory_controller.

A trajectory is a list of points (time from start, joint positions and optionally
velocities and accelerations), as in trajectory_msgs/JointTrajectory, but without ROS:
the simulator and the ROS sim node both use it.  Between points it is a piecewise Hermite
polynomial: linear with positions only, cubic with velocities, quintic with accelerations.
"""

from dataclasses import dataclass

from delta_balance.errors import DeltaBalanceError
import numpy as np


_SINGULAR = {'positions': 'position', 'velocities': 'velocity',
             'accelerations': 'acceleration', 'current_positions': 'current position'}


class TrajectoryError(DeltaBalanceError):
    """A trajectory that cannot be executed; the message names the point, joint and value."""


@dataclass(frozen=True)
class SampledTrajectory:
    """
    A checked trajectory in the robot's joint order, ready to sample at any time.

    ``knots`` are the segment start times (s); ``coefficients`` (segments, 6, joints) are
    each segment's polynomial in s = (t - knot) / length, lowest degree first.
    """

    knots: np.ndarray
    lengths: np.ndarray
    coefficients: np.ndarray
    final_positions: np.ndarray

    @property
    def duration(self):
        """Time from start of the last point, s."""
        return float(self.knots[-1] + self.lengths[-1]) if len(self.lengths) else 0.0

    def sample(self, t):
        """
        Positions and velocities at time(s) ``t``: (3,) each, or (N, 3) for N times.

        Before the first point (when it is later than t = 0) the trajectory runs from the
        positions the robot had; after the last point it holds that point at rest.
        """
        t = np.asarray(t, dtype=float)
        times = np.atleast_1d(t)
        joints = len(self.final_positions)
        positions = np.tile(self.final_positions, (len(times), 1))
        velocities = np.zeros((len(times), joints))
        inside = times <= self.duration
        if len(self.lengths) and inside.any():
            segment = np.clip(np.searchsorted(self.knots, times[inside], side='right') - 1,
                              0, len(self.knots) - 1)
            length = self.lengths[segment][:, None]
            s = np.clip((times[inside] - self.knots[segment]) / length[:, 0], 0.0, 1.0)
            powers = s[:, None] ** np.arange(6)
            rates = np.arange(6) * np.concatenate([np.zeros((len(s), 1)), powers[:, :5]], axis=1)
            coefficients = self.coefficients[segment]
            positions[inside] = np.einsum('nk,nkj->nj', powers, coefficients)
            velocities[inside] = np.einsum('nk,nkj->nj', rates, coefficients) / length
        if t.ndim == 0:
            return positions[0], velocities[0]
        return positions, velocities


def make_trajectory(robot, joint_names, times, positions, velocities=None, accelerations=None,
                    current_positions=None, start_tolerance=0.05):
    """
    Check a trajectory against ``robot`` and return it in ``robot.joint_names`` order.

    Refuses, with a :class:`TrajectoryError` naming the reason: no points; unknown, missing
    or repeated joint names; arrays whose sizes do not match; a non-finite number; a
    negative or not strictly increasing time; a position outside the joint limits or a
    velocity beyond ``velocity_max``; and, when ``current_positions`` are given (robot
    order), a first point more than ``start_tolerance`` rad away from them (a jump).
    """
    order = _joint_order(robot, joint_names)
    times = _array('time_from_start', times, None)
    if times.ndim != 1 or len(times) == 0:
        raise TrajectoryError('the trajectory has no points' if times.size == 0 else
                              f'time_from_start must be a list of times, got shape '
                              f'{times.shape}')
    columns = {'positions': positions, 'velocities': velocities,
               'accelerations': accelerations}
    if accelerations is not None and velocities is None:
        raise TrajectoryError('accelerations are given without velocities')
    given = {name: _array(name, values, len(order))[:, order]
             for name, values in columns.items() if values is not None}
    for name, values in given.items():
        if len(values) != len(times):
            raise TrajectoryError(f'{len(values)} {name} rows for {len(times)} points')
    _check_finite(robot, times, given)
    _check_times(times)
    _check_limits(robot, times, given)
    if current_positions is not None:
        current_positions = _array('current_positions', [current_positions],
                                   len(robot.joint_names))[0]
        _check_finite(robot, np.zeros(1), {'current_positions': current_positions[None]})
        _check_start(robot, given['positions'][0], current_positions, start_tolerance)
    return _interpolate(times, given, current_positions)


def _joint_order(robot, joint_names):
    """Column index in the message of each of the robot's joints."""
    names = list(joint_names) if not isinstance(joint_names, str) else [joint_names]
    for index, name in enumerate(names):
        if name not in robot.joint_names:
            raise TrajectoryError(f'unknown joint {name!r}; {robot.name} has '
                                  f'{", ".join(robot.joint_names)}')
        if name in names[:index]:
            raise TrajectoryError(f'joint {name!r} is named twice')
    missing = [name for name in robot.joint_names if name not in names]
    if missing:
        raise TrajectoryError(f'joint {missing[0]!r} is missing')
    return [names.index(name) for name in robot.joint_names]


def _array(name, values, columns):
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(f'{name} must be numbers, got {values!r}') from None
    if columns is not None and (array.ndim != 2 or array.shape[1] != columns):
        raise TrajectoryError(f'{name} must have {columns} values per point, got shape '
                              f'{array.shape}')
    return array


def _check_finite(robot, times, given):
    bad = ~np.isfinite(times)
    if bad.any():
        point = int(np.argmax(bad))
        raise TrajectoryError(f'point {point} time_from_start is {times[point]}')
    for name, values in given.items():
        bad = ~np.isfinite(values)
        if bad.any():
            point, joint = np.argwhere(bad)[0]
            raise TrajectoryError(f'point {point} {robot.joint_names[joint]} '
                                  f'{_SINGULAR[name]} is {values[point, joint]}')


def _check_times(times):
    if times[0] < 0.0:
        raise TrajectoryError(f'point 0 time_from_start {times[0]} s is negative')
    steps = np.diff(times)
    if np.any(steps <= 0.0):
        point = int(np.argmax(steps <= 0.0)) + 1
        raise TrajectoryError(f'point {point} time_from_start {times[point]} s is not after '
                              f'point {point - 1} ({times[point - 1]} s)')


def _check_limits(robot, times, given):
    checks = [('positions', given['positions'] < robot.position_min, 'below',
               'joints.position_min', robot.position_min, 'rad'),
              ('positions', given['positions'] > robot.position_max, 'above',
               'joints.position_max', robot.position_max, 'rad')]
    if 'velocities' in given:
        checks.append(('velocities', np.abs(given['velocities']) > robot.velocity_max,
                       'beyond', 'joints.velocity_max', robot.velocity_max, 'rad/s'))
    for name, broken, relation, limit, bound, unit in checks:
        if broken.any():
            point, joint = np.argwhere(broken)[0]
            raise TrajectoryError(
                f'point {point} (t = {times[point]} s): {robot.joint_names[joint]} '
                f'{_SINGULAR[name]} {given[name][point, joint]:.6g} {unit} is {relation} '
                f'{limit} = {bound:g} {unit}')


def _check_start(robot, first, current, tolerance):
    gap = np.abs(first - current)
    if np.any(gap > tolerance):
        joint = int(np.argmax(gap))
        raise TrajectoryError(
            f'the first point puts {robot.joint_names[joint]} at {first[joint]:.6g} rad, '
            f'{gap[joint]:.4g} rad from its current {current[joint]:.6g} rad '
            f'(a jump; the start tolerance is {tolerance:g} rad)')


def _interpolate(times, given, current_positions):
    """Hermite coefficients of every segment, from the robot at rest at t = 0 if needed."""
    columns = [given[name] for name in ('positions', 'velocities', 'accelerations')
               if name in given]
    if times[0] > 0.0:
        start = current_positions if current_positions is not None else columns[0][0]
        times = np.concatenate([[0.0], times])
        columns = [np.vstack([start if index == 0 else np.zeros_like(start), values])
                   for index, values in enumerate(columns)]
    lengths = np.diff(times)
    return SampledTrajectory(knots=times[:-1], lengths=lengths,
                             coefficients=_hermite(columns, lengths),
                             final_positions=columns[0][-1])


def _hermite(columns, lengths):
    """
    (segments, 6, joints) coefficients in s of the lowest-degree Hermite polynomials.

    Derivatives are scaled to s: V = h v, A = h^2 a with h the segment's length.
    """
    positions = columns[0]
    delta = positions[1:] - positions[:-1]
    coefficients = np.zeros((len(lengths), 6, positions.shape[1]))
    coefficients[:, 0] = positions[:-1]
    h = lengths[:, None]
    if len(columns) == 1:
        coefficients[:, 1] = delta
        return coefficients
    v0, v1 = h * columns[1][:-1], h * columns[1][1:]
    if len(columns) == 2:
        coefficients[:, 1] = v0
        coefficients[:, 2] = 3.0 * delta - 2.0 * v0 - v1
        coefficients[:, 3] = -2.0 * delta + v0 + v1
        return coefficients
    a0, a1 = h * h * columns[2][:-1], h * h * columns[2][1:]
    coefficients[:, 1] = v0
    coefficients[:, 2] = a0 / 2.0
    coefficients[:, 3] = 10.0 * delta - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1
    coefficients[:, 4] = -15.0 * delta + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1
    coefficients[:, 5] = 6.0 * delta - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1
    return coefficients
