"""One MCAP chunk and its message indexes, as bytes, from the recorder's open chunk buffer.

Why by hand: the recorder appends every message record straight into one ``bytearray`` and
keeps each channel's message index as an ``array('Q')`` of (log time, offset) pairs, so
closing a chunk costs one CRC, one compression and one ``tobytes()`` per channel, with no
record object per message.  The record layouts are the MCAP spec's (chunk: start and end
time, uncompressed size and CRC, compression name, records; message index: channel and the
pair array); the chunk index the summary will hold is the ``mcap`` package's own record.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass
import struct
from typing import Callable, Dict, Optional
import zlib

import lz4.frame
from mcap.opcode import Opcode
from mcap.records import ChunkIndex
import zstandard

from ..contract.records import COMPRESSIONS  # noqa: F401 (the writer's import)

_CHUNK_HEAD = struct.Struct('<BQQQQI')          # opcode, length, start, end, size, crc
_INDEX_HEAD = struct.Struct('<BQHI')            # opcode, length, channel, array bytes

Compressor = Optional[Callable[[bytes], bytes]]


@dataclass
class EncodedChunk:
    """A closed chunk, ready to be written at ``index.chunk_start_offset``."""

    data: bytes                 # the chunk record followed by its message index records
    index: ChunkIndex           # the summary's record of this chunk


def compressor(kind: str, zstd_level: int) -> Compressor:
    """The compress function of one of :data:`COMPRESSIONS` (None for 'none')."""
    if kind == 'zstd':
        return zstandard.ZstdCompressor(level=zstd_level).compress
    if kind == 'lz4':
        return lz4.frame.compress
    return None


def encode_chunk(data: bytearray, index: Dict[int, array], compression: str,
                 compress: Compressor, chunk_start: int) -> EncodedChunk:
    """Message records ``data`` and the per-channel (log time, offset) pairs ``index`` (none
    empty) -> the chunk and its message indexes as written at file offset ``chunk_start``."""
    c_min = min(min(arr[0::2]) for arr in index.values())
    c_max = max(max(arr[0::2]) for arr in index.values())
    crc = zlib.crc32(data)
    packed = compress(data) if compress else data
    name = b'' if compression == 'none' else compression.encode()
    body_len = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(packed)
    head = _CHUNK_HEAD.pack(Opcode.CHUNK, body_len, c_min, c_max, len(data),
                            crc)
    chunk = b''.join((head, struct.pack('<I', len(name)), name,
                      struct.pack('<Q', len(packed)), packed))
    index_start = chunk_start + len(chunk)
    parts = []
    offsets = {}
    pos = index_start
    for cid in sorted(index):
        arr = index[cid]
        raw = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + 8 * len(arr), cid,
                               8 * len(arr)) + arr.tobytes()
        offsets[cid] = pos
        pos += len(raw)
        parts.append(raw)
    indexes = b''.join(parts)
    record = ChunkIndex(message_start_time=c_min, message_end_time=c_max,
                        chunk_start_offset=chunk_start, chunk_length=len(chunk),
                        message_index_offsets=offsets, message_index_length=len(indexes),
                        compression=name.decode(), compressed_size=len(packed),
                        uncompressed_size=len(data))
    return EncodedChunk(data=chunk + indexes, index=record)
