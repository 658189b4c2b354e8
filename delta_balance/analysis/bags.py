"""
Rosbag2 bags of the node suite, written and read with ``rosbags`` (no rclpy).

The monitor records the CDR bytes as DDS delivered them, stamped with their receive time, so
that ``ros2 bag play`` and any rosbag2 reader see the messages that were on the wire (of a
type that rclpy writes with bytes past its last field, those bytes are cut: rosbags refuses
them).  The same decoders turn those bytes into numbers live (the monitor) and offline
(``delta-balance analyze``): both feed :mod:`delta_balance.analysis.shaking` identical samples.
"""

from contextlib import suppress
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
import sqlite3
import struct

from delta_balance.analysis.records import JointSeries, Status, WrenchSeries
from delta_balance.errors import DeltaBalanceError
from delta_balance.protocol import SHAKING_WRENCH, stamp_seconds, status_values
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.errors import ReaderError, WriterError
from rosbags.typesys import get_typestore, Stores

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STORAGE_PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 9
MAX_RENAMES = 1000
DISK_ERRORS = (OSError, sqlite3.Error)  # sqlite3: 'database or disk is full' and the like
WRENCH_TYPE = 'geometry_msgs/msg/WrenchStamped'
JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
# Written by rclpy (Fast CDR) with bytes past the last field, more than the 3 of alignment
# that rosbags reads past: the trajectories and the object schedule.
TRIMMED_TYPES = frozenset({'trajectory_msgs/msg/JointTrajectory'})
CDR_HEADER = 4  # bytes of encapsulation before the message


class BagError(DeltaBalanceError):
    """A bag that cannot be written or read; the message says which and why."""


def default_bag_path(now=None):
    """``delta_bag_<date>_<time>`` in the working directory."""
    return Path.cwd() / f'delta_bag_{(now or datetime.now()):%Y%m%d_%H%M%S}'


class BagRecorder:
    """
    A rosbag2 bag being written, one connection per topic added on its first message.

    An existing ``path`` is never overwritten: the bag goes to ``<path>_1``, ``<path>_2``...
    and :attr:`path` says where (it differs from :attr:`requested_path` then).  Whatever the
    disk refuses (read-only, full, not a folder) is a :class:`BagError` naming the bag.
    The storage buffers up to a chunk (1 MiB for mcap) before it writes to the file.
    """

    def __init__(self, path, storage='mcap'):
        if storage not in STORAGE_PLUGINS:
            raise BagError(f'storage {storage!r} is not one of {", ".join(STORAGE_PLUGINS)}')
        self.requested_path = Path(path)
        self.storage = storage
        self._writer = None
        for candidate in _candidates(self.requested_path):
            try:
                writer = Writer(candidate, version=BAG_VERSION,
                                storage_plugin=STORAGE_PLUGINS[storage])
                writer.open()  # creates the folder, or fails if it exists: no race
            except WriterError:
                continue
            except DISK_ERRORS as error:
                raise BagError(f'cannot create the bag {candidate}: {_reason(error)}') from None
            self._writer, self.path = writer, candidate
            break
        if self._writer is None:
            raise BagError(f'{self.requested_path} and {MAX_RENAMES} numbered variants exist')
        self._connections = {}
        self.counts = {}

    def write(self, topic, msgtype, data, timestamp):
        """Append serialised ``data`` of ``topic`` (``pkg/msg/Type``) at ``timestamp`` ns."""
        if msgtype in TRIMMED_TYPES:
            data = cdr_trimmed(data, msgtype)
        try:
            connection = self._connections.get(topic)
            if connection is None:
                connection = self._writer.add_connection(topic, msgtype, typestore=TYPESTORE)
                self._connections[topic] = connection
                self.counts[topic] = 0
            self._writer.write(connection, int(timestamp), bytes(data))
        except DISK_ERRORS as error:
            raise BagError(f'cannot write to the bag {self.path}: {_reason(error)}') from None
        self.counts[topic] += 1

    @property
    def closed(self):
        return self._writer is None

    def close(self):
        """
        Write the index and metadata.yaml; the bag is readable from then on.

        If the disk refuses them, the file is closed all the same and a :class:`BagError`
        says that the bag has no index: rosbags cannot read it, though the chunks written
        before the failure are in its file.
        """
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.close()
            except DISK_ERRORS as error:
                with suppress(*DISK_ERRORS):  # the flush of what is still buffered fails too
                    writer.abort()
                raise BagError(f'cannot close the bag {self.path}, left without its index: '
                               f'{_reason(error)}') from None

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()


@dataclass(frozen=True)
class BagContents:
    """What the analysis needs from a bag: messages per topic and the decoded series."""

    path: Path
    counts: dict
    wrench: WrenchSeries
    joints: JointSeries
    statuses: list


def read_bag(path, joint_names):
    """
    Read the wrench, the joint states (in ``joint_names`` order) and every status.

    Topics are found by type, so a bag recorded in another namespace reads the same; the
    monitor's own shaking wrench is left out.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    try:
        with Reader(path) as reader:
            return _read(reader, path, joint_names)
    except (ReaderError, OSError) as error:  # rosbags: FileNotFoundError for no metadata
        raise BagError(f'{path} is not a readable rosbag2 bag: {error}') from None


def _read(reader, path, joint_names):
    counts = {connection.topic: connection.msgcount for connection in reader.connections}
    wrench_rows, joint_rows, statuses = [], [], []
    chosen = _connections_of(reader, (WRENCH_TYPE, JOINT_STATE_TYPE, DIAGNOSTICS_TYPE))
    # rosbags reads every connection when given none.
    for connection, timestamp, data in reader.messages(connections=chosen) if chosen else ():
        receive_time = receive_seconds(timestamp)
        if connection.msgtype == WRENCH_TYPE:
            wrench_rows.append((receive_time, *wrench_row(data)))
        elif connection.msgtype == JOINT_STATE_TYPE:
            joint_rows.append((receive_time, *joint_row(data, joint_names)))
        else:
            statuses += decode_statuses(data, receive_time)
    return BagContents(path=path, counts=counts, wrench=WrenchSeries.from_rows(wrench_rows),
                       joints=JointSeries.from_rows(joint_rows), statuses=statuses)


def _connections_of(reader, msgtypes):
    """Pick the connections of each type, refusing a type recorded on two topics."""
    chosen = []
    for msgtype in msgtypes:
        found = [c for c in reader.connections if c.msgtype == msgtype
                 and not c.topic.endswith('/' + SHAKING_WRENCH)]
        topics = sorted({c.topic for c in found})
        if len(topics) > 1 and msgtype != DIAGNOSTICS_TYPE:
            raise BagError(f'{msgtype} is on {len(topics)} topics ({", ".join(topics)}); '
                           'which one the robot published is ambiguous')
        chosen += found
    return chosen


def cdr_trimmed(data, msgtype):
    """
    Return the CDR bytes of ``data`` up to the end of its last field.

    rosbags and rclpy read them alike, field for field; rosbags refuses the bytes that rclpy
    leaves past the end.  Bytes that do not decode as ``msgtype`` are returned as they came.
    """
    msgdef = TYPESTORE.get_msgdef(msgtype)
    data = bytes(data)
    decode = msgdef.deserialize_cdr_le if data[1:2] == b'\x01' else msgdef.deserialize_cdr_be
    try:
        _, end = decode(data[CDR_HEADER:], 0, msgdef.cls, TYPESTORE)
    except (struct.error, UnicodeDecodeError, ValueError):
        return data
    return data[:CDR_HEADER + end]


def receive_seconds(timestamp):
    """Convert a receive timestamp (ns) to s, offline as the monitor does live."""
    return timestamp * 1e-9


def wrench_row(data):
    """Decode a serialised WrenchStamped into (stamp s, Fx, Fy, Fz, Mx, My, Mz)."""
    message = TYPESTORE.deserialize_cdr(bytes(data), WRENCH_TYPE)
    force, torque = message.wrench.force, message.wrench.torque
    return (stamp_seconds(message.header.stamp), force.x, force.y, force.z,
            torque.x, torque.y, torque.z)


def joint_row(data, joint_names):
    """Decode a serialised JointState into (stamp s, positions in ``joint_names`` order)."""
    message = TYPESTORE.deserialize_cdr(bytes(data), JOINT_STATE_TYPE)
    try:
        order = [message.name.index(name) for name in joint_names]
    except ValueError:
        raise BagError(f'joint state names {message.name} lack some of '
                       f'{list(joint_names)}') from None
    return (stamp_seconds(message.header.stamp), *(float(message.position[k]) for k in order))


def decode_statuses(data, receive_time):
    """Decode a serialised DiagnosticArray into :class:`metrics.Status` records."""
    message = TYPESTORE.deserialize_cdr(bytes(data), DIAGNOSTICS_TYPE)
    stamp = stamp_seconds(message.header.stamp)
    return [Status(receive_time=receive_time, stamp=stamp, name=status.name,
                   level=int(status.level), message=status.message,
                   values=status_values(status))
            for status in message.status]


def _reason(error):
    return getattr(error, 'strerror', None) or str(error)


def _candidates(path):
    yield path
    for number in range(1, MAX_RENAMES + 1):
        yield path.with_name(f'{path.name}_{number}')
