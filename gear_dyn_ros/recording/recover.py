"""Rewrite a cut or damaged MCAP file into a complete, indexed one.

Why a framing walk of our own: a file left by SIGKILL (or a full disk) ends inside a chunk and
has no summary, and the ``mcap`` readers stop or raise there.  Every MCAP record is
``opcode(1) length(8) body``, so walking the lengths finds every complete record; chunks whose
CRC or compression is broken are skipped and counted, everything else is rewritten with
``mcap.writer.Writer`` (chunked, compressed, with summary and indexes).

    ros2 run gear_dyn_ros recover BROKEN.mcap [-o OUT.mcap] [--compression zstd|lz4|none]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from io import BytesIO
import mmap
import os
import struct
import sys
from typing import Dict, List, Optional

MAGIC = b'\x89MCAP0\r\n'
_KNOWN_OPCODES = set(range(0x01, 0x11))


@dataclass
class RecoveryReport:
    """What :func:`recover` found and kept."""

    source: str
    output: str = ''
    ok: bool = False
    complete_input: bool = False     # the input already had footer + magic
    messages: int = 0                # messages written to the output
    chunks: int = 0                  # complete, valid chunks read
    damaged_chunks: int = 0          # chunks skipped (CRC / decompression failure)
    dropped_messages: int = 0        # messages whose channel record was missing
    metadata: int = 0
    attachments: int = 0
    lost_tail_bytes: int = 0         # bytes after the last complete record
    per_topic: Dict[str, int] = field(default_factory=dict)
    error: str = ''

    def summary(self) -> str:
        if not self.ok:
            return f'recover: {self.source}: {self.error}'
        topics = ', '.join(f'{t}: {n}' for t, n in sorted(self.per_topic.items()))
        state = 'was complete' if self.complete_input else 'was truncated'
        return (f'recover: saved {self.messages} messages from {self.source} ({state}; '
                f'{self.chunks} chunks ok, {self.damaged_chunks} damaged, '
                f'{self.lost_tail_bytes} trailing bytes dropped) -> {self.output}'
                + (f'\n  {topics}' if topics else ''))


def default_output(path: str) -> str:
    root, ext = os.path.splitext(path)
    return f'{root}.recovered{ext or ".mcap"}'


def recover(path: str, output: Optional[str] = None, compression: str = 'zstd',
            overwrite: bool = False) -> RecoveryReport:
    """Scan ``path`` and write every intact message to ``output``; never raises on bad input."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import (Attachment, Channel, Chunk, Footer, Header, Message, Metadata,
                              Schema)
    from mcap.stream_reader import breakup_chunk
    from mcap.writer import CompressionType, Writer

    report = RecoveryReport(source=path)
    output = output or default_output(path)
    report.output = output
    if os.path.abspath(output) == os.path.abspath(path):
        report.error = 'output must differ from the input'
        return report
    if os.path.exists(output) and not overwrite:
        report.error = f'{output} exists (use --force to overwrite)'
        return report
    try:
        f = open(path, 'rb')
    except OSError as exc:
        report.error = f'cannot open: {exc.strerror or exc}'
        return report
    with f:
        size = os.fstat(f.fileno()).st_size
        if size < len(MAGIC) or f.read(len(MAGIC)) != MAGIC:
            report.error = 'not an MCAP file (bad magic)'
            return report
        data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if size else b''
        try:
            profile, library = '', ''
            schemas: Dict[int, Schema] = {}
            channels: Dict[int, Channel] = {}
            messages: List[Message] = []
            metadata: List[Metadata] = []
            attachments: List[Attachment] = []
            pos = len(MAGIC)
            while pos + 9 <= size:
                opcode, length = struct.unpack_from('<BQ', data, pos)
                if opcode not in _KNOWN_OPCODES:
                    break                      # framing lost: nothing after this is trusted
                end = pos + 9 + length
                if end > size:
                    break                      # truncated record
                stream = ReadDataStream(BytesIO(data[pos + 9:end]))
                try:
                    if opcode == 0x01:
                        h = Header.read(stream)
                        profile, library = h.profile, h.library
                    elif opcode == 0x02:
                        Footer.read(stream)
                        report.complete_input = data[end:end + 8] == MAGIC
                        pos = end
                        break
                    elif opcode == 0x03:
                        s = Schema.read(stream)
                        schemas.setdefault(s.id, s)
                    elif opcode == 0x04:
                        c = Channel.read(stream)
                        channels.setdefault(c.id, c)
                    elif opcode == 0x05:
                        messages.append(Message.read(stream, length))
                    elif opcode == 0x06:
                        chunk = Chunk.read(stream)
                        try:
                            records = breakup_chunk(chunk, validate_crc=True)
                        except Exception:  # noqa: B902 - CRC, zstd, lz4 errors alike
                            report.damaged_chunks += 1
                        else:
                            report.chunks += 1
                            for r in records:
                                if isinstance(r, Message):
                                    messages.append(r)
                                elif isinstance(r, Schema):
                                    schemas.setdefault(r.id, r)
                                elif isinstance(r, Channel):
                                    channels.setdefault(r.id, r)
                    elif opcode == 0x09:
                        attachments.append(Attachment.read(stream))
                    elif opcode == 0x0C:
                        metadata.append(Metadata.read(stream))
                except Exception:  # noqa: B902 - one malformed record body
                    if opcode == 0x06:
                        report.damaged_chunks += 1
                pos = end
            report.lost_tail_bytes = 0 if report.complete_input else size - pos
        finally:
            if size:
                data.close()

    comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
            'none': CompressionType.NONE}.get(compression)
    if comp is None:
        report.error = f'unknown compression {compression!r}'
        return report
    tmp = output + '.part'
    try:
        with open(tmp, 'wb') as out:
            w = Writer(out, compression=comp)
            w.start(profile=profile or 'ros2',
                    library=(library + ' (recovered)') if library else 'gear_dyn_ros recover')
            schema_map = {0: 0}
            for sid in sorted(schemas):
                s = schemas[sid]
                schema_map[sid] = w.register_schema(s.name, s.encoding, s.data)
            channel_map = {}
            for cid in sorted(channels):
                c = channels[cid]
                channel_map[cid] = w.register_channel(
                    c.topic, c.message_encoding, schema_map.get(c.schema_id, 0),
                    dict(c.metadata))
            for m in metadata:
                w.add_metadata(m.name, dict(m.metadata))
                report.metadata += 1
            for a in attachments:
                w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
                report.attachments += 1
            for m in messages:
                cid = channel_map.get(m.channel_id)
                if cid is None:
                    report.dropped_messages += 1
                    continue
                w.add_message(cid, m.log_time, m.data, m.publish_time, m.sequence)
                topic = channels[m.channel_id].topic
                report.per_topic[topic] = report.per_topic.get(topic, 0) + 1
                report.messages += 1
            w.finish()
        os.replace(tmp, output)
    except OSError as exc:
        report.error = f'cannot write {output}: {exc.strerror or exc}'
        try:
            os.unlink(tmp)
        except OSError:
            pass
        return report
    report.ok = True
    return report


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog='recover', description='Rewrite a truncated/damaged MCAP recording into a '
        'complete, indexed file and report how many messages were saved.')
    parser.add_argument('input', help='the broken .mcap file')
    parser.add_argument('-o', '--output', help='output file (default: INPUT.recovered.mcap)')
    parser.add_argument('--compression', default='zstd', choices=('zstd', 'lz4', 'none'))
    parser.add_argument('-f', '--force', action='store_true', help='overwrite the output')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    report = recover(args.input, args.output, args.compression, overwrite=args.force)
    print(report.summary(), file=sys.stdout if report.ok else sys.stderr)
    return 0 if report.ok else 1


if __name__ == '__main__':
    sys.exit(main())
