"""Vectorised CDR encoders for the node's high-rate messages.

Why: building rclpy message objects costs tens of microseconds per message and per
trajectory point, far too slow for 51.2 kHz blocks and ~10^4 events per second.  Every
message type here has a fixed layout once its strings are fixed, so each encoder computes a
byte template once (:mod:`.cdr`, with the CDR alignment rules of XCDR1 little endian, as
rmw_fastrtps writes them) and fills the numeric fields of many messages at once through a
numpy structured view.  The bytes are published as-is (``Publisher.publish(bytes)``) and handed
unchanged to the recording sinks.  test/ros/test_sim_messages.py checks every encoder
against ``rclpy.serialization.serialize_message``.
"""

from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

import numpy as np

from .cdr import ENCAPSULATION, FixedEncoder, Layout, NS, split_stamp, to_ns  # noqa: F401
from .parameter_event import encode_parameter_event  # noqa: F401 - re-exported

NUMBER_FORMAT = b'%+.16e'               # fixed width 23, round-trips a float64
NUMBER_WIDTH = 23


# -- rosgraph_msgs/Clock -----------------------------------------------------------------
class ClockEncoder(FixedEncoder):
    def __init__(self) -> None:
        layout = Layout()
        layout.stamp()
        super().__init__(layout)

    def encode(self, stamp_ns: np.ndarray) -> List[bytes]:
        return self.split(self.stamped(stamp_ns))


# -- sensor_msgs/JointState --------------------------------------------------------------
class JointStateEncoder(FixedEncoder):
    """One joint: position, velocity, effort."""

    def __init__(self, frame_id: str, joint: str) -> None:
        layout = Layout()
        layout.header(frame_id)
        layout.strings([joint])
        layout.seq_f64([0.0], 'position')
        layout.seq_f64([0.0], 'velocity')
        layout.seq_f64([0.0], 'effort')
        super().__init__(layout)

    def encode(self, stamp_ns, position, velocity, effort) -> List[bytes]:
        batch = self.stamped(stamp_ns)
        batch['position'][:, 0] = position
        batch['velocity'][:, 0] = velocity
        batch['effort'][:, 0] = effort
        return self.split(batch)


class NamedValuesEncoder(FixedEncoder):
    """JointState as a dashboard vector: fixed names, the values in ``position``, velocity and
    effort empty (PlotJuggler plots each by name, Foxglove by index)."""

    def __init__(self, frame_id: str, names: Sequence[str]) -> None:
        layout = Layout()
        layout.header(frame_id)
        layout.strings(list(names))
        layout.seq_f64([0.0] * len(names), 'position')
        layout.seq_f64([])
        layout.seq_f64([])
        super().__init__(layout)

    def encode(self, stamp_ns, values: np.ndarray) -> List[bytes]:
        """values (m, len(names)): one message per row."""
        return self.encode_vector(stamp_ns, 'position', values)


# -- geometry_msgs/WrenchStamped ---------------------------------------------------------
class WrenchEncoder(FixedEncoder):
    def __init__(self, frame_id: str) -> None:
        layout = Layout()
        layout.header(frame_id)
        layout.f64s([0.0] * 3, 'force')
        layout.f64s([0.0] * 3, 'torque')
        super().__init__(layout)

    def encode(self, stamp_ns, force: np.ndarray) -> List[bytes]:
        return self.encode_vector(stamp_ns, 'force', force)


# -- sensor_msgs/Imu ---------------------------------------------------------------------
class ImuEncoder(FixedEncoder):
    """Linear acceleration only; orientation and angular velocity marked unknown (-1)."""

    def __init__(self, frame_id: str) -> None:
        unknown = [-1.0] + [0.0] * 8
        layout = Layout()
        layout.header(frame_id)
        layout.f64s([0.0, 0.0, 0.0, 1.0])       # orientation (x, y, z, w), ignored
        layout.f64s(unknown)                    # orientation_covariance
        layout.f64s([0.0] * 3)                  # angular_velocity
        layout.f64s(unknown)                    # angular_velocity_covariance
        layout.f64s([0.0] * 3, 'linear_acceleration')
        layout.f64s([0.0] * 9)                  # linear_acceleration_covariance: unknown
        super().__init__(layout)

    def encode(self, stamp_ns, acc: np.ndarray) -> List[bytes]:
        return self.encode_vector(stamp_ns, 'linear_acceleration', acc)


# -- geometry_msgs/PointStamped ----------------------------------------------------------
class PointEncoder(FixedEncoder):
    def __init__(self, frame_id: str) -> None:
        layout = Layout()
        layout.header(frame_id)
        layout.f64s([0.0] * 3, 'point')
        super().__init__(layout)

    def encode(self, stamp_ns, xyz: np.ndarray) -> List[bytes]:
        return self.encode_vector(stamp_ns, 'point', xyz)


# -- trajectory_msgs/JointTrajectory -----------------------------------------------------
class TrajectoryEncoder:
    """One block message: header, joint names, one point per sample (4 x n_joint doubles)."""

    def __init__(self, frame_id: str, joint_names: Sequence[str]) -> None:
        self.n_joints = len(joint_names)
        prefix = Layout()
        prefix.header(frame_id)
        prefix.strings(list(joint_names))
        prefix.u32(0, 'n_points')
        self._prefix = np.frombuffer(ENCAPSULATION + bytes(prefix.buf), dtype=np.uint8)
        self._prefix_dtype = prefix.dtype(shift=len(ENCAPSULATION))
        start = len(prefix.buf)
        # The first point may start on a 4 (not 8) boundary; every later one has the same
        # alignment as the second, so two layouts describe any block.
        self._first = self._point_layout(start)
        second = self._point_layout(start + len(self._first.buf))
        third = self._point_layout(second.base + len(second.buf))
        if len(third.buf) != len(second.buf):
            raise AssertionError('JointTrajectoryPoint layout is not periodic')
        self._rest = second

    def _point_layout(self, base: int) -> Layout:
        zeros = [0.0] * self.n_joints
        layout = Layout(base)
        for name in ('positions', 'velocities', 'accelerations', 'effort'):
            layout.seq_f64(zeros, name)
        layout.stamp('tfs_')
        return layout

    def encode(self, stamp_ns: int, tfs_ns: np.ndarray, positions: np.ndarray,
               velocities: np.ndarray, accelerations: np.ndarray,
               effort: np.ndarray) -> bytes:
        """``tfs_ns``: time_from_start of each point [ns]; arrays are (n, n_joints)."""
        n = len(tfs_ns)
        parts = [self._prefix]
        if n:
            parts.append(np.frombuffer(bytes(self._first.buf), dtype=np.uint8))
        if n > 1:
            parts.append(np.tile(np.frombuffer(bytes(self._rest.buf), dtype=np.uint8), n - 1))
        buf = np.concatenate(parts)
        head = buf[:self._prefix.size].view(self._prefix_dtype)
        head['sec'], head['nanosec'] = split_stamp(stamp_ns)
        head['n_points'] = n
        if n:
            sec, nsec = split_stamp(tfs_ns)
            off = self._prefix.size
            size0 = len(self._first.buf)
            views = [(buf[off:off + size0].view(self._first.dtype()), slice(0, 1))]
            if n > 1:
                views.append((buf[off + size0:].view(self._rest.dtype()), slice(1, n)))
            for view, rows in views:
                view['positions'] = positions[rows]
                view['velocities'] = velocities[rows]
                view['accelerations'] = accelerations[rows]
                view['effort'] = effort[rows]
                view['tfs_sec'] = sec[rows]
                view['tfs_nanosec'] = nsec[rows]
        return buf.tobytes()


# -- diagnostic_msgs/DiagnosticArray, one contact event per message ----------------------
class EventEncoder:
    """One DiagnosticArray per event with one status and the keys of contract.EVENT_KEYS.

    The numeric values are written with a fixed width (``%+.16e``, exact for float64), so
    each (kind, channel) pair has one fixed layout and a whole chunk of events is encoded
    with a few numpy assignments.
    """

    NUMERIC = ('time', 'velocity', 'position', 'delta')

    def __init__(self, frame_id: str, hardware_id: str, kind_names: Dict[int, str],
                 channel_names: Sequence[str], keys: Sequence[str]) -> None:
        self.frame_id = frame_id
        self.hardware_id = hardware_id
        self.kind_names = kind_names
        self.channel_names = channel_names
        self.keys = tuple(keys)
        self._cache: Dict[Tuple[int, int], FixedEncoder] = {}

    def status_name(self, channel: int) -> str:
        return f'{self.hardware_id}/{self.channel_names[channel]}'

    def _encoder(self, kind: int, channel: int) -> FixedEncoder:
        key = (kind, channel)
        enc = self._cache.get(key)
        if enc is None:
            layout = Layout()
            layout.header(self.frame_id)
            self._status(layout, kind, channel,
                         lambda lay, k: lay.fixed_string(NUMBER_WIDTH, k))
            enc = self._cache[key] = FixedEncoder(layout)
        return enc

    def _status(self, layout: Layout, kind: int, channel: int, number) -> None:
        """The one DiagnosticStatus after the header; ``number(layout, key)`` writes a value."""
        layout.u32(1)                              # one status
        layout.u8(0)                               # level OK: an event, not a fault
        layout.string(self.status_name(channel))
        layout.string(self.kind_names[kind])       # message = kind name
        layout.string(self.hardware_id)
        layout.u32(len(self.keys))
        for k in self.keys:
            layout.string(k)
            if k == 'kind':
                layout.string(self.kind_names[kind])
            elif k == 'channel':
                layout.string(self.channel_names[channel])
            else:
                number(layout, k)

    @staticmethod
    def format_number(value: float) -> bytes:
        return NUMBER_FORMAT % value

    def _encode_one(self, stamp_ns: int, kind: int, channel: int,
                    text: Dict[str, bytes]) -> bytes:
        """Slow path for a value whose text is not 23 characters (|exponent| >= 100)."""
        layout = Layout()
        layout.i32(stamp_ns // NS)
        layout.u32(stamp_ns % NS)
        layout.string(self.frame_id)
        self._status(layout, kind, channel, lambda lay, k: lay.string(text[k].decode('ascii')))
        return ENCAPSULATION + bytes(layout.buf)

    def encode(self, stamp_ns: np.ndarray, kind: np.ndarray, channel: np.ndarray,
               values: Dict[str, np.ndarray]) -> List[bytes]:
        """One message per event, in input order; ``values`` maps NUMERIC keys to arrays."""
        n = len(stamp_ns)
        out: List[bytes] = [b''] * n
        if n == 0:
            return out
        fmt = NUMBER_FORMAT
        text = {k: [fmt % v for v in np.asarray(values[k], dtype=float).tolist()]
                for k in self.NUMERIC if k in self.keys}
        if any(set(map(len, col)) != {NUMBER_WIDTH} for col in text.values()):
            return [self._encode_one(int(stamp_ns[i]), int(kind[i]), int(channel[i]),
                                     {k: col[i] for k, col in text.items()})
                    for i in range(n)]
        columns = {k: np.array(col, dtype=f'S{NUMBER_WIDTH}') for k, col in text.items()}
        stamp_ns = np.asarray(stamp_ns)
        combo = kind.astype(np.int64) * 64 + channel.astype(np.int64)
        codes = np.unique(combo)
        for code in codes.tolist():
            idx = np.flatnonzero(combo == code) if len(codes) > 1 else np.arange(n)
            enc = self._encoder(code // 64, code % 64)
            batch = enc.stamped(stamp_ns[idx])
            for k, col in columns.items():
                batch[k] = col[idx]
            for i, data in zip(idx.tolist(), enc.split(batch)):
                out[i] = data
        return out
