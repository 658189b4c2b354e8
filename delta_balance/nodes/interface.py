"""
The topic contract of the node suite and what every node's ``main`` shares.

Cell controllers and the tests rely on these names and types: add topics, rename none.
All names are relative, so they land in the namespace the node runs in (default /delta).
"""

import argparse
import sys

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.callback_groups import CallbackGroup
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)

NAMESPACE = '/delta'
BASE_FRAME = 'delta_base'

GOAL = 'goal'                          # geometry_msgs/PointStamped, in -> planner
PAYLOAD_MASS = 'payload_mass'          # std_msgs/Float64, in -> planner (latched)
JOINT_TRAJECTORY = 'joint_trajectory'  # trajectory_msgs/JointTrajectory, planner -> sim
PLANNER_STATUS = 'planner/status'      # diagnostic_msgs/DiagnosticArray
JOINT_STATES = 'joint_states'          # sensor_msgs/JointState, sim -> all
BASE_WRENCH = 'base_wrench'            # geometry_msgs/WrenchStamped, sim -> monitor
SIM_STATUS = 'sim/status'              # diagnostic_msgs/DiagnosticArray
MONITOR_METRICS = 'monitor/metrics'    # diagnostic_msgs/DiagnosticArray
MONITOR_STATUS = 'monitor/status'      # diagnostic_msgs/DiagnosticArray, latched: recording?
MARKERS = 'markers'                    # visualization_msgs/MarkerArray, sim -> viewers, 30 Hz
SHAKING_WRENCH = 'monitor/shaking_wrench'  # geometry_msgs/WrenchStamped, tared, about O
CLOCK = '/clock'                       # rosgraph_msgs/Clock, when the sim is not real time

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
SENSOR_DATA = qos_profile_sensor_data
NANOSECONDS = 1_000_000_000


class ReadOnDemand(CallbackGroup):
    """
    Keep subscriptions out of every executor: :func:`take_all` reads them when needed.

    A Python executor costs about 0.4 ms per wake-up here.  A node that needs only the
    latest joint state, or that can take a 1 kHz stream in batches, saves most of a core.
    """

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return False

    def ending_execution(self, entity):
        pass


def take_all(subscription):
    """Yield (message, message info) for every message waiting in ``subscription``."""
    while (taken := subscription.handle.take_message(subscription.msg_type,
                                                     subscription.raw)) is not None:
        yield taken


def stamp_of(nanoseconds):
    """builtin_interfaces/Time of a time in ns (before 1970 too: sec < 0, nanosec >= 0)."""
    return Time(sec=nanoseconds // NANOSECONDS, nanosec=nanoseconds % NANOSECONDS)


def status_text(value):
    """
    Write a KeyValue value the way every status of the suite does.

    Floats with repr precision (they read back exactly), vectors as "x,y,z", booleans as
    true/false, anything else as ``str`` gives it.
    """
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (list, tuple, np.ndarray)):
        return ','.join(status_text(float(item)) for item in value)
    return str(value)


def status_array(stamp, name, level, message, values):
    """Build a DiagnosticArray of one status; ``values`` maps keys to :func:`status_text`."""
    status = DiagnosticStatus(level=level, name=name, message=message,
                              values=[KeyValue(key=key, value=status_text(value))
                                      for key, value in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array


def run_node(node_class, description, argv=None):
    """
    Run a node as its ``main``: ``--help`` without DDS, then spin until SIGINT or SIGTERM.

    A start-up parameter that the node refuses ends it with a one-line error and status 2,
    as a wrong command-line argument does.

    Follows ros2/demos: spin, catch KeyboardInterrupt / ExternalShutdownException, destroy
    the node, try_shutdown.  SIGTERM takes the same clean path as SIGINT through the
    handlers that ``rclpy.init`` installs (Jazzy: both signals); a Python-level handler
    would not run while the executor waits in C, so an idle node would never stop.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(
        prog=node_class.EXECUTABLE, description=description,
        epilog=f'ROS arguments follow --ros-args, e.g. --ros-args --params-file '
               f'config/{node_class.EXECUTABLE}.yaml -r __ns:={NAMESPACE}')
    parser.parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterException as error:  # a bad start-up parameter: one line, status 2
        parser.exit(2, f'{parser.prog}: error: {error}\n')
    except RuntimeError:
        # rclpy 7.1 shuts the context down from its signal handler while the executor may
        # be building a wait set on it: that RCLError is the signal too, not a failure.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
