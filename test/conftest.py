"""
Shared test set-up: keep every ROS 2 process of a test run on this host and apart.

The ROS variables are set at import time, before any test module imports
rclpy, because rclpy and the DDS layer read them when a context starts.  Each
test process (each pytest-xdist worker too) gets its own ROS_DOMAIN_ID, so
nodes started by concurrent workers never discover each other.
"""

import os

import pytest

_DOMAIN_IDS = 101  # ids 1..101: 0 is the unconfigured default, >101 meets ephemeral ports
_BASE_VAR = 'DELTA_BALANCE_TEST_DOMAIN_BASE'


def _domain_id():
    """
    Pick this process's domain id: a per-run base plus the xdist worker index.

    The controller process (or a plain run) takes the base from the caller's
    ROS_DOMAIN_ID (the Makefile and .ci/run set one; so can two runs started side by
    side), else from its pid, and exports it, so the workers it starts share the base
    and differ only by their index: distinct ids for up to 100 workers.
    """
    worker = os.environ.get('PYTEST_XDIST_WORKER')  # 'gw0', 'gw1', ... or unset
    if worker is None:
        given = os.environ.get('ROS_DOMAIN_ID', '')
        os.environ[_BASE_VAR] = str((int(given) - 1) if given.isdigit() and int(given) > 0
                                    else os.getpid() % _DOMAIN_IDS)
        index = 0
    else:
        index = int(worker[2:]) + 1
    base = int(os.environ.get(_BASE_VAR, os.getppid() % _DOMAIN_IDS))
    return 1 + (base + index) % _DOMAIN_IDS


ROS_VARS = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(_domain_id())}
os.environ.update(ROS_VARS)


@pytest.fixture
def ros_env():
    """Environment for subprocesses that may start rclpy (a fresh copy per test)."""
    return {**os.environ, **ROS_VARS}


@pytest.fixture
def rclpy_context():
    """
    Yield a private, initialised rclpy context and shut it down afterwards.

    A private context keeps one test's nodes and shutdown away from the
    others (the global default context can only be initialised once at a
    time).  rclpy is imported here, not at module level, so tests of the pure
    Python library never load rclpy or DDS.  Its nodes land in /delta, the suite's
    namespace, by a global remap as on a command line: no constructor names it.
    """
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, args=['--ros-args', '-r', '__ns:=/delta'])
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture(scope='session')
def robot():
    """Load the built-in paper robot."""
    from delta_balance import load_robot
    return load_robot()


@pytest.fixture(scope='session')
def com_arch_cycle(robot):
    """Plan the standard cycle by com_arch once for every module that checks it."""
    from delta_balance.planning.pick_place import (BUDGET, LIFT, OBJECT_MASS, plan_cycle,
                                                   standard_cycle)
    return plan_cycle(robot, *standard_cycle(robot), LIFT, OBJECT_MASS, BUDGET, 'com_arch')


@pytest.fixture(scope='session')
def paper_plan(robot):
    """Plan the paper's move, com_bangbang, empty."""
    from delta_balance import plan_move
    from delta_balance.planning.paper import PAPER_MOVE
    return plan_move(robot, PAPER_MOVE.start, PAPER_MOVE.goal, PAPER_MOVE.duration)


@pytest.fixture
def rig(rclpy_context, robot):
    """Make the test's node; destroy it after, so that no latched sample outlives the test."""
    from ros_helpers import Rig

    node = Rig(rclpy_context, robot)
    yield node
    for other in node.spinner.get_nodes():
        other.destroy_node()
    node.spinner.shutdown()


@pytest.fixture
def make_probe(rclpy_context):
    """Start a SimNode with these parameters (real_time false unless given) and a Probe."""
    probes = []

    from delta_balance.nodes.sim_node import SimNode
    from rclpy.parameter import Parameter
    from ros_helpers import Probe

    def make(**parameters):
        parameters.setdefault('real_time', False)
        sim = SimNode(context=rclpy_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
        probes.append(Probe(rclpy_context, sim))
        return probes[-1]

    yield make
    for probe in probes:
        probe.close()
