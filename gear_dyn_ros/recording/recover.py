"""Rewrite a cut or damaged MCAP file into a complete, indexed one, in one streaming pass.

Why a framing walk of our own: a file left by SIGKILL (or a full disk) ends inside a chunk and
has no summary, and the ``mcap`` readers stop or raise there.  Every MCAP record is
``opcode(1) length(8) body``, so walking the lengths finds every complete record; chunks whose
CRC or compression is broken are skipped and counted, everything else goes straight into
``mcap.writer.Writer`` (chunked, compressed, with summary and indexes) as it is read, so memory
stays bounded by one record whatever the file's size.  As ``mcap recover`` (Go) does, the
input's profile and library are kept, records of unknown private opcodes are skipped, and
messages whose channel never appeared are dropped and counted.

    ros2 run gear_dyn_ros recover BROKEN.mcap [-o OUT.mcap] [--compression zstd|lz4|none]
"""

from __future__ import annotations

from dataclasses import dataclass, field
import io
import os
import struct
import tempfile
from typing import BinaryIO, Dict, Iterator, List, Optional, Tuple
import zlib

import lz4.frame
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer
import zstandard

from .errors import RecordingError

MAGIC = b'\x89MCAP0\r\n'
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
RECORD_LIMIT = 256 << 20        # a larger record (or chunk content) is taken as damage
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_ATTACHMENT, _METADATA, _DATA_END = 0x09, 0x0C, 0x0F
_RECORD_HEAD = struct.Struct('<BQ')


@dataclass
class RecoveryReport:
    """What :func:`recover` found and kept."""

    source: str
    output: str = ''
    ok: bool = False
    complete_input: bool = False     # the input already had footer + magic
    profile: str = ''                # the input's profile, kept in the output
    messages: int = 0                # messages written to the output
    schemas: int = 0
    channels: int = 0
    chunks: int = 0                  # complete, valid chunks read
    damaged_chunks: int = 0          # chunks skipped (CRC / decompression failure)
    damaged_records: int = 0         # other records skipped (malformed body, too large)
    dropped_messages: int = 0        # messages whose channel record was missing
    metadata: int = 0
    attachments: int = 0
    lost_tail_bytes: int = 0         # bytes after the last complete record
    per_topic: Dict[str, int] = field(default_factory=dict)
    error: str = ''

    @property
    def saved(self) -> int:
        """Records of content written (a header alone saves nothing)."""
        return (self.messages + self.metadata + self.attachments + self.schemas
                + self.channels)

    def summary(self) -> str:
        if not self.ok:
            return f'recover: {self.source}: {self.error}'
        topics = ', '.join(f'{t}: {n}' for t, n in sorted(self.per_topic.items()))
        state = 'was complete' if self.complete_input else 'was truncated'
        dropped = (f', {self.dropped_messages} messages without channel dropped'
                   if self.dropped_messages else '')
        return (f'recover: saved {self.messages} messages from {self.source} ({state}; '
                f'{self.chunks} chunks ok, {self.damaged_chunks} damaged, '
                f'{self.lost_tail_bytes} trailing bytes dropped{dropped}) -> {self.output}'
                + (f'\n  {topics}' if topics else ''))


class _NotRecoverable(RecordingError):
    """The input cannot be read at all (one line for the user)."""


def default_output(path: str) -> str:
    root, ext = os.path.splitext(path)
    return f'{root}.recovered{ext or ".mcap"}'


def recover(path: str, output: Optional[str] = None, compression: str = 'zstd',
            overwrite: bool = False) -> RecoveryReport:
    """Scan ``path`` and write every intact record to ``output``; never raises on bad input
    and never writes to ``path`` (the output goes to a temporary file renamed at the end)."""
    report = RecoveryReport(source=path, output=output or default_output(path))
    report.error = _refusal(path, report.output, compression, overwrite)
    if report.error:
        return report
    out_dir = os.path.dirname(os.path.abspath(report.output))
    try:
        fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(report.output) + '.',
                                   suffix='.part', dir=out_dir)
    except OSError as exc:
        report.error = f'cannot write in {out_dir}: {exc.strerror or exc}'
        return report
    try:
        with open(path, 'rb') as src, os.fdopen(fd, 'wb') as dst:
            _rewrite(src, dst, COMPRESSIONS[compression], report)
        if not report.saved:
            raise _NotRecoverable('nothing to save: the file holds no complete schema, '
                                  'channel, message, metadata or attachment record')
        os.replace(tmp, report.output)
    except _NotRecoverable as exc:
        report.error = str(exc)
    except OSError as exc:
        report.error = f'cannot write {report.output}: {exc.strerror or exc}'
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    report.ok = not report.error
    return report


# -- the steps ------------------------------------------------------------------------------

def _same_file(a: str, b: str) -> bool:
    """True when both names reach one file (symlinks, hard links, ./ and ../ alike)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _refusal(path: str, output: str, compression: str, overwrite: bool) -> str:
    """Why the arguments cannot be used ('' when they can); checked before anything is
    opened for writing."""
    if compression not in COMPRESSIONS:
        return f'unknown compression {compression!r} (one of {", ".join(COMPRESSIONS)})'
    if not os.path.exists(path):
        return 'no such file'
    if os.path.isdir(path):
        return 'is a directory, not an MCAP file'
    if _same_file(path, output):
        return f'the output {output} is the input file itself; choose another -o'
    if os.path.isdir(output):
        return f'the output {output} is a directory'
    if os.path.lexists(output) and not overwrite:
        return f'{output} exists (use --force to overwrite)'
    return ''


def _top_level_records(src: BinaryIO, report: RecoveryReport) -> Iterator[Tuple[int, bytes]]:
    """(opcode, body) of every complete top-level record, front to back, until the footer,
    lost framing or the end of the file (what is left is counted in ``lost_tail_bytes``)."""
    size = os.fstat(src.fileno()).st_size
    if src.read(len(MAGIC)) != MAGIC:
        raise _NotRecoverable('not an MCAP file (bad magic)' if size else 'empty file')
    pos = len(MAGIC)
    while pos + _RECORD_HEAD.size <= size:
        opcode, length = _RECORD_HEAD.unpack(src.read(_RECORD_HEAD.size))
        end = pos + _RECORD_HEAD.size + length
        if opcode == 0 or 0x10 <= opcode < 0x80 or end > size:
            break                   # framing lost or truncated: nothing after this is trusted
        if opcode == _FOOTER:
            report.complete_input = src.read(length + 8)[length:] == MAGIC
            pos = end
            break
        if length > RECORD_LIMIT or opcode >= 0x80:
            report.damaged_records += opcode < 0x80
            src.seek(end)
        else:
            yield opcode, src.read(length)
        pos = end
    report.lost_tail_bytes = 0 if report.complete_input else size - pos


def _chunk_records(body: bytes) -> List[object]:
    """The records inside one chunk; raises on CRC, compression or framing damage."""
    chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
    if chunk.uncompressed_size > RECORD_LIMIT:
        raise ValueError('chunk claims more than the record limit')
    if chunk.compression == 'zstd':
        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == 'lz4':
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == '':
        data = chunk.data
    else:
        raise ValueError(f'unsupported compression {chunk.compression!r}')
    if len(data) != chunk.uncompressed_size:
        raise ValueError('chunk size differs from its header')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError('chunk CRC mismatch')
    plain = Chunk(compression='', data=data, message_start_time=chunk.message_start_time,
                  message_end_time=chunk.message_end_time, uncompressed_crc=0,
                  uncompressed_size=len(data))
    return breakup_chunk(plain)


def _parse(opcode: int, body: bytes) -> object:
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == _HEADER:
        return Header.read(stream)
    if opcode == _SCHEMA:
        return Schema.read(stream)
    if opcode == _CHANNEL:
        return Channel.read(stream)
    if opcode == _MESSAGE:
        return Message.read(stream, len(body))
    if opcode == _ATTACHMENT:
        return Attachment.read(stream)
    if opcode == _METADATA:
        return Metadata.read(stream)
    return None                     # indexes, statistics, data end: rebuilt by the writer


def _records(src: BinaryIO, report: RecoveryReport) -> Iterator[object]:
    """Parsed content records (chunks opened), skipping and counting damaged ones."""
    for opcode, body in _top_level_records(src, report):
        try:
            if opcode == _CHUNK:
                records = _chunk_records(body)
            else:
                record = _parse(opcode, body)
                records = [] if record is None else [record]
        except (McapError, ValueError, struct.error, EOFError, IndexError, MemoryError,
                zstandard.ZstdError, RuntimeError, UnicodeDecodeError):
            if opcode == _CHUNK:
                report.damaged_chunks += 1
            else:
                report.damaged_records += 1
            continue
        if opcode == _CHUNK:
            report.chunks += 1
        yield from records


class _Rewriter:
    """Feeds parsed records into an ``mcap`` Writer as they come (ids remapped)."""

    def __init__(self, dst: BinaryIO, compression: CompressionType,
                 report: RecoveryReport) -> None:
        self.writer = Writer(dst, compression=compression)
        self.report = report
        self.started = False
        self.schema_ids: Dict[int, int] = {0: 0}
        self.channels: Dict[int, Tuple[int, str]] = {}      # input id -> (output id, topic)

    def start(self, header: Header) -> None:
        self.report.profile = header.profile
        library = (header.library + ' (recovered)') if header.library else 'gear_dyn recover'
        self.writer.start(profile=header.profile, library=library)
        self.started = True

    def add(self, record: object) -> None:
        r = self.report
        if isinstance(record, Header):
            if not self.started:
                self.start(record)
            return
        if not self.started:
            raise _NotRecoverable('the first record is not an MCAP header')
        if isinstance(record, Message):
            ch = self.channels.get(record.channel_id)
            if ch is None:
                r.dropped_messages += 1
                return
            self.writer.add_message(ch[0], record.log_time, record.data, record.publish_time,
                                    record.sequence)
            r.per_topic[ch[1]] = r.per_topic.get(ch[1], 0) + 1
            r.messages += 1
        elif isinstance(record, Schema) and record.id not in self.schema_ids:
            self.schema_ids[record.id] = self.writer.register_schema(
                record.name, record.encoding, record.data)
            r.schemas += 1
        elif isinstance(record, Channel) and record.id not in self.channels:
            if record.schema_id not in self.schema_ids:
                r.damaged_records += 1              # its schema never appeared
                return
            cid = self.writer.register_channel(record.topic, record.message_encoding,
                                               self.schema_ids[record.schema_id],
                                               dict(record.metadata))
            self.channels[record.id] = (cid, record.topic)
            r.channels += 1
        elif isinstance(record, Metadata):
            self.writer.add_metadata(record.name, dict(record.metadata))
            r.metadata += 1
        elif isinstance(record, Attachment):
            self.writer.add_attachment(record.create_time, record.log_time, record.name,
                                       record.media_type, record.data)
            r.attachments += 1

    def finish(self) -> None:
        if not self.started:
            raise _NotRecoverable('no complete MCAP header (the file holds only the magic)')
        self.writer.finish()


def _rewrite(src: BinaryIO, dst: BinaryIO, compression: CompressionType,
             report: RecoveryReport) -> None:
    """One pass: every intact record of ``src`` into a complete MCAP on ``dst``."""
    rewriter = _Rewriter(dst, compression, report)
    for record in _records(src, report):
        rewriter.add(record)
    rewriter.finish()
