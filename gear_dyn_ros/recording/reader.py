"""RunReader: typed messages and numpy arrays from a recorded run (any ros2-profile MCAP).

Why the vectorised CDR decoding: a 51.2 kHz run is mostly JointTrajectory blocks of hundreds of
points; after the first point every point has the same 8-aligned layout, so one structured
numpy view per block replaces per-point Python (``rclpy`` deserialization stays the fallback for
anything irregular, and for all other types).
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import os
import struct
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple
import zlib

import numpy as np

from . import schemas

SAMPLES_TOPIC = '/gear_dyn/samples'
POINCARE_TOPIC = '/gear_dyn/poincare'
IMPACTS_TOPIC = '/gear_dyn/impacts'
PARAMETERS_RECORD = 'gear_dyn_parameters'
PARAMETER_EVENTS = '/parameter_events'


class McapReadError(Exception):
    """The file is missing, not MCAP, truncated (no summary) or damaged."""


@dataclass
class SampleArrays:
    """Full-rate samples; columns of the (n, 7) arrays follow interface.JOINT_NAMES."""

    t: np.ndarray
    delta: np.ndarray
    delta_dot: np.ndarray
    delta_ddot: np.ndarray
    mesh_force: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    effort: np.ndarray
    joint_names: Tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class PoincareArrays:
    t: np.ndarray
    delta: np.ndarray
    delta_dot: np.ndarray
    mesh_force: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class EventArrays:
    t: np.ndarray
    kind: np.ndarray
    channel: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    delta: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


# --- CDR helpers (little-endian XCDR1, as rmw_fastrtps writes ROS 2 messages) ---------------

_U32 = struct.Struct('<I')
_TIME = struct.Struct('<iI')
_XYZ = struct.Struct('<ddd')
_MSG_FIELDS = struct.Struct('<HIQQ')


class _Irregular(Exception):
    """Layout not what the fast path expects: use rclpy deserialization."""


def _string(body: memoryview, o: int) -> Tuple[str, int]:
    o = (o + 3) & ~3
    (n,) = _U32.unpack_from(body, o)
    o += 4
    s = bytes(body[o:o + n - 1]).decode('utf-8') if n else ''
    return s, o + n


def _header(body: memoryview) -> Tuple[int, str, int]:
    sec, nsec = _TIME.unpack_from(body, 0)
    frame, o = _string(body, 8)
    return sec * 1_000_000_000 + nsec, frame, o


def _le_body(data: bytes) -> memoryview:
    if len(data) < 4 or data[1] != 1:
        raise _Irregular('not little-endian CDR')
    return memoryview(data)[4:]


def _point_dtype(k: int) -> np.dtype:
    fields = []
    for name in ('p', 'v', 'a', 'e'):
        fields += [(name + 'n', '<u4'), (name + 'pad', '<u4'), (name, '<f8', (k,))]
    fields += [('sec', '<i4'), ('nsec', '<u4')]
    return np.dtype(fields)


def decode_joint_trajectory(data: bytes) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """One JointTrajectory CDR -> (joint_names, t_ns (n,), values (4, n, k)) without rclpy."""
    body = _le_body(data)
    stamp, _, o = _header(body)
    o = (o + 3) & ~3
    (nj,) = _U32.unpack_from(body, o)
    o += 4
    names = []
    for _ in range(nj):
        s, o = _string(body, o)
        names.append(s)
    o = (o + 3) & ~3
    (n,) = _U32.unpack_from(body, o)
    o += 4
    k = nj
    values = np.empty((4, n, k))
    t_ns = np.empty(n, dtype=np.int64)
    if n == 0:
        return tuple(names), t_ns, values
    if k == 0:
        raise _Irregular('no joints')
    # First point: generic walk (its alignment depends on the strings before it).
    for j in range(4):
        o = (o + 3) & ~3
        (c,) = _U32.unpack_from(body, o)
        o += 4
        if c != k:
            raise _Irregular('array length differs from joint count')
        o = (o + 7) & ~7
        values[j, 0] = np.frombuffer(body, dtype='<f8', count=k, offset=o)
        o += 8 * k
    o = (o + 3) & ~3
    sec, nsec = _TIME.unpack_from(body, o)
    o += 8
    t_ns[0] = sec * 1_000_000_000 + nsec
    if n > 1:
        if o % 8:
            raise _Irregular('unaligned point')
        dt = _point_dtype(k)
        if o + (n - 1) * dt.itemsize != len(body):
            raise _Irregular('size mismatch')
        pts = np.frombuffer(body, dtype=dt, count=n - 1, offset=o)
        for j, name in enumerate('pvae'):
            if not np.all(pts[name + 'n'] == k):
                raise _Irregular('array length differs from joint count')
            values[j, 1:] = pts[name]
        t_ns[1:] = pts['sec'].astype(np.int64) * 1_000_000_000 + pts['nsec']
    elif o != len(body):
        raise _Irregular('size mismatch')
    t_ns += stamp
    return tuple(names), t_ns, values


def _trajectory_via_rclpy(data: bytes) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory
    msg = deserialize_message(data, JointTrajectory)
    k = len(msg.joint_names)
    n = len(msg.points)
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    values = np.full((4, n, k), np.nan)
    t_ns = np.empty(n, dtype=np.int64)
    for i, p in enumerate(msg.points):
        for j, arr in enumerate((p.positions, p.velocities, p.accelerations, p.effort)):
            if len(arr) == k:
                values[j, i] = arr
        t_ns[i] = stamp + p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec
    return tuple(msg.joint_names), t_ns, values


def trajectory_arrays(data: bytes) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """Fast path with the rclpy fallback (big-endian or irregular messages)."""
    try:
        return decode_joint_trajectory(data)
    except (_Irregular, struct.error, ValueError):
        return _trajectory_via_rclpy(data)


def decode_diagnostic_array(data: bytes) -> Tuple[int, List[Tuple[str, Dict[str, str]]]]:
    """DiagnosticArray CDR -> (stamp_ns, [(status name, {key: value})]) without rclpy."""
    body = _le_body(data)
    stamp, _, o = _header(body)
    o = (o + 3) & ~3
    (n,) = _U32.unpack_from(body, o)
    o += 4
    out = []
    for _ in range(n):
        o += 1                                  # level (byte)
        name, o = _string(body, o)
        _, o = _string(body, o)                 # message
        _, o = _string(body, o)                 # hardware_id
        o = (o + 3) & ~3
        (m,) = _U32.unpack_from(body, o)
        o += 4
        kv = {}
        for _ in range(m):
            key, o = _string(body, o)
            value, o = _string(body, o)
            kv[key] = value
        out.append((name, kv))
    if o != len(body):
        raise _Irregular('size mismatch')
    return stamp, out


def _diagnostics_via_rclpy(data: bytes) -> Tuple[int, List[Tuple[str, Dict[str, str]]]]:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    msg = deserialize_message(data, DiagnosticArray)
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return stamp, [(st.name, {v.key: v.value for v in st.values}) for st in msg.status]


class RunReader:
    """Read-only view of one recording; use as a context manager.

    ``allow_truncated=True`` reads a file without summary (cut by SIGKILL) linearly instead of
    raising; ``recover`` is the better fix for such a file.
    """

    def __init__(self, path: str, allow_truncated: bool = False) -> None:
        from mcap.reader import make_reader
        self.path = str(path)
        try:
            self._f = open(self.path, 'rb')
        except OSError as exc:
            raise McapReadError(f'{self.path}: cannot open: {exc.strerror or exc}') from exc
        try:
            if self._f.read(8) != b'\x89MCAP0\r\n':
                raise McapReadError(f'{self.path}: not an MCAP file (bad magic)')
            self._f.seek(0)
            self._reader = make_reader(self._f, validate_crcs=True)
            self.header = self._reader.get_header()
            self._summary = self._read_summary()
            if self._summary is None and not allow_truncated:
                raise McapReadError(
                    f'{self.path}: no summary/index (file cut short, e.g. by SIGKILL or a '
                    f'full disk); rewrite it with `ros2 run gear_dyn_ros recover {self.path}`')
            self._scan_channels()
            self.metadata = self._read_metadata()
        except McapReadError:
            self._f.close()
            raise
        except Exception as exc:  # noqa: B902 - mcap raises many types on damaged input
            self._f.close()
            raise McapReadError(f'{self.path}: damaged MCAP file: {exc!r}') from exc

    # -- opening ----------------------------------------------------------------------------
    def _read_summary(self) -> Any:
        size = os.fstat(self._f.fileno()).st_size
        if size < 8 + 9 + 20 + 8:
            return None
        self._f.seek(size - 8)
        if self._f.read(8) != b'\x89MCAP0\r\n':
            return None
        try:
            summary = self._reader.get_summary()
        except Exception as exc:  # noqa: B902
            raise McapReadError(f'{self.path}: damaged summary section: {exc!r}') from exc
        return summary

    def _scan_channels(self) -> None:
        self.channels: Dict[int, Any] = {}
        self.schemas: Dict[int, Any] = {}
        if self._summary is not None:
            self.channels = dict(self._summary.channels)
            self.schemas = dict(self._summary.schemas)
            return
        from mcap.records import Channel, Schema
        from mcap.stream_reader import StreamReader
        self._f.seek(0)
        try:
            for rec in StreamReader(self._f, validate_crcs=True).records:
                if isinstance(rec, Channel):
                    self.channels[rec.id] = rec
                elif isinstance(rec, Schema):
                    self.schemas[rec.id] = rec
        except Exception:  # noqa: B902 - truncated tail: keep what came before it
            pass

    def _read_metadata(self) -> Dict[str, Dict[str, str]]:
        out: Dict[str, Dict[str, str]] = {}
        if self._summary is None:
            from mcap.records import Metadata
            from mcap.stream_reader import StreamReader
            self._f.seek(0)
            try:
                for rec in StreamReader(self._f, emit_chunks=True).records:
                    if isinstance(rec, Metadata):
                        out[rec.name] = dict(rec.metadata)
            except Exception:  # noqa: B902
                pass
            return out
        for rec in self._reader.iter_metadata():
            out[rec.name] = dict(rec.metadata)
        return out

    # -- plain views ------------------------------------------------------------------------
    @property
    def topics(self) -> Dict[str, str]:
        """{topic: 'pkg/msg/Type'}."""
        out = {}
        for ch in self.channels.values():
            schema = self.schemas.get(ch.schema_id)
            out[ch.topic] = schemas.normalize_type_name(schema.name) if schema else ''
        return out

    @property
    def statistics(self) -> Any:
        return None if self._summary is None else self._summary.statistics

    @property
    def truncated(self) -> bool:
        return self._summary is None

    def qos(self, topic: str) -> List[Any]:
        """Recorded offered QoS profiles of a topic (rclpy QoSProfile list)."""
        for ch in self.channels.values():
            if ch.topic == topic:
                return schemas.qos_from_yaml(ch.metadata.get('offered_qos_profiles', ''))
        raise KeyError(topic)

    @property
    def parameters(self) -> Dict[str, Any]:
        """Full parameter set at the start of the recording (JSON values decoded)."""
        raw = self.metadata.get(PARAMETERS_RECORD, {})
        out = {}
        for k, v in raw.items():
            try:
                out[k] = json.loads(v)
            except ValueError:
                out[k] = v
        return out

    # -- messages ---------------------------------------------------------------------------
    def raw_messages(self, topics: Optional[Sequence[str]] = None,
                     log_time_order: bool = True) -> Iterator[Tuple[Any, Any, Any]]:
        """(schema, channel, message) records; message.data is the recorded CDR."""
        if isinstance(topics, str):
            topics = [topics]
        try:
            if self._summary is None:
                yield from self._linear(topics)
                return
            if log_time_order and self._indexed_ok():
                yield from self._indexed(topics)
                return
            self._f.seek(0)
            yield from self._reader.iter_messages(topics=topics, log_time_order=log_time_order)
        except McapReadError:
            raise
        except Exception as exc:  # noqa: B902
            raise McapReadError(f'{self.path}: damaged data: {exc!r}') from exc

    def _indexed_ok(self) -> bool:
        cis = self._summary.chunk_indexes
        return bool(cis) and all(ci.message_index_offsets or ci.message_index_length == 0
                                 for ci in cis) and any(ci.message_index_offsets for ci in cis)

    def _indexed(self, topics: Optional[Sequence[str]]) -> Iterator[Tuple[Any, Any, Any]]:
        """Log-time ordered messages through the message indexes: only wanted records are
        parsed, chunks without a wanted channel are not even read."""
        import heapq
        from mcap.records import Message
        want = {cid for cid, ch in self.channels.items() if topics is None or ch.topic in topics}
        cis = [ci for ci in self._summary.chunk_indexes if want & set(ci.message_index_offsets)]
        cis.sort(key=lambda ci: (ci.message_start_time, ci.chunk_start_offset))
        heap: List[tuple] = []
        for i, ci in enumerate(cis):
            data, entries = self._chunk_entries(ci, want)
            next_start = cis[i + 1].message_start_time if i + 1 < len(cis) else None
            for t, off, cid in entries:
                (length,) = struct.unpack_from('<Q', data, off + 1)
                _, seq, log, pub = _MSG_FIELDS.unpack_from(data, off + 9)
                item = (log, ci.chunk_start_offset, off, cid, seq, pub,
                        data[off + 31:off + 9 + length])
                if next_start is None and not heap:
                    yield self._triple(item, Message)
                else:
                    heapq.heappush(heap, item)
            while heap and (next_start is None or heap[0][0] <= next_start):
                yield self._triple(heapq.heappop(heap), Message)

    def _triple(self, item: tuple, message_cls: Any) -> Tuple[Any, Any, Any]:
        log, _, _, cid, seq, pub, payload = item
        ch = self.channels[cid]
        return (self.schemas.get(ch.schema_id), ch,
                message_cls(channel_id=cid, log_time=log, data=payload, publish_time=pub,
                            sequence=seq))

    def _chunk_entries(self, ci: Any, want: set) -> Tuple[bytes, List[Tuple[int, int, int]]]:
        """(decompressed chunk records, [(log_time, offset, channel)] sorted) of one chunk."""
        entries: List[Tuple[int, int, int]] = []
        for cid, offset in ci.message_index_offsets.items():
            if cid not in want:
                continue
            self._f.seek(offset)
            head = self._f.read(9 + 6)
            opcode, _, channel, nbytes = struct.unpack('<BQHI', head)
            if opcode != 0x07 or channel != cid:
                raise McapReadError(f'{self.path}: bad message index at offset {offset}')
            arr = np.frombuffer(self._f.read(nbytes), dtype='<u8').reshape(-1, 2)
            entries.extend(zip(arr[:, 0].tolist(), arr[:, 1].tolist(), [cid] * len(arr)))
        entries.sort()
        self._f.seek(ci.chunk_start_offset)
        raw = self._f.read(ci.chunk_length)
        if len(raw) != ci.chunk_length or raw[0] != 0x06:
            raise McapReadError(f'{self.path}: bad chunk at offset {ci.chunk_start_offset}')
        _, _, _, _, size, crc, nlen = struct.unpack_from('<BQQQQII', raw, 0)
        comp = raw[41:41 + nlen].decode()
        o = 41 + nlen
        (rlen,) = struct.unpack_from('<Q', raw, o)
        records = raw[o + 8:o + 8 + rlen]
        if comp == 'zstd':
            import zstandard
            data = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
        elif comp == 'lz4':
            import lz4.frame
            data = lz4.frame.decompress(records)
        elif comp == '':
            data = records
        else:
            raise McapReadError(f'{self.path}: unsupported chunk compression {comp!r}')
        if len(data) != size or (crc and zlib.crc32(data) != crc):
            raise McapReadError(f'{self.path}: chunk at offset {ci.chunk_start_offset} fails '
                                'its CRC check (damaged file)')
        return data, entries

    def _linear(self, topics: Optional[Sequence[str]]) -> Iterator[Tuple[Any, Any, Any]]:
        from mcap.records import Message
        from mcap.stream_reader import StreamReader
        self._f.seek(0)
        want = None if topics is None else set(topics)
        it = StreamReader(self._f, validate_crcs=True).records
        while True:
            try:
                rec = next(it)
            except StopIteration:
                return
            except Exception:  # noqa: B902 - truncated tail
                return
            if isinstance(rec, Message):
                ch = self.channels.get(rec.channel_id)
                if ch is None or (want is not None and ch.topic not in want):
                    continue
                yield self.schemas.get(ch.schema_id), ch, rec

    def messages(self, topics: Optional[Sequence[str]] = None
                 ) -> Iterator[Tuple[str, int, Any]]:
        """(topic, log_time_ns, typed rclpy message) in log-time order."""
        from rclpy.serialization import deserialize_message
        for schema, ch, msg in self.raw_messages(topics):
            cls = schemas.import_type(schemas.normalize_type_name(schema.name))
            yield ch.topic, msg.log_time, deserialize_message(msg.data, cls)

    def count(self, topic: str) -> int:
        """Messages on a topic (from the statistics when the summary exists)."""
        stats = self.statistics
        if stats is not None:
            for cid, ch in self.channels.items():
                if ch.topic == topic:
                    return int(stats.channel_message_counts.get(cid, 0))
            return 0
        return sum(1 for _ in self.raw_messages([topic]))

    # -- numpy views ------------------------------------------------------------------------
    def samples(self, topic: str = SAMPLES_TOPIC) -> SampleArrays:
        """All full-rate blocks of a JointTrajectory topic, concatenated and time-sorted."""
        ts, vals = [], []
        names: Tuple[str, ...] = ()
        for _, _, msg in self.raw_messages([topic]):
            names, t_ns, v = trajectory_arrays(msg.data)
            if t_ns.shape[0]:
                ts.append(t_ns)
                vals.append(v)
        k = len(names) if names else 7
        if ts:
            t_ns = np.concatenate(ts)
            v = np.concatenate(vals, axis=1)
            order = np.argsort(t_ns, kind='stable')
            if np.any(order != np.arange(order.shape[0])):
                t_ns, v = t_ns[order], v[:, order]
        else:
            t_ns, v = np.empty(0, dtype=np.int64), np.empty((4, 0, k))
        t = t_ns * 1e-9
        return SampleArrays(t=t, delta=v[0, :, 0].copy(), delta_dot=v[1, :, 0].copy(),
                            delta_ddot=v[2, :, 0].copy(), mesh_force=v[3, :, 0].copy(),
                            positions=v[0], velocities=v[1], accelerations=v[2], effort=v[3],
                            joint_names=names)

    def poincare(self, topic: str = POINCARE_TOPIC) -> PoincareArrays:
        """PointStamped stream: x = delta, y = delta_dot, z = F_n (interface.py)."""
        rows = []
        for _, _, msg in self.raw_messages([topic]):
            try:
                body = _le_body(msg.data)
                stamp, _, o = _header(body)
                o = (o + 7) & ~7
                x, y, z = _XYZ.unpack_from(body, o)
            except (_Irregular, struct.error):
                from geometry_msgs.msg import PointStamped
                from rclpy.serialization import deserialize_message
                m = deserialize_message(msg.data, PointStamped)
                stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                x, y, z = m.point.x, m.point.y, m.point.z
            rows.append((stamp, x, y, z))
        a = np.array(rows, dtype=np.float64).reshape(-1, 4)
        ns = np.array([r[0] for r in rows], dtype=np.int64)
        order = np.argsort(ns, kind='stable')
        a = a[order]
        return PoincareArrays(t=ns[order] * 1e-9, delta=a[:, 1].copy(),
                              delta_dot=a[:, 2].copy(), mesh_force=a[:, 3].copy())

    def events(self, topic: str = IMPACTS_TOPIC) -> EventArrays:
        """Contact events (DiagnosticArray, one status per event, values interface.EVENT_KEYS)."""
        t, kind, chan, vel, pos, dl = [], [], [], [], [], []
        for _, _, msg in self.raw_messages([topic]):
            try:
                stamp, statuses = decode_diagnostic_array(msg.data)
            except (_Irregular, struct.error, UnicodeDecodeError, ValueError):
                stamp, statuses = _diagnostics_via_rclpy(msg.data)
            hdr = stamp * 1e-9
            for name, kv in statuses:
                t.append(_float(kv.get('time'), hdr))
                kind.append(kv.get('kind', ''))
                channel = kv.get('channel', '')
                if not channel and name.startswith('gear_dyn/'):
                    channel = name[len('gear_dyn/'):]
                chan.append(channel)
                vel.append(_float(kv.get('velocity')))
                pos.append(_float(kv.get('position')))
                dl.append(_float(kv.get('delta')))
        order = np.argsort(np.array(t, dtype=np.float64), kind='stable')

        def arr(x: List[Any], dtype: Any = np.float64) -> np.ndarray:
            return np.array(x, dtype=dtype)[order] if x else np.array([], dtype=dtype)

        return EventArrays(t=arr(t), kind=arr(kind, str), channel=arr(chan, str),
                           velocity=arr(vel), position=arr(pos), delta=arr(dl))

    def parameter_changes(self, node: Optional[str] = '/gear_dyn'
                          ) -> List[Tuple[float, Dict[str, Any]]]:
        """[(t_s, {name: value})] from /parameter_events (changed and new parameters)."""
        from rclpy.parameter import parameter_value_to_python
        out = []
        if PARAMETER_EVENTS not in self.topics:
            return out
        for _, _, msg in self.messages([PARAMETER_EVENTS]):
            if node is not None and msg.node != node:
                continue
            values = {p.name: parameter_value_to_python(p.value)
                      for p in list(msg.new_parameters) + list(msg.changed_parameters)}
            if values:
                out.append((msg.stamp.sec + msg.stamp.nanosec * 1e-9, values))
        out.sort(key=lambda item: item[0])
        return out

    # -- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> 'RunReader':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _float(v: Optional[str], default: float = float('nan')) -> float:
    if v is None or v == '':
        return default
    try:
        return float(v)
    except ValueError:
        return default
