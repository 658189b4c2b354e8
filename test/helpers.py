"""Shared test helpers without ROS: a force plate's reading of a known move."""

from delta_balance.analysis.records import JointSeries, WrenchSeries
from delta_balance.model.description import GRAVITY, load_robot
from delta_balance.model.mass_model import PointMasses
import numpy as np

OFFSET_FORCE = np.array([1.5, -2.0, 30.0])  # what a model misses: a mount, a cable...
OFFSET_MOMENT = np.array([4.0, 3.0, -0.5])
START = 5.0  # s, stamp of the move's first sample
REST_SAMPLES = 150


def force_plate(plan, shaking=True):
    """
    Read a force plate over rest + move: weight, its moment, offsets, shaking.

    The static moment is built from the planner's own CoM (M S x g), not from the
    metrics' model, so that the test checks the model against an independent formula.
    """
    masses = PointMasses.of(load_robot(), plan.payload)
    period = plan.t[1]
    rest_t = START - period * np.arange(REST_SAMPLES, 0, -1)
    stamps = np.concatenate([rest_t, START + plan.t])
    com = np.vstack([np.repeat(plan.com_positions[:1], REST_SAMPLES, axis=0),
                     plan.com_positions])
    positions = np.vstack([np.repeat(plan.joint_positions[:1], REST_SAMPLES, axis=0),
                           plan.joint_positions])
    moving = np.zeros((REST_SAMPLES + len(plan.t), 3))
    force = masses.weight * GRAVITY + OFFSET_FORCE + moving
    moment = np.cross(masses.total * com, GRAVITY) + OFFSET_MOMENT + moving
    if shaking:
        force[REST_SAMPLES:] += plan.shaking_force
        moment[REST_SAMPLES:] += plan.shaking_moment
    receive = stamps + 1000.0
    return (WrenchSeries(receive, stamps, force, moment),
            JointSeries(receive, stamps, positions))
