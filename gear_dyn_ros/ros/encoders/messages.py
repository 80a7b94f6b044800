"""Vectorised CDR encoders for the node's high-rate messages.

Why: building rclpy message objects costs tens of microseconds per message and per
trajectory point, far too slow for 51.2 kHz blocks and ~10^4 events per second.  Every
message type here has a fixed layout once its strings are fixed, so each encoder computes a
byte template once (with the CDR alignment rules of XCDR1 little endian, as rmw_fastrtps
writes them) and fills the numeric fields of many messages at once through a numpy
structured view.  The bytes are published as-is (``Publisher.publish(bytes)``) and handed
unchanged to the recording sinks.  test/ros/test_sim_messages.py checks every encoder
against ``rclpy.serialization.serialize_message``.
"""

from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'    # CDR, little endian, no options
NS = 1_000_000_000
NUMBER_FORMAT = b'%+.16e'               # fixed width 23, round-trips a float64
NUMBER_WIDTH = 23


class Layout:
    """A CDR byte template plus the offset and numpy format of every variable field.

    ``base`` is the payload offset (after the 4-byte encapsulation header) at which this
    layout starts; alignment is relative to the payload start, as in XCDR1.
    """

    def __init__(self, base: int = 0) -> None:
        self.base = base
        self.buf = bytearray()
        self.fields: List[Tuple[str, object, int]] = []

    def _align(self, n: int) -> None:
        self.buf += b'\0' * ((-(self.base + len(self.buf))) % n)

    def _put(self, fmt: str, size: int, value, name) -> None:
        self._align(size)
        if name is not None:
            self.fields.append((name, fmt, len(self.buf)))
        self.buf += np.array(value, dtype=fmt).tobytes()

    def u8(self, value: int = 0, name: str = None) -> None:
        self._put('u1', 1, value, name)

    def i32(self, value: int = 0, name: str = None) -> None:
        self._put('<i4', 4, value, name)

    def i64(self, value: int = 0, name: str = None) -> None:
        self._put('<i8', 8, value, name)

    def u32(self, value: int = 0, name: str = None) -> None:
        self._put('<u4', 4, value, name)

    def f64(self, value: float = 0.0, name: str = None) -> None:
        self._put('<f8', 8, value, name)

    def f64s(self, values: Sequence[float], name: str = None) -> None:
        """A fixed-size double array (or the body of a double sequence)."""
        n = len(values)
        if n == 0:
            return
        self._align(8)
        if name is not None:
            self.fields.append((name, ('<f8', (n,)), len(self.buf)))
        self.buf += np.asarray(values, dtype='<f8').tobytes()

    def seq_f64(self, values: Sequence[float], name: str = None) -> None:
        self.u32(len(values))
        self.f64s(values, name)

    def seq_i64(self, values: Sequence[int]) -> None:
        self.u32(len(values))
        if values:
            self._align(8)
            self.buf += np.asarray(values, dtype='<i8').tobytes()

    def seq_u8(self, values: Sequence[int]) -> None:
        """A byte[] or bool[] sequence (one byte per element, no alignment)."""
        self.u32(len(values))
        self.buf += bytes(int(v) & 0xFF for v in values)

    def string(self, text: str) -> None:
        data = text.encode('utf-8') + b'\0'
        self.u32(len(data))
        self.buf += data

    def strings(self, texts: Sequence[str]) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def fixed_string(self, width: int, name: str) -> None:
        """A string field whose content is always ``width`` bytes (filled in per message)."""
        self.u32(width + 1)
        self.fields.append((name, f'S{width}', len(self.buf)))
        self.buf += b' ' * width + b'\0'

    def stamp(self, prefix: str = '') -> None:
        self.i32(0, prefix + 'sec')
        self.u32(0, prefix + 'nanosec')

    def header(self, frame_id: str) -> None:
        self.stamp()
        self.string(frame_id)

    def dtype(self, shift: int = 0) -> np.dtype:
        """Structured dtype over the template; ``shift`` adds the encapsulation header."""
        names = [f[0] for f in self.fields]
        return np.dtype({'names': names, 'formats': [f[1] for f in self.fields],
                         'offsets': [f[2] + shift for f in self.fields],
                         'itemsize': len(self.buf) + shift})


def split_stamp(stamp_ns: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    ns = np.asarray(stamp_ns, dtype=np.int64)
    return ns // NS, ns % NS


def to_ns(t: np.ndarray) -> np.ndarray:
    """Simulation time [s] -> integer nanoseconds (rounded), the stamp of every message."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


class FixedEncoder:
    """Many messages of one fixed layout: fill a structured batch, split into bytes."""

    def __init__(self, layout: Layout) -> None:
        self.template = np.frombuffer(ENCAPSULATION + bytes(layout.buf), dtype=np.uint8)
        self.dtype = layout.dtype(shift=len(ENCAPSULATION))
        self.size = self.template.size

    def batch(self, n: int) -> np.ndarray:
        return np.tile(self.template, n).view(self.dtype)

    def split(self, batch: np.ndarray) -> List[bytes]:
        raw = batch.tobytes()
        size = self.size
        return [raw[i:i + size] for i in range(0, len(raw), size)]

    def stamped(self, stamp_ns: np.ndarray) -> np.ndarray:
        batch = self.batch(len(stamp_ns))
        batch['sec'], batch['nanosec'] = split_stamp(stamp_ns)
        return batch

    def encode_vector(self, stamp_ns: np.ndarray, name: str, values: np.ndarray) -> List[bytes]:
        """Messages whose only varying parts are the stamp and the float64 vector ``name``."""
        batch = self.stamped(stamp_ns)
        batch[name] = values
        return self.split(batch)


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
    """One DiagnosticArray per event with one status and the keys of interface.EVENT_KEYS.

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


# -- rcl_interfaces/msg/ParameterEvent ----------------------------------------------------
# ParameterValue.type codes (rcl_interfaces/msg/ParameterType).
P_NOT_SET, P_BOOL, P_INTEGER, P_DOUBLE, P_STRING = 0, 1, 2, 3, 4
P_BYTE_ARRAY, P_BOOL_ARRAY, P_INTEGER_ARRAY, P_DOUBLE_ARRAY, P_STRING_ARRAY = 5, 6, 7, 8, 9


def _parameter(layout: Layout, name: str, type_code: int, value) -> None:
    """One rcl_interfaces/msg/Parameter: name, then every ParameterValue field in order."""
    layout.string(name)
    layout.u8(type_code)
    layout.u8(1 if (type_code == P_BOOL and value) else 0)
    layout.i64(int(value) if type_code == P_INTEGER else 0)
    layout.f64(float(value) if type_code == P_DOUBLE else 0.0)
    layout.string(str(value) if type_code == P_STRING else '')
    layout.seq_u8(list(value) if type_code == P_BYTE_ARRAY else [])
    layout.seq_u8([bool(v) for v in value] if type_code == P_BOOL_ARRAY else [])
    layout.seq_i64([int(v) for v in value] if type_code == P_INTEGER_ARRAY else [])
    layout.seq_f64([float(v) for v in value] if type_code == P_DOUBLE_ARRAY else [])
    layout.strings([str(v) for v in value] if type_code == P_STRING_ARRAY else [])


def encode_parameter_event(stamp_ns: int, node: str,
                           new: Sequence[Tuple[str, int, object]] = (),
                           changed: Sequence[Tuple[str, int, object]] = (),
                           deleted: Sequence[Tuple[str, int, object]] = ()) -> bytes:
    """ParameterEvent CDR from ``(name, ParameterType code, value)`` triples.

    Why not rclpy's serializer: it returns a buffer with padding and trailing bytes left
    uninitialised (different on every run, 108 bytes where DDS sends 100), which strict readers
    such as rosbags reject.  Here padding is zero and the length exact, so identical events give
    identical bytes, equal to what rmw_fastrtps puts on the wire.
    """
    layout = Layout()
    layout.i32(stamp_ns // NS)
    layout.u32(stamp_ns % NS)
    layout.string(node)
    for group in (new, changed, deleted):
        layout.u32(len(group))
        for name, type_code, value in group:
            _parameter(layout, name, int(type_code), value)
    return ENCAPSULATION + bytes(layout.buf)
