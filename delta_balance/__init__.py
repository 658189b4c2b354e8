"""
delta_balance: shaking-force balancing of Delta robots by centre-of-mass motion planning.

The library (no ROS import) models the robot (:mod:`delta_balance.model`), plans its moves
(:mod:`delta_balance.planning`), simulates them (:mod:`delta_balance.sim`) and measures
them (:mod:`delta_balance.analysis`); the ROS 2 nodes in :mod:`delta_balance.nodes` are
thin wrappers around it.
"""

from delta_balance.errors import DeltaBalanceError
from delta_balance.model.description import load_robot, Robot, RobotDescriptionError
from delta_balance.planning.move import plan_move
from delta_balance.planning.planner import Plan, PROFILES
from delta_balance.planning.sampling import PlanningError

__all__ = ['DeltaBalanceError', 'load_robot', 'plan_move', 'Plan', 'PlanningError',
           'PROFILES', 'Robot', 'RobotDescriptionError', 'simulate']


def __getattr__(name):
    """Import the simulator only when asked for: PyBullet is heavy and prints on import."""
    if name == 'simulate':
        from delta_balance.sim import simulate
        return simulate
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
