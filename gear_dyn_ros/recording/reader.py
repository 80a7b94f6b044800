"""RunReader: numpy arrays and decoded messages from a recorded run (any ros2-profile MCAP).

Why the vectorised CDR decoding: a 51.2 kHz run is mostly JointTrajectory blocks of hundreds of
points; after the first point every point has the same 8-aligned layout, so one structured
numpy view per block replaces per-point Python.  Anything irregular (big-endian, other layouts)
and every other type goes through :mod:`.cdr` with the schema stored in the file, so reading
needs neither rclpy nor the message packages.  Every failure on a bad file is a
:class:`McapReadError` with one line that says what is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
import json
import math
import os
import struct
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple
import zlib

import lz4.frame
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
import numpy as np
import zstandard

from . import cdr, cloud_decode, schemas
from .errors import CdrError, CloudDecodeError, McapReadError, SchemaError
from .. import contract

MAGIC = b'\x89MCAP0\r\n'
SAMPLES_TOPIC = contract.resolve(contract.TOPICS['samples'][0])
POINCARE_TOPIC = contract.resolve(contract.TOPICS['poincare'][0])
EVENTS_TOPIC = contract.resolve(contract.TOPICS['events'][0])
DAQ_TOPIC = contract.resolve(contract.TOPICS['daq'][0])
OLD_DAQ_TOPICS = {contract.resolve(k): v for k, v in contract.OLD_DAQ_TOPICS.items()}
IMPACTS_TOPIC = contract.resolve(contract.OLD_IMPACTS_TOPIC)    # files before the clouds
POINTCLOUD2 = contract.POINTCLOUD2
# uint8 codes of the ~/events cloud (contract/events.py), as names indexed by code
KIND_NAMES = tuple(contract.KIND_NAMES[k] for k in range(len(contract.KIND_NAMES)))
CHANNEL_NAMES = contract.CHANNEL_NAMES
PARAMETERS_RECORD = contract.PARAMETERS_RECORD
PARAMETER_EVENTS = contract.PARAMETER_EVENTS
RECORD_SIZE_LIMIT = 1 << 30         # a length field beyond this is damage, not data
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4


@dataclass
class SampleArrays:
    """Full-rate samples; columns of the (n, 7) arrays follow contract.JOINT_NAMES."""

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


@dataclass
class DaqArrays:
    """The virtual DAQ: sample times and one array per channel (engineering units)."""

    t: np.ndarray                       # [s], on t0 + k / rate
    channels: Dict[str, np.ndarray]     # name -> values (float32 as recorded)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def rate(self) -> float:
        """Sample rate [Hz] from the median spacing (nan with fewer than 2 samples)."""
        return 1.0 / float(np.median(np.diff(self.t))) if self.t.shape[0] > 1 else math.nan


# --- CDR helpers (little-endian XCDR1, as rmw_fastrtps writes ROS 2 messages) ---------------

_U32 = struct.Struct('<I')
_TIME = struct.Struct('<iI')
_XYZ = struct.Struct('<ddd')
_MSG_FIELDS = struct.Struct('<HIQQ')


class _Irregular(Exception):
    """Layout not what the fast path expects: use the generic decoder."""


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


def _trajectory_values(msg: cdr.Message) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """A decoded JointTrajectory -> (joint_names, t_ns, values (4, n, k)); NaN where a point
    lacks an array."""
    k = len(msg.joint_names)
    n = len(msg.points)
    stamp = cdr.stamp_ns(msg.header.stamp)
    values = np.full((4, n, k), np.nan)
    t_ns = np.empty(n, dtype=np.int64)
    for i, p in enumerate(msg.points):
        for j, arr in enumerate((p.positions, p.velocities, p.accelerations, p.effort)):
            if len(arr) == k:
                values[j, i] = arr
        t_ns[i] = stamp + cdr.stamp_ns(p.time_from_start)
    return tuple(msg.joint_names), t_ns, values


def trajectory_arrays(data: bytes, schema_text: str = ''
                      ) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """Fast path, with the generic decoder (the given or installed schema) as fallback."""
    try:
        return decode_joint_trajectory(data)
    except (_Irregular, struct.error, ValueError):
        text = schema_text or schemas.message_definition('trajectory_msgs/msg/JointTrajectory')
        dec = cdr.decoder_for('trajectory_msgs/msg/JointTrajectory', text)
        return _trajectory_values(dec.decode(data))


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


def _diagnostics_generic(data: bytes, schema_text: str
                         ) -> Tuple[int, List[Tuple[str, Dict[str, str]]]]:
    msg = cdr.decoder_for('diagnostic_msgs/msg/DiagnosticArray', schema_text).decode(data)
    return (cdr.stamp_ns(msg.header.stamp),
            [(st.name, {v.key: v.value for v in st.values}) for st in msg.status])


def _schema_text(schema: Any) -> str:
    try:
        return bytes(schema.data).decode('utf-8')
    except (AttributeError, UnicodeDecodeError) as exc:
        raise CdrError(f'unreadable schema: {exc}') from exc


class RunReader:
    """Read-only view of one recording; use as a context manager.

    Opening checks the magic, the footer and the summary CRC; ``allow_truncated=True`` reads a
    file without summary (cut by SIGKILL) linearly instead of raising (``recover`` is the
    better fix for such a file).  Any damage found later raises :class:`McapReadError` too.
    """

    def __init__(self, path: str, allow_truncated: bool = False) -> None:
        self.path = str(path)
        try:
            self._f = open(self.path, 'rb')
        except OSError as exc:
            raise McapReadError(f'{self.path}: cannot open: {exc.strerror or exc}') from exc
        try:
            self._open(allow_truncated)
        except McapReadError:
            self._f.close()
            raise
        except Exception as exc:  # noqa: B902 - mcap raises many types on damaged input
            self._f.close()
            raise McapReadError(f'{self.path}: damaged MCAP file: {exc!r}') from exc

    # -- opening ----------------------------------------------------------------------------
    def _open(self, allow_truncated: bool) -> None:
        self._size = os.fstat(self._f.fileno()).st_size
        if self._f.read(8) != MAGIC:
            raise McapReadError(f'{self.path}: not an MCAP file (bad magic)')
        self._f.seek(0)
        self._reader = make_reader(self._f, validate_crcs=True)
        try:
            self.header = self._reader.get_header()
        except Exception as exc:  # noqa: B902
            raise McapReadError(f'{self.path}: no readable MCAP header (file holds only the '
                                f'magic or is damaged at its start)') from exc
        self._summary = self._read_summary()
        if self._summary is None and not allow_truncated:
            raise McapReadError(
                f'{self.path}: no summary/index (file cut short, e.g. by SIGKILL or a full '
                f'disk); rewrite it with `ros2 run gear_dyn_ros recover {self.path}`')
        self._scan_channels()
        self.metadata = self._read_metadata()

    def _read_summary(self) -> Any:
        """The summary, or None when the file does not end with footer + magic."""
        size = self._size
        if size < 8 + 9 + _FOOTER_LEN + 8:
            return None
        self._f.seek(size - 8 - _FOOTER_LEN)
        tail = self._f.read(_FOOTER_LEN + 8)
        if tail[-8:] != MAGIC:
            return None
        opcode, length, start, offset_start, crc = struct.unpack('<BQQQI', tail[:_FOOTER_LEN])
        if opcode != 0x02 or length != 20 or start > size or offset_start > size:
            raise McapReadError(f'{self.path}: damaged footer')
        if start and crc:
            self._f.seek(start)
            body = self._f.read(size - 8 - 4 - start)
            if zlib.crc32(body) != crc:
                raise McapReadError(f'{self.path}: the summary section fails its CRC check '
                                    f'(damaged file; `recover` rewrites what is intact)')
        try:
            return self._reader.get_summary()
        except Exception as exc:  # noqa: B902
            raise McapReadError(f'{self.path}: damaged summary section: {exc!r}') from exc

    def _records(self, emit_chunks: bool = False) -> Iterator[Any]:
        """Records front to back, stopping quietly at a truncated or damaged tail."""
        self._f.seek(0)
        it = StreamReader(self._f, validate_crcs=True, emit_chunks=emit_chunks,
                          record_size_limit=RECORD_SIZE_LIMIT).records
        while True:
            try:
                rec = next(it)
            except StopIteration:
                return
            except Exception:  # noqa: B902 - truncated tail: keep what came before it
                return
            yield rec

    def _scan_channels(self) -> None:
        self.channels: Dict[int, Any] = {}
        self.schemas: Dict[int, Any] = {}
        if self._summary is not None:
            self.channels = dict(self._summary.channels)
            self.schemas = dict(self._summary.schemas)
            return
        for rec in self._records():
            if isinstance(rec, Channel):
                self.channels.setdefault(rec.id, rec)
            elif isinstance(rec, Schema):
                self.schemas.setdefault(rec.id, rec)

    def _read_metadata(self) -> Dict[str, Dict[str, str]]:
        out: Dict[str, Dict[str, str]] = {}
        records = (self._records(emit_chunks=True) if self._summary is None
                   else self._reader.iter_metadata())
        for rec in records:
            if isinstance(rec, Metadata):
                out[rec.name] = dict(rec.metadata)
        return out

    # -- plain views ------------------------------------------------------------------------
    @property
    def profile(self) -> str:
        return self.header.profile

    @property
    def topics(self) -> Dict[str, str]:
        """{topic: 'pkg/msg/Type'} ('' when the channel has no schema)."""
        out = {}
        for ch in self.channels.values():
            schema = self.schemas.get(ch.schema_id)
            name = schema.name if schema else ''
            try:
                name = schemas.normalize_type_name(name) if name else ''
            except SchemaError:
                pass
            out[ch.topic] = name
        return out

    def foreign_channels(self, topics: Optional[Sequence[str]] = None) -> List[str]:
        """Channels (of ``topics``, default all) that are not ROS 2 CDR with a ros2msg schema,
        each as "topic (encoding, schema encoding)"."""
        out = []
        for ch in self.channels.values():
            if topics is not None and ch.topic not in topics:
                continue
            schema = self.schemas.get(ch.schema_id)
            enc = schema.encoding if schema else '<no schema>'
            if ch.message_encoding != schemas.MESSAGE_ENCODING or enc != schemas.SCHEMA_ENCODING:
                out.append(f'{ch.topic} ({ch.message_encoding or "<none>"}, {enc or "<none>"})')
        return sorted(out)

    def require_ros2(self, topics: Optional[Sequence[str]] = None) -> None:
        """Raise :class:`McapReadError` unless every channel (of ``topics``) is cdr + ros2msg."""
        foreign = self.foreign_channels(topics)
        if foreign:
            more = f' and {len(foreign) - 3} more' if len(foreign) > 3 else ''
            raise McapReadError(
                f'{self.path}: profile {self.header.profile!r}; not ROS 2 CDR with ros2msg '
                f'schemas: {", ".join(foreign[:3])}{more}')

    @property
    def statistics(self) -> Any:
        return None if self._summary is None else self._summary.statistics

    @property
    def truncated(self) -> bool:
        return self._summary is None

    def qos(self, topic: str) -> List[schemas.Qos]:
        """Recorded offered QoS profiles of a topic (plain :class:`schemas.Qos`)."""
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
                if data[off] != 0x05 or off + 9 + length > len(data) or length < 22:
                    raise McapReadError(f'{self.path}: message index points outside a message '
                                        f'in the chunk at offset {ci.chunk_start_offset}')
                item = (log, ci.chunk_start_offset, off, cid, seq, pub,
                        data[off + 31:off + 9 + length])
                if next_start is None and not heap:
                    yield self._triple(item)
                else:
                    heapq.heappush(heap, item)
            while heap and (next_start is None or heap[0][0] <= next_start):
                yield self._triple(heapq.heappop(heap))

    def _triple(self, item: tuple) -> Tuple[Any, Any, Any]:
        log, _, _, cid, seq, pub, payload = item
        ch = self.channels[cid]
        return (self.schemas.get(ch.schema_id), ch,
                Message(channel_id=cid, log_time=log, data=payload, publish_time=pub,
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
            if opcode != 0x07 or channel != cid or nbytes % 16 or offset + nbytes > self._size:
                raise McapReadError(f'{self.path}: bad message index at offset {offset}')
            arr = np.frombuffer(self._f.read(nbytes), dtype='<u8').reshape(-1, 2)
            entries.extend(zip(arr[:, 0].tolist(), arr[:, 1].tolist(), [cid] * len(arr)))
        entries.sort()
        if ci.chunk_length > RECORD_SIZE_LIMIT:
            raise McapReadError(f'{self.path}: chunk at offset {ci.chunk_start_offset} claims '
                                f'{ci.chunk_length} bytes (damaged index)')
        self._f.seek(ci.chunk_start_offset)
        raw = self._f.read(ci.chunk_length)
        if len(raw) != ci.chunk_length or raw[0] != 0x06:
            raise McapReadError(f'{self.path}: bad chunk at offset {ci.chunk_start_offset}')
        _, _, _, _, size, crc, nlen = struct.unpack_from('<BQQQQII', raw, 0)
        comp = raw[41:41 + nlen].decode('utf-8', 'replace')
        o = 41 + nlen
        (rlen,) = struct.unpack_from('<Q', raw, o)
        records = raw[o + 8:o + 8 + rlen]
        if size > RECORD_SIZE_LIMIT:
            raise McapReadError(f'{self.path}: chunk at offset {ci.chunk_start_offset} claims '
                                f'{size} uncompressed bytes (damaged)')
        if comp == 'zstd':
            data = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
        elif comp == 'lz4':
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
        want = None if topics is None else set(topics)
        for rec in self._records():
            if isinstance(rec, Message):
                ch = self.channels.get(rec.channel_id)
                if ch is None or (want is not None and ch.topic not in want):
                    continue
                yield self.schemas.get(ch.schema_id), ch, rec

    def decoded(self, topics: Optional[Sequence[str]] = None
                ) -> Iterator[Tuple[str, int, Any]]:
        """(topic, log_time_ns, :class:`cdr.Message`) in log-time order, decoded with the
        schema stored in the file (no rclpy, no installed message packages needed)."""
        for schema, ch, msg in self.raw_messages(topics):
            if schema is None:
                raise McapReadError(f'{self.path}: channel {ch.topic} has no schema')
            try:
                dec = cdr.decoder_for(schema.name, _schema_text(schema))
                value = dec.decode(msg.data)
            except (CdrError, SchemaError) as exc:
                raise McapReadError(f'{self.path}: cannot decode a {schema.name} message on '
                                    f'{ch.topic}: {exc}') from exc
            yield ch.topic, msg.log_time, value

    messages = decoded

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
    def _clouds(self, topic: str) -> Optional[Dict[str, np.ndarray]]:
        """Every PointCloud2 of ``topic`` as concatenated, time-sorted columns; None if the
        topic holds another type (an older recording)."""
        if self.topics.get(topic) != POINTCLOUD2:
            return None
        parts: Dict[str, List[np.ndarray]] = {}
        for _, _, msg in self.raw_messages([topic]):
            try:
                cols = cloud_decode.decode(msg.data).columns()
            except CloudDecodeError as exc:
                raise McapReadError(f'{self.path}: undecodable PointCloud2 on {topic}: '
                                    f'{exc}') from exc
            for name, col in cols.items():
                parts.setdefault(name, []).append(col)
        out = {name: np.concatenate(cols) for name, cols in parts.items()}
        if 't' in out:
            order = np.argsort(out['t'], kind='stable')
            if np.any(order != np.arange(order.shape[0])):
                out = {name: col[order] for name, col in out.items()}
        return out

    def samples(self, topic: str = SAMPLES_TOPIC) -> SampleArrays:
        """All full-rate blocks (PointCloud2, or JointTrajectory in older files), concatenated
        and time-sorted."""
        cols = self._clouds(topic)
        if cols is not None:
            return _block_arrays(self.path, topic, cols)
        ts, vals = [], []
        names: Tuple[str, ...] = ()
        for schema, _, msg in self.raw_messages([topic]):
            try:
                names, t_ns, v = decode_joint_trajectory(msg.data)
            except (_Irregular, struct.error, ValueError):
                m = self._decode(schema, msg, topic)
                try:
                    names, t_ns, v = _trajectory_values(m)
                except (AttributeError, TypeError, ValueError) as exc:
                    raise McapReadError(f'{self.path}: {topic} is not a JointTrajectory '
                                        f'stream: {exc}') from exc
            if t_ns.shape[0]:
                ts.append(t_ns)
                vals.append(v)
        k = len(names) if names else len(contract.JOINT_NAMES)
        if ts:
            if len({v.shape[2] for v in vals}) != 1:
                raise McapReadError(f'{self.path}: {topic} blocks differ in joint count')
            t_ns = np.concatenate(ts)
            v = np.concatenate(vals, axis=1)
            order = np.argsort(t_ns, kind='stable')
            if np.any(order != np.arange(order.shape[0])):
                t_ns, v = t_ns[order], v[:, order]
        else:
            t_ns, v = np.empty(0, dtype=np.int64), np.empty((4, 0, k))
        t = t_ns * 1e-9
        if v.shape[2] == 0:
            raise McapReadError(f'{self.path}: {topic} blocks name no joints')
        return SampleArrays(t=t, delta=v[0, :, 0].copy(), delta_dot=v[1, :, 0].copy(),
                            delta_ddot=v[2, :, 0].copy(), mesh_force=v[3, :, 0].copy(),
                            positions=v[0], velocities=v[1], accelerations=v[2], effort=v[3],
                            joint_names=names)

    def poincare(self, topic: str = POINCARE_TOPIC) -> PoincareArrays:
        """Section points: PointCloud2 (t, delta, delta_dot, mesh_force), or in older files a
        PointStamped stream (x = delta, y = delta_dot, z = F_n)."""
        cols = self._clouds(topic)
        if cols is not None:
            n = len(cols.get('t', ()))
            get = (lambda k: cols[k] if k in cols else np.full(n, np.nan))
            if n and 't' not in cols:
                raise McapReadError(f'{self.path}: {topic} clouds have no t field')
            return PoincareArrays(t=get('t') if n else np.empty(0), delta=get('delta'),
                                  delta_dot=get('delta_dot'), mesh_force=get('mesh_force'))
        rows = []
        for schema, _, msg in self.raw_messages([topic]):
            try:
                body = _le_body(msg.data)
                stamp, _, o = _header(body)
                o = (o + 7) & ~7
                x, y, z = _XYZ.unpack_from(body, o)
            except (_Irregular, struct.error, UnicodeDecodeError):
                m = self._decode(schema, msg, topic)
                stamp = cdr.stamp_ns(m.header.stamp)
                x, y, z = m.point.x, m.point.y, m.point.z
            rows.append((stamp, x, y, z))
        a = np.array(rows, dtype=np.float64).reshape(-1, 4)
        ns = np.array([r[0] for r in rows], dtype=np.int64)
        order = np.argsort(ns, kind='stable')
        a = a[order]
        return PoincareArrays(t=ns[order] * 1e-9, delta=a[:, 1].copy(),
                              delta_dot=a[:, 2].copy(), mesh_force=a[:, 3].copy())

    def daq(self) -> DaqArrays:
        """The DAQ channels: the one ~/daq cloud, or the per-sensor clouds of older files
        (~/daq/pinion_accel accel_x -> pinion_accel_x ...); empty when none was recorded."""
        if DAQ_TOPIC in self.topics:
            cols = self._clouds(DAQ_TOPIC) or {}
            sources = [('', cols)]
        else:
            sources = [(prefix, self._clouds(topic) or {})
                       for topic, prefix in OLD_DAQ_TOPICS.items() if topic in self.topics]
        t: Optional[np.ndarray] = None
        channels: Dict[str, np.ndarray] = {}
        for prefix, cols in sources:
            if not cols:
                continue
            if 't' not in cols:
                raise McapReadError(f'{self.path}: DAQ clouds without a t field')
            if t is None:
                t = cols['t']
            elif not np.array_equal(t, cols['t']):
                raise McapReadError(f'{self.path}: the DAQ clouds disagree in their times')
            channels.update({prefix + k: v for k, v in cols.items() if k != 't'})
        return DaqArrays(t=np.empty(0) if t is None else t, channels=channels)

    def events(self, topic: Optional[str] = None) -> EventArrays:
        """Contact events: the ~/events PointCloud2 (codes turned into names), or in older
        files ~/impacts (DiagnosticArray, one status per event, values contract.EVENT_KEYS)."""
        if topic is None:
            topic = EVENTS_TOPIC if EVENTS_TOPIC in self.topics else IMPACTS_TOPIC
        cols = self._clouds(topic)
        if cols is not None:
            return _event_arrays(self.path, topic, cols)
        t, kind, chan, vel, pos, dl = [], [], [], [], [], []
        for schema, _, msg in self.raw_messages([topic]):
            try:
                stamp, statuses = decode_diagnostic_array(msg.data)
            except (_Irregular, struct.error, UnicodeDecodeError, ValueError):
                try:
                    stamp, statuses = _diagnostics_generic(msg.data, _schema_text(schema))
                except (CdrError, SchemaError, AttributeError) as exc:
                    raise McapReadError(f'{self.path}: undecodable message on {topic}: '
                                        f'{exc}') from exc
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

    def parameter_changes(self, node: Optional[str] = '/' + contract.NODE_NAME
                          ) -> List[Tuple[float, Dict[str, Any]]]:
        """[(t_s, {name: value})] from /parameter_events (changed and new parameters)."""
        out = []
        if PARAMETER_EVENTS not in self.topics:
            return out
        for _, _, msg in self.decoded([PARAMETER_EVENTS]):
            try:
                if node is not None and msg.node != node:
                    continue
                values = {p.name: cdr.parameter_value(p.value)
                          for p in list(msg.new_parameters) + list(msg.changed_parameters)}
                stamp = cdr.stamp_ns(msg.stamp)
            except AttributeError as exc:
                raise McapReadError(f'{self.path}: {PARAMETER_EVENTS} holds something other '
                                    f'than rcl_interfaces/msg/ParameterEvent') from exc
            if values:
                out.append((stamp * 1e-9, values))
        out.sort(key=lambda item: item[0])
        return out

    def _decode(self, schema: Any, msg: Any, topic: str) -> Any:
        try:
            return cdr.decoder_for(schema.name, _schema_text(schema)).decode(msg.data)
        except (CdrError, SchemaError, AttributeError) as exc:
            raise McapReadError(f'{self.path}: undecodable message on {topic}: {exc}') from exc

    # -- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> 'RunReader':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _block_arrays(path: str, topic: str, c: Dict[str, np.ndarray]) -> SampleArrays:
    """BLOCK_LAYOUT columns -> SampleArrays (positions etc. in contract.JOINT_NAMES order)."""
    if not c:
        z = np.empty(0)
        e = np.empty((0, len(contract.JOINT_NAMES)))
        return SampleArrays(t=z, delta=z, delta_dot=z, delta_ddot=z, mesh_force=z,
                            positions=e, velocities=e, accelerations=e, effort=e,
                            joint_names=contract.JOINT_NAMES)
    axes = ('x1', 'y1', 'z1', 'x2', 'y2', 'z2')
    try:
        pos = np.column_stack([c['delta']] + [c[a] for a in axes])
        vel = np.column_stack([c['delta_dot']] + [c[a + '_dot'] for a in axes])
        acc = np.column_stack([c['delta_ddot']] + [c[a + '_ddot'] for a in axes])
        t, force = c['t'], c['mesh_force']
    except KeyError as exc:
        raise McapReadError(f'{path}: {topic} clouds lack the block field {exc}') from exc
    effort = np.full(pos.shape, np.nan)
    effort[:, 0] = force
    return SampleArrays(t=t, delta=pos[:, 0].copy(), delta_dot=vel[:, 0].copy(),
                        delta_ddot=acc[:, 0].copy(), mesh_force=force, positions=pos,
                        velocities=vel, accelerations=acc, effort=effort,
                        joint_names=contract.JOINT_NAMES)


def _event_arrays(path: str, topic: str, c: Dict[str, np.ndarray]) -> EventArrays:
    """EVENT_LAYOUT columns -> EventArrays with kind and channel names."""
    if not c:
        z = np.empty(0)
        return EventArrays(t=z, kind=np.array([], dtype=str), channel=np.array([], dtype=str),
                           velocity=z, position=z, delta=z)
    try:
        kinds = np.array(KIND_NAMES + ('',), dtype=object)
        chans = np.array(CHANNEL_NAMES + ('',), dtype=object)
        k = np.minimum(c['kind'].astype(np.int64), len(KIND_NAMES))
        ch = np.minimum(c['channel'].astype(np.int64), len(CHANNEL_NAMES))
        return EventArrays(t=c['t'], kind=kinds[k].astype(str), channel=chans[ch].astype(str),
                           velocity=c['velocity'], position=c['position'], delta=c['delta'])
    except KeyError as exc:
        raise McapReadError(f'{path}: {topic} clouds lack the event field {exc}') from exc


def _float(v: Optional[str], default: float = float('nan')) -> float:
    if v is None or v == '':
        return default
    try:
        return float(v)
    except ValueError:
        return default
