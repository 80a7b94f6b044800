"""What a recording's summary section will say, kept as the file grows, and its bytes at close.

Why a spool: a day at the node's rate closes hundreds of thousands of chunks, and mcap's own
writers keep every chunk index in RAM until the file is closed.  Here each chunk's index
record is serialised at once into a spool (RAM up to :data:`SPOOL_RAM`, then an unlinked
temporary file next to the recording) and streamed into the summary at close, so the
recorder's memory stays bounded however long it runs.  Only what reached the file is counted:
the recorder calls :meth:`Summary.add_chunk` after the chunk's bytes were written.

The summary follows the MCAP spec: schema, channel, statistics, chunk index and metadata
index groups, one summary offset per group, then the footer (with the CRC of everything from
the summary start up to the CRC field) and the closing magic.
"""

from __future__ import annotations

import struct
import tempfile
from typing import Any, Dict, Iterable, Iterator, List, Optional
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, MetadataIndex, Schema,
                          Statistics, SummaryOffset)

MAGIC = b'\x89MCAP0\r\n'
SPOOL_RAM = 1 << 20          # chunk index bytes kept in RAM before the spool moves to disk


def record_bytes(record: Any) -> bytes:
    """One ``mcap.records`` record, serialised."""
    rb = RecordBuilder()
    record.write(rb)
    return rb.end()


DATA_END = record_bytes(DataEnd(data_section_crc=0))


class Summary:
    """Schemas, channels, per-channel counts, chunk indexes and metadata indexes of one file.

    ``spool_dir`` is where the chunk index spool goes once it outgrows RAM (None: the system's
    temporary folder, for a recording into a caller's stream)."""

    def __init__(self, spool_dir: Optional[str]) -> None:
        self.schemas: List[Schema] = []
        self.channels: List[Channel] = []
        self.counts: Dict[int, int] = {}            # durable per-channel counts
        self.metadata_indexes: List[MetadataIndex] = []
        self.messages = 0                           # messages inside complete chunks
        self.chunk_count = 0
        self.t_min: Optional[int] = None
        self.t_max = 0
        self._spool: Any = tempfile.SpooledTemporaryFile(max_size=SPOOL_RAM, dir=spool_dir)
        self._spool_good = 0                        # bytes of complete records in the spool

    def add_schema(self, schema: Schema) -> None:
        self.schemas.append(schema)

    def add_channel(self, channel: Channel) -> None:
        self.channels.append(channel)
        self.counts[channel.id] = 0

    def add_metadata(self, index: MetadataIndex) -> None:
        self.metadata_indexes.append(index)

    def add_chunk(self, index: ChunkIndex, counts: Dict[int, int], messages: int) -> None:
        """Count a chunk that reached the file; an OSError (the spool's disk is full) leaves
        the summary as it was."""
        self._spool.write(record_bytes(index))
        self._spool_good = self._spool.tell()
        self.chunk_count += 1
        for cid, n in counts.items():
            self.counts[cid] += n
        self.messages += messages
        c_min, c_max = index.message_start_time, index.message_end_time
        self.t_min = c_min if self.t_min is None else min(self.t_min, c_min)
        self.t_max = max(self.t_max, c_max)

    def parts(self, summary_start: int) -> Iterator[bytes]:
        """Summary groups, summary offsets, footer and magic, as byte blocks in file order."""
        offsets = []
        pos = summary_start
        crc = 0

        def group(opcode: int, blocks: Iterable[bytes]) -> Iterator[bytes]:
            nonlocal pos, crc
            start = pos
            for block in blocks:
                crc = zlib.crc32(block, crc)
                pos += len(block)
                yield block
            if pos > start:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=start,
                                             group_length=pos - start))

        yield from group(Opcode.SCHEMA, map(record_bytes, self.schemas))
        yield from group(Opcode.CHANNEL, map(record_bytes, self.channels))
        yield from group(Opcode.STATISTICS, [record_bytes(self.statistics())])
        yield from group(Opcode.CHUNK_INDEX, self._spooled_indexes())
        yield from group(Opcode.METADATA_INDEX, map(record_bytes, self.metadata_indexes))
        offset_start = pos
        tail = b''.join(record_bytes(o) for o in offsets)
        crc = zlib.crc32(tail, crc)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start, offset_start),
                         crc)
        yield tail + record_bytes(Footer(summary_start=summary_start,
                                         summary_offset_start=offset_start,
                                         summary_crc=crc)) + MAGIC

    def statistics(self) -> Statistics:
        return Statistics(
            message_count=self.messages, schema_count=len(self.schemas),
            channel_count=len(self.channels), attachment_count=0,
            metadata_count=len(self.metadata_indexes), chunk_count=self.chunk_count,
            message_start_time=self.t_min or 0, message_end_time=self.t_max,
            channel_message_counts={c: n for c, n in self.counts.items()})

    def _spooled_indexes(self) -> Iterator[bytes]:
        """The serialised ChunkIndex records, in blocks (bounded memory)."""
        self._spool.flush()
        self._spool.seek(0)
        left = self._spool_good
        while left > 0:
            block = self._spool.read(min(left, 1 << 20))
            if not block:
                raise OSError('chunk index spool ended early')
            left -= len(block)
            yield block
        self._spool.seek(self._spool_good)

    def close(self) -> None:
        self._spool.close()
