"""
The paper's example move and the side-by-side comparison of two profiles on it.

Geng, Arakelian & Chablat (2020) move the platform of their example robot from
(0, 0, -1) m to (0.3, 0.2, -0.9) m in 0.1264 s, empty and with a 4 kg payload.
"""

from dataclasses import dataclass

from delta_balance.model.frame_response import frame_figures
from delta_balance.planning.move import plan_move
import numpy as np


@dataclass(frozen=True)
class PlatformMove:
    """A rest-to-rest platform move: positions in m, duration in s."""

    start: tuple
    goal: tuple
    duration: float


PAPER_MOVE = PlatformMove(start=(0.0, 0.0, -1.0), goal=(0.3, 0.2, -0.9), duration=0.1264)
PAPER_PAYLOADS = (0.0, 4.0)
BALANCED, BASELINE = 'com_bangbang', 'platform_quintic'
SHAPED = 'com_shaped'  # the CoM law that leaves the robot's frame still


def reduction(balanced, baseline):
    """Return the relative reduction of a peak, 1 - balanced / baseline."""
    return 1.0 - balanced / baseline


def compare_profiles(robot, move=PAPER_MOVE, payload=0.0, profiles=(BALANCED, BASELINE),
                     rate=1000.0):
    """Plan ``move`` with each profile; returns the plans and the predicted reductions."""
    balanced, baseline = (plan_move(robot, move.start, move.goal, move.duration,
                                    payload=payload, profile=profile, rate=rate)
                          for profile in profiles)
    return {
        'plans': (balanced, baseline),
        'payload': payload,
        'lower_bound_force': balanced.force_lower_bound,
        'force_reduction': reduction(balanced.peak_shaking_force, baseline.peak_shaking_force),
        'moment_reduction': reduction(balanced.peak_shaking_moment,
                                      baseline.peak_shaking_moment),
    }


def summary(plan, robot=None):
    """Return the scalar figures of a plan, JSON-ready; with the frame's if ``robot`` has one."""
    figures = {
        'profile': plan.profile,
        'payload': plan.payload,
        'duration': plan.duration,
        'moving_mass': plan.moving_mass,
        'peak_com_acceleration': plan.peak_com_acceleration,
        'peak_shaking_force': plan.peak_shaking_force,
        'peak_shaking_moment': plan.peak_shaking_moment,
        'lower_bound_force': plan.force_lower_bound,
        'max_platform_path_deviation': plan.max_platform_path_deviation,
        'peak_joint_torque': np.round(plan.peak_joint_torque, 6).tolist(),
    }
    if robot is not None and robot.frame is not None:
        figures.update(frame_figures(robot.frame, plan.t, plan.shaking_force))
    return figures
