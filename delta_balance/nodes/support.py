"""
What every node of the suite shares: QoS profiles, status messages, on-demand reads, main().

The topic names and the status vocabulary are :mod:`delta_balance.protocol`'s.
"""

import argparse
import signal
import sys
import threading
import time

from builtin_interfaces.msg import Duration, Time
from delta_balance.protocol import NAMESPACE, status_text
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import CallbackGroup
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
# What a recorder that matched late must still get (the planner's trajectories, object
# schedules and statuses): kept by the writer for a transient-local reader; a volatile
# reader (the sim's, a default subscriber) matches it and gets only what comes after.
HISTORY = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
SENSOR_DATA = qos_profile_sensor_data
# A reader that needs only the latest sample of a stream: one kept, so one is taken.
LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# The 1 kHz streams: reliable, as ros2_control's broadcasters publish them, so that a default
# subscriber and a best-effort (sensor data) one both match; 0.1 s of history to resend from.
STREAM = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
NANOSECONDS = 1_000_000_000
SHUTDOWN_POLL = 0.1  # s: the longest an executor waits before it looks for a shutdown


class ReadOnDemand(CallbackGroup):
    """
    Keep subscriptions out of a wait-set executor: :func:`take_all` reads them when needed.

    A node that can take a 1 kHz stream in batches saves the executor's wake-up per message
    (see doc/interfaces.md, "The node suite").  rclpy's EventsExecutor does not ask the
    group: it runs every callback.  A node on it reads on demand from :func:`unspun_node`.
    """

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return False

    def ending_execution(self, entity):
        pass


def unspun_node(node, suffix):
    """
    Return a node beside ``node`` (its context and namespace) that no executor spins.

    Its subscriptions are read by :func:`take_all` only, under any executor.  It has no
    parameter services; remaps given on the command line apply to it as to ``node``.
    """
    import rclpy

    return rclpy.create_node(f'{node.get_name()}_{suffix}', namespace=node.get_namespace(),
                             context=node.context, start_parameter_services=False)


def take_all(subscription):
    """Yield (message, message info) for every message waiting in ``subscription``."""
    while (taken := subscription.handle.take_message(subscription.msg_type,
                                                     subscription.raw)) is not None:
        yield taken


def status_array(stamp, name, level, message, values):
    """
    Build a DiagnosticArray of one status; ``values`` maps keys to :func:`status_text`.

    A value of None (a figure that has none) leaves its key out.
    """
    status = DiagnosticStatus(level=level, name=name, message=message,
                              values=[KeyValue(key=key, value=status_text(value))
                                      for key, value in values.items() if value is not None])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array


def time_message(nanoseconds):
    """builtin_interfaces/Time of a time in ns."""
    return Time(sec=nanoseconds // NANOSECONDS, nanosec=nanoseconds % NANOSECONDS)


def duration_message(nanoseconds):
    """builtin_interfaces/Duration of a non-negative duration in ns."""
    return Duration(sec=nanoseconds // NANOSECONDS, nanosec=nanoseconds % NANOSECONDS)


def stamp_nanoseconds(stamp):
    """Nanoseconds of a builtin_interfaces Time or Duration."""
    return stamp.sec * NANOSECONDS + stamp.nanosec


def with_default_namespace(argv):
    """Command-line arguments that put a node in /delta unless they remap ``__ns``."""
    if any(argument.startswith('__ns:=') for argument in argv):
        return list(argv)
    return [*argv, '--ros-args', '-r', f'__ns:={NAMESPACE}']


def run_node(node_class, description, argv=None):
    """
    Run a node as its ``main``: ``--help`` without DDS, then spin until SIGINT or SIGTERM.

    A node class with ``EVENTS_EXECUTOR = True`` spins on rclpy's EventsExecutor, which
    dispatches from C++ and answers a message sooner than the wait-set executor; it must
    not use guard conditions nor ReadOnDemand.  The others spin on SingleThreadedExecutor.

    A start-up parameter that the node refuses ends it with a one-line error and status 2,
    as a wrong command-line argument does.

    SIGINT and SIGTERM set a flag that the loop reads between callbacks (Python handlers,
    not rclpy's): each wait is bounded by SHUTDOWN_POLL, so the handler runs and the loop
    ends within it.  The node is then destroyed with its context still up, so that it can
    still answer (the planner refuses the request that the stop interrupted), and the
    context is shut down last.  rclpy 7.1's handlers shut the context down from C, before a
    node could publish, and now and then failed to wake an executor entering its wait.
    """
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(
        prog=node_class.EXECUTABLE, description=description,
        epilog=f'ROS arguments follow --ros-args, e.g. --ros-args --params-file '
               f'config/{node_class.EXECUTABLE}.yaml -r __ns:={NAMESPACE}')
    parser.parse_args(remove_ros_args(argv)[1:])
    # A flag, not Python's KeyboardInterrupt, which would stop a callback anywhere (in the
    # middle of a bag record too).
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    rclpy.init(args=with_default_namespace(argv),
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = node_class()
        executor = (EventsExecutor if getattr(node_class, 'EVENTS_EXECUTOR', False)
                    else SingleThreadedExecutor)()
        executor.add_node(node)
        while executor.context.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=SHUTDOWN_POLL)
        # what was in flight when the stop came, for a node that keeps it (the recorder)
        drained = getattr(node, 'drain_deadline', time.monotonic)()
        while executor.context.ok() and time.monotonic() < drained:
            executor.spin_once(timeout_sec=SHUTDOWN_POLL / 10.0)
    except ExternalShutdownException:
        pass
    except ParameterException as error:  # a bad start-up parameter: one line, status 2
        parser.exit(2, f'{parser.prog}: error: {error}\n')
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
