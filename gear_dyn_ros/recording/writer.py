"""McapRecorder: an in-process sink that writes the node's published CDR bytes to MCAP.

Why a writer of our own instead of ``mcap.writer.Writer``: the recorder must (a) keep the file
valid when the disk fills up (truncate back to the last complete chunk and try to finish the
summary there), (b) count in the summary only what reached the file, (c) put schemas and
channels at top level, flushed at once, so a file cut by SIGKILL is self-describing up to its
last chunk, (d) cost little per message at 51.2 kHz, and (e) hold bounded memory however long
it runs, where mcap's own writers keep every chunk index in RAM until the file is closed.

This module is the recorder's state and its lock, the flush thread and what happens on a
failure; the bytes are built elsewhere: :mod:`.chunks` (a chunk and its message indexes),
:mod:`.summary` (the spooled chunk indexes, statistics, summary and footer) and
:mod:`.targets` (a created file or a caller's stream: write, fsync, cut back).

Layout follows rosbag2's MCAP storage in Jazzy: profile ``ros2``, schema ``pkg/msg/Type`` in
``ros2msg``, message encoding ``cdr``, channel metadata ``offered_qos_profiles`` and
``topic_type_hash``; no ``rosbag2`` metadata record (Jazzy would read it as version 8).
"""

from __future__ import annotations

from array import array
import os
import struct
import threading
import time
from typing import Any, BinaryIO, Callable, Dict, Optional, Sequence, Union

from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Header, Metadata, MetadataIndex, Schema

from . import schemas
from .chunks import COMPRESSIONS, compressor, encode_chunk
from .errors import RecorderError
from .summary import DATA_END, MAGIC, Summary
from .targets import FileTarget, resolve_record_path, StreamTarget
from .type_description import type_hash
from .. import contract

LIBRARY = 'gear_dyn_ros recorder (MCAP, rosbag2 ros2 profile)'

_MSG_HEAD = struct.Struct('<BQHIQQ')            # opcode, length, channel, sequence, log, pub
_monotonic = time.monotonic


class McapRecorder:
    """Write-only MCAP file fed by the node's sink calls; thread safe; close() is idempotent.

    ``target`` is a path (a folder gets a timestamped name; the file must not exist yet) or
    any writable binary stream, which the recorder writes but does not close.
    ``recorder(topic, type_name, qos, data, stamp_ns)`` appends one message (log and publish
    time = ``stamp_ns``, the simulation time).  Chunks close when they exceed ``chunk_size``
    bytes or when their oldest message is ``flush_interval`` s (wall) old; a background thread
    enforces the interval while no messages arrive and fsyncs what was written.  Parameter
    changes arrive like every other message, as ParameterEvent CDR on ``/parameter_events``
    (``parameter_node`` names the node whose events these are, for the caller's use).
    """

    def __init__(self, target: Union[str, os.PathLike, BinaryIO], compression: str = 'zstd',
                 flush_interval: float = 1.0, chunk_size: int = 1 << 20,
                 on_error: Optional[Callable[[str], None]] = None, fsync: bool = True,
                 parameter_node: str = '/' + contract.NODE_NAME, zstd_level: int = 1) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {COMPRESSIONS}, got {compression!r}')
        if not flush_interval > 0.0:
            raise ValueError('flush_interval must be > 0 s')
        is_path = isinstance(target, (str, os.PathLike))
        self.path = (resolve_record_path(os.fspath(target)) if is_path
                     else str(getattr(target, 'name', '<stream>')))
        self.compression = compression
        self.flush_interval = float(flush_interval)
        self.chunk_size = int(chunk_size)
        self.parameter_node = parameter_node
        self._on_error = on_error
        self._fsync = fsync
        self._lock = threading.Lock()
        self._compress = compressor(compression, zstd_level)
        self._error: Optional[str] = None
        self._closed = False

        self._schemas: Dict[str, int] = {}          # type name -> schema id
        self._channels: Dict[str, int] = {}         # topic -> channel id
        self._state: Dict[str, list] = {}         # topic -> [channel id, seq, index]
        self._dead = False                          # closed or failed: drop messages
        self._summary: Optional[Summary] = None
        self._new_chunk()

        try:
            self._out: Any = FileTarget(self.path) if is_path else StreamTarget(target)
        except OSError as exc:
            raise RecorderError(exc.errno, f'cannot create recording {self.path}: '
                                f'{exc.strerror or exc}') from exc
        spool_dir = os.path.dirname(os.path.abspath(self.path)) if is_path else None
        self._summary = Summary(spool_dir)
        self._good = 0                              # end of the last complete record group
        self._unsynced = False
        try:
            rb = RecordBuilder()
            Header(profile=schemas.PROFILE, library=LIBRARY).write(rb)
            self._emit(MAGIC + rb.end())
        except OSError as exc:
            self._close_file()
            raise RecorderError(exc.errno, f'cannot write recording {self.path}: {exc}') from exc
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._flusher, name='mcap-flush', daemon=True)
        self._thread.start()

    # -- state ------------------------------------------------------------------------------
    @property
    def error(self) -> Optional[str]:
        """Why recording stopped early (None while healthy)."""
        return self._error

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def active(self) -> bool:
        return not self._closed and self._error is None

    @property
    def message_count(self) -> int:
        """Messages accepted so far (some may still sit in the open chunk)."""
        return self._summary.messages + self._chunk_msgs

    @property
    def durable_count(self) -> int:
        """Messages inside complete chunks already handed to the OS."""
        return self._summary.messages

    @property
    def chunk_count(self) -> int:
        """Complete chunks already handed to the OS."""
        return self._summary.chunk_count

    @property
    def bytes_written(self) -> int:
        return self._good

    # -- schema / channel / metadata ---------------------------------------------------------
    def add_channel(self, topic: str, type_name: str, qos: Any = None) -> int:
        """Declare a topic (schema from the installed .msg files); returns the channel id."""
        with self._lock:
            cid = self._channels.get(topic)
            if cid is not None:
                return cid
            errors = self._add_channel_locked(topic, type_name, qos)
        self._report(errors)
        return self._channels.get(topic, 0)

    def _add_channel_locked(self, topic: str, type_name: str, qos: Any) -> Optional[str]:
        if not self.active:
            return None
        type_name = schemas.normalize_type_name(type_name)
        rb = RecordBuilder()
        sid = self._schemas.get(type_name)
        if sid is None:
            sid = len(self._summary.schemas) + 1
            schema = Schema(id=sid, name=type_name, encoding=schemas.SCHEMA_ENCODING,
                            data=schemas.message_definition(type_name).encode('utf-8'))
            schema.write(rb)
            self._schemas[type_name] = sid
            self._summary.add_schema(schema)
        cid = len(self._summary.channels) + 1
        profiles = [] if qos is None else (list(qos) if isinstance(qos, (list, tuple))
                                           else [qos])
        channel = Channel(id=cid, schema_id=sid, topic=topic,
                          message_encoding=schemas.MESSAGE_ENCODING,
                          metadata={'offered_qos_profiles': schemas.qos_to_yaml(profiles),
                                    'topic_type_hash': type_hash(type_name)})
        channel.write(rb)
        self._channels[topic] = cid
        self._summary.add_channel(channel)
        self._state[topic] = [cid, 0, array('Q')]
        return self._emit_or_fail(rb.end())

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """An MCAP metadata record (string -> string), indexed in the summary."""
        with self._lock:
            if not self.active:
                return
            rb = RecordBuilder()
            Metadata(name=name, metadata={str(k): str(v) for k, v in data.items()}).write(rb)
            raw = rb.end()
            offset = self._good
            errors = self._emit_or_fail(raw)
            if errors is None:
                self._summary.add_metadata(
                    MetadataIndex(offset=offset, length=len(raw), name=name))
        self._report(errors)

    # -- messages ---------------------------------------------------------------------------
    def write(self, topic: str, type_name: str, qos: Any, data: bytes, stamp_ns: int) -> None:
        """Append one already-serialized message (the exact published CDR bytes)."""
        self.write_many(topic, type_name, qos, (data,), (stamp_ns,))

    __call__ = write

    def write_many(self, topic: str, type_name: str, qos: Any, datas: Sequence[bytes],
                   stamps_ns: Sequence[int]) -> None:
        """Append many messages of one topic (one lock and lookup for the whole batch)."""
        errors = None
        pack = _MSG_HEAD.pack
        limit = self.chunk_size
        with self._lock:
            if self._dead:
                return
            st = self._state.get(topic)
            if st is None:
                errors = self._add_channel_locked(topic, type_name, qos)
                st = self._state.get(topic)
            if st is not None:
                cid = st[0]
                buf, idx, n = self._buf, st[2], 0
                for data, stamp in zip(datas, stamps_ns):
                    stamp = int(stamp)
                    if stamp < 0:
                        stamp = 0
                    idx.append(stamp)
                    idx.append(len(buf))
                    st[1] += 1
                    buf += pack(5, 22 + len(data), cid, st[1] & 0xFFFFFFFF, stamp, stamp)
                    buf += data
                    n += 1
                    if len(buf) >= limit:
                        self._chunk_msgs += n
                        n = 0
                        errors = self._write_chunk() or errors
                        if self._dead:
                            break
                        buf, idx = self._buf, st[2]
                self._chunk_msgs += n
                if (not self._dead and self._chunk_msgs
                        and _monotonic() - self._chunk_opened >= self.flush_interval):
                    errors = self._write_chunk() or errors
        self._report(errors)

    # -- flushing ---------------------------------------------------------------------------
    def flush(self, fsync: bool = False) -> None:
        """Close the open chunk now (and fsync if asked)."""
        with self._lock:
            errors = self._write_chunk() if self.active else None
            if errors is None and fsync and self.active:
                errors = self._sync()
        self._report(errors)

    def close(self) -> None:
        """Write the last chunk, the summary (schemas, channels, statistics, indexes), footer."""
        with self._lock:
            if self._closed:
                return
            errors = None
            if self._error is None:
                errors = self._write_chunk()
                if errors is None:
                    errors = self._finish()
            self._closed = True
            self._dead = True
            self._close_file()
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._report(errors)

    def __enter__(self) -> 'McapRecorder':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- internals --------------------------------------------------------------------------
    def _new_chunk(self) -> None:
        self._buf = bytearray()
        for st in self._state.values():
            if st[2]:
                st[2] = array('Q')
        self._chunk_msgs = 0
        self._chunk_opened = _monotonic()

    def _flusher(self) -> None:
        tick = max(0.02, min(0.5, self.flush_interval / 4.0))
        last_sync = time.monotonic()
        while not self._stop.wait(tick):
            errors = None
            with self._lock:
                if not self.active:
                    return
                if (self._chunk_msgs
                        and _monotonic() - self._chunk_opened >= self.flush_interval):
                    errors = self._write_chunk()
                if (errors is None and self._unsynced
                        and time.monotonic() - last_sync >= self.flush_interval):
                    errors = self._sync()
                    last_sync = time.monotonic()
            self._report(errors)

    def _emit(self, raw: bytes) -> None:
        self._out.write(raw)
        self._good += len(raw)
        self._unsynced = True

    def _emit_or_fail(self, raw: bytes) -> Optional[str]:
        try:
            self._emit(raw)
        except OSError as exc:
            return self._fail(exc)
        return None

    def _sync(self) -> Optional[str]:
        if not self._fsync:
            self._unsynced = False
            return None
        try:
            self._out.sync()
        except OSError as exc:
            return self._fail(exc)
        self._unsynced = False
        return None

    def _write_chunk(self) -> Optional[str]:
        if not self._chunk_msgs:
            return None
        index = {st[0]: st[2] for st in self._state.values() if st[2]}
        chunk_start = self._good
        chunk = encode_chunk(self._buf, index, self.compression, self._compress, chunk_start)
        errors = self._emit_or_fail(chunk.data)
        if errors is not None:
            return errors
        try:
            self._summary.add_chunk(chunk.index,
                                    {cid: len(arr) // 2 for cid, arr in index.items()},
                                    self._chunk_msgs)
        except OSError as exc:             # the spool's disk is full: drop this chunk too
            self._good = chunk_start
            return self._fail(exc)
        self._new_chunk()
        return None

    def _write_summary(self) -> None:
        self._out.write(DATA_END)
        for block in self._summary.parts(self._good + len(DATA_END)):
            self._out.write(block)

    def _finish(self) -> Optional[str]:
        try:
            self._write_summary()
            if self._fsync:
                self._out.sync()
        except OSError as exc:
            return self._fail(exc)
        return None

    def _fail(self, exc: OSError) -> str:
        """Stop recording; cut the file back to its last complete chunk and try to finish it."""
        msg = (f'recording to {self.path} stopped: {exc.strerror or exc} '
               f'(errno {exc.errno}); {self._summary.messages} messages kept')
        self._error = msg
        self._dead = True
        self._new_chunk()
        try:
            self._out.cut(self._good)
            finished = self._finish_after_failure()
        except OSError:
            finished = False
        if not finished:
            msg += '; the file has no summary: run `recover` on it'
            self._error = msg
        return msg

    def _finish_after_failure(self) -> bool:
        try:
            self._write_summary()
        except OSError:
            try:
                self._out.cut(self._good)
            except OSError:
                pass
            return False
        return True

    def _close_file(self) -> None:
        try:
            self._out.close()
        except OSError:
            pass
        if self._summary is not None:
            self._summary.close()

    def _report(self, errors: Optional[str]) -> None:
        if errors is not None and self._on_error is not None:
            try:
                self._on_error(errors)
            except Exception:  # noqa: B902 - a failing logger must not break the node
                pass
