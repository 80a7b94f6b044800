"""McapFile: one MCAP file opened for reading, checked, and its messages in log-time order.

Why not just ``mcap.reader``: a recording may be cut by SIGKILL or a full disk, or damaged, and
the caller must get one line that says so (:class:`McapReadError`), never a traceback from deep
inside the library.  Reading in log-time order goes through the message indexes with a reader
of our own: only the wanted records are parsed and chunks without a wanted channel are not even
read, which is what makes one topic of a long run cheap.

This module knows MCAP only; what the messages mean is :mod:`.reader`'s business.
"""

from __future__ import annotations

import heapq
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

from .errors import McapReadError

MAGIC = b'\x89MCAP0\r\n'
RECORD_SIZE_LIMIT = 1 << 30         # a length field beyond this is damage, not data
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4
_MSG_FIELDS = struct.Struct('<HIQQ')


class McapFile:
    """Read-only MCAP file: header, schemas, channels, metadata, statistics and messages.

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
    def statistics(self) -> Any:
        return None if self._summary is None else self._summary.statistics

    @property
    def truncated(self) -> bool:
        return self._summary is None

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

    def count(self, topic: str) -> int:
        """Messages on a topic (from the statistics when the summary exists)."""
        stats = self.statistics
        if stats is not None:
            for cid, ch in self.channels.items():
                if ch.topic == topic:
                    return int(stats.channel_message_counts.get(cid, 0))
            return 0
        return sum(1 for _ in self.raw_messages([topic]))

    # -- lifetime ---------------------------------------------------------------------------
    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> 'McapFile':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
