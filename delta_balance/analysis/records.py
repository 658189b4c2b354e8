"""
Records of what the monitor received and of the moves it cut from it (no ROS).

The same records are filled live by ``monitor_node`` and offline from a bag, so that the
metrics computed from either agree.
"""

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class Status:
    """One DiagnosticStatus as received: times in s, ``values`` its key/value strings."""

    receive_time: float
    stamp: float
    name: str
    level: int
    message: str
    values: dict


@dataclass(frozen=True)
class WrenchSeries:
    """Base wrench samples: receive time and header stamp (s), force (N) and moment (N m)."""

    receive_time: np.ndarray
    stamp: np.ndarray
    force: np.ndarray
    moment: np.ndarray

    WIDTH = 8

    @classmethod
    def from_rows(cls, rows):
        """Read rows of (receive time, stamp, Fx, Fy, Fz, Mx, My, Mz)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, cls.WIDTH)
        return cls(rows[:, 0], rows[:, 1], rows[:, 2:5], rows[:, 5:8])


@dataclass(frozen=True)
class JointSeries:
    """Joint state samples: receive time and header stamp (s), positions in robot order."""

    receive_time: np.ndarray
    stamp: np.ndarray
    positions: np.ndarray

    WIDTH = 5

    @classmethod
    def from_rows(cls, rows):
        """Read rows of (receive time, stamp, q1, q2, q3)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, cls.WIDTH)
        return cls(rows[:, 0], rows[:, 1], rows[:, 2:5])


@dataclass(frozen=True)
class ExecutedMove:
    """
    One executed trajectory: stamps of its start and end, and what the planner said.

    Samples received before ``epoch`` belong to an earlier run of the simulator; the tare
    window starts after ``rest_start``, the end of the previous move or the object's last
    change: the sample stamped then is of the step that took the change, not of rest.  A
    move that picks an object off a belt has the sim's ``pick_position_error`` (m) and
    ``pick_velocity_error`` (m/s) as the gripper closed, and whether it ``missed`` it;
    its planned status the ``pick_time`` at which the tool meets the object.
    """

    trajectory_id: str
    start: float
    end: float
    rest_start: float = -math.inf
    epoch: float = -math.inf
    profile: str = 'unknown'
    payload: float = 0.0
    predicted_peak_force: float = math.nan
    predicted_peak_moment: float = math.nan
    interrupted: bool = False
    pick_position_error: float = math.nan
    pick_velocity_error: float = math.nan
    missed: bool = False
    pick_time: float = math.nan  # s from the start, when the plan meets the belt's object

    def rest_before(self, stamps, window):
        """Return which ``stamps`` (N,) are of the tare's rest: ``window`` s before the start."""
        stamps = np.asarray(stamps)
        return (stamps > self.rest_start) & (stamps >= self.start - window) & (stamps < self.start)


def finite_or_none(value):
    """Return a float that is NaN or infinite as None (JSON and statuses have no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
