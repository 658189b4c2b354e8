"""
The topic contract of the node suite: topic names, status names, messages and keys (no ROS).

Cell controllers, the nodes, the metrics and the tests rely on these: add, rename none.
Topic names are relative, so they land in the namespace a node runs in (default /delta).
Statuses are diagnostic_msgs/DiagnosticArray of one DiagnosticStatus whose ``name`` is a
:class:`Source`, ``message`` an :class:`Event` and ``values`` key/value strings, written
and read by the functions at the end.
"""

from array import array
import hashlib

import numpy as np

NAMESPACE = '/delta'
BASE_FRAME = 'delta_base'

GOAL = 'goal'                            # geometry_msgs/PointStamped, in -> planner
PAYLOAD_MASS = 'payload_mass'            # std_msgs/Float64, in -> planner and sim (latched)
JOINT_TRAJECTORY = 'joint_trajectory'    # trajectory_msgs/JointTrajectory, planner -> sim
PLANNER_STATUS = 'planner/status'        # diagnostic_msgs/DiagnosticArray
JOINT_STATES = 'joint_states'            # sensor_msgs/JointState, sim -> all
BASE_WRENCH = 'base_wrench'              # geometry_msgs/WrenchStamped, sim -> monitor
SIM_STATUS = 'sim/status'                # diagnostic_msgs/DiagnosticArray
MONITOR_METRICS = 'monitor/metrics'      # diagnostic_msgs/DiagnosticArray, one per move
MONITOR_STATUS = 'monitor/status'        # diagnostic_msgs/DiagnosticArray, latched: recording?
CLOCK = '/clock'                         # rosgraph_msgs/Clock, when the sim is not real time
ROBOT_DESCRIPTION = 'robot_description'  # std_msgs/String, latched: the URDF the sim builds
MARKERS = 'markers'                      # visualization_msgs/MarkerArray, sim -> viewers, 30 Hz
SHAKING_WRENCH = 'monitor/shaking_wrench'  # geometry_msgs/WrenchStamped: tared, about O
CYCLE = 'cycle'                          # sensor_msgs/MultiDOFJointState, in -> planner
OBJECT_SCHEDULE = 'object_schedule'      # trajectory_msgs/JointTrajectory, planner -> sim

# A cycle request names its entries (joint_names) in this order: the pick and the place
# (translations, m) and the lift above both (translation (0, 0, lift)); the object's weight
# is the pick's wrench, force.z = -object_mass g.  The object schedule has one joint:
CYCLE_ENTRIES = ('pick', 'place', 'lift')
OBJECT_JOINT = 'object_mass'             # kg the gripper holds from each point's time on
# An object on a belt, in the schedule's points after the mass: where it is at the point's
# time (positions, m, base frame) and its velocity (velocities, m/s)
OBJECT_POSITION_JOINTS = ('object_x', 'object_y', 'object_z')


class Level:
    """diagnostic_msgs/DiagnosticStatus levels, as the statuses carry them."""

    OK = 0
    WARN = 1
    ERROR = 2


class Source:
    """The ``name`` of each node's statuses."""

    PLANNER = 'delta_balance/planner'
    SIM = 'delta_balance/sim'
    MONITOR = 'delta_balance/monitor'


class Event:
    """The ``message`` of a status: what happened."""

    PLANNED = 'planned'          # planner, OK: a goal became a trajectory
    QUEUED = 'queued'            # planner, OK: a cycle request was planned; its moves follow
    ABORTED = 'aborted'          # planner, ERROR: the moves of the queued cycles are dropped
    REFUSED = 'refused'          # planner, ERROR: 'refused: <reason>' (prefix)
    ACCEPTED = 'accepted'        # sim, OK: a trajectory will be executed
    REJECTED = 'rejected'        # sim, ERROR: a trajectory will not (``reason``)
    EXECUTING = 'executing'      # sim, OK: its first step ran
    DONE = 'done'                # sim, OK: its last point was reached
    CARRYING = 'carrying'        # sim, OK: from this step on it carries ``payload`` kg
    MISSED = 'missed'            # sim, WARN: the gripper closed too far from its belt's object
    MOVE = 'move'                # monitor metrics: the figures of one executed move
    RECORDING = 'recording'      # monitor status, OK
    NOT_RECORDING = 'not recording'  # monitor status, ERROR (``error``)


class Key:
    """Status keys that more than one party reads."""

    TRAJECTORY_ID = 'trajectory_id'
    # The planner's ``planned`` and the sim's statuses of a trajectory: its trajectory_digest
    TRAJECTORY_DIGEST = 'trajectory_digest'
    TRANSIENT = 'transient'      # a refusal that the same request may pass later
    PROFILE = 'profile'
    PAYLOAD = 'payload'
    DURATION = 'duration'
    REASON = 'reason'
    PREDICTED_PEAK_FORCE = 'predicted_peak_force'
    PREDICTED_PEAK_MOMENT = 'predicted_peak_moment'
    PEAK_FORCE = 'peak_force'
    PEAK_MOMENT = 'peak_moment'
    RMS_FORCE = 'rms_force'
    RMS_MOMENT = 'rms_moment'
    SAMPLES = 'samples'
    INTERRUPTED = 'interrupted'
    MAX_TRACKING_ERROR = 'max_tracking_error'
    SATURATED = 'saturated'
    LATE_STEPS = 'late_steps'
    MEASURING = 'measuring'    # monitor status: its streams and statuses are all heard
    # A cycle request and its moves (planner), the object it carries (sim); times are stamps, s
    CYCLE_ID = 'cycle_id'
    MOVE = 'move'
    MOVES = 'moves'
    START_TIME = 'start_time'
    ATTACH_TIME = 'attach_time'
    RELEASE_TIME = 'release_time'
    OBJECT_MASS = 'object_mass'
    BELT_VELOCITY = 'belt_velocity'  # m/s: the pick's belt, of a cycle request on a belt
    # The sim's, as the gripper closes on a belt's object: the tool from the object, m, m/s
    PICK_POSITION_ERROR = 'pick_position_error'
    PICK_VELOCITY_ERROR = 'pick_velocity_error'
    MISSED = 'missed'  # the monitor's, of a move whose gripper closed beside its object
    # s after a belt move's start, when its tool meets the object (planner)
    PICK_TIME = 'pick_time'
    RIGID_BUDGET = 'rigid_budget'  # N: the budget on a rigid base that keeps the frame's force
    FRAME_FORCE = 'frame_force'    # N: peak force on the compliant frame (prefixed predicted_)
    # The frame's figures of a move, worst over modes (m, s), and each mode's residual (m):
    FRAME_RESIDUAL_AMPLITUDE = 'frame_residual_amplitude'
    FRAME_WORST_RESIDUAL_AMPLITUDE = 'frame_worst_residual_amplitude'  # over f (1 -+ u) too
    FRAME_SETTLING_TIME = 'frame_settling_time'
    FRAME_MODE_RESIDUALS = 'frame_mode_residual_amplitudes'
    FRAME_RESIDUAL_AT_PICK = 'frame_residual_at_pick'  # worst mode's, at a belt's pick_time
    PREDICTED = 'predicted_'     # prefix of a planner's prediction of a figure
    BASELINE = 'baseline_'       # prefix of the baseline profile's prediction


TRUE, FALSE = 'true', 'false'  # how a boolean value is written


def status_text(value):
    """
    Write a KeyValue value the way every status of the suite does.

    Floats with repr precision (they read back exactly), vectors as "x,y,z", booleans as
    true/false, anything else as ``str`` gives it.
    """
    if isinstance(value, (bool, np.bool_)):
        return TRUE if value else FALSE
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (list, tuple, np.ndarray)):
        return ','.join(status_text(float(item)) for item in value)
    return str(value)


def status_vector(text):
    """Read back a vector that :func:`status_text` wrote as "x,y,z": a float array."""
    return np.array([float(part) for part in text.split(',')])


def status_values(status):
    """Return the key/values of a DiagnosticStatus, rclpy's or a bag's, as a dict of texts."""
    return {pair.key: pair.value for pair in status.values}


def status_dict(status):
    """Return a DiagnosticStatus as a dict: its key/values, ``message`` and ``level``."""
    return dict(status_values(status), message=status.message, level=status.level)


def trajectory_digest(trajectory):
    """
    Name a JointTrajectory by what it commands: a digest of its stamp, joints, times, positions.

    The planner's ``planned`` status of a trajectory and the sim's ``accepted``, ``executing``
    and ``done`` of it carry it, so that a move is matched to its plan whichever of their
    statuses comes first.  It takes an rclpy message or anything with its fields.
    """
    stamp = trajectory.header.stamp
    times, positions = array('q'), array('d')
    for point in trajectory.points:
        times.extend((point.time_from_start.sec, point.time_from_start.nanosec))
        positions.extend(point.positions)
    digest = hashlib.blake2b(repr((stamp.sec, stamp.nanosec, list(trajectory.joint_names)))
                             .encode(), digest_size=8)
    digest.update(times.tobytes())
    digest.update(positions.tobytes())
    return digest.hexdigest()


def stamp_seconds(stamp):
    """Seconds of a builtin_interfaces/Time, from rclpy or from rosbags alike."""
    return stamp.sec + stamp.nanosec * 1e-9
