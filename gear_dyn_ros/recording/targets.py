"""Where a recording goes: a file the recorder creates, or a caller's binary stream.

Why a layer of its own: the recorder must write every byte (short writes happen on pipes and
full disks), fsync at its flush interval, and, on a write error, cut the output back to its
last complete chunk so it can still try to finish the summary there.  A file it created gets
raw ``os`` calls (no buffering between the recorder and the disk, ``O_EXCL`` so nothing is
overwritten); a caller's stream is flushed, fsynced when it has a file descriptor, cut back
when seekable, and never closed.  Both offer the same four calls: write, sync, cut, close.
"""

from __future__ import annotations

import datetime
import os
from typing import BinaryIO


def timestamped_name(prefix: str = 'gear_dyn') -> str:
    """``gear_dyn_YYYYmmdd_HHMMSS_ffffff.mcap`` in local wall time (sorts by start time)."""
    return datetime.datetime.now().strftime(f'{prefix}_%Y%m%d_%H%M%S_%f.mcap')


def resolve_record_path(path: str) -> str:
    """A folder (existing, or ending in '/') gets a timestamped file name; '~' is expanded."""
    path = os.path.expanduser(path)
    if path.endswith(os.sep) or os.path.isdir(path):
        return os.path.join(path, timestamped_name())
    return path


class FileTarget:
    """A file the recorder created: raw fd writes, fsync, truncate on failure."""

    def __init__(self, path: str) -> None:
        parent = os.path.dirname(os.path.abspath(path))
        os.makedirs(parent, exist_ok=True)
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)

    def write(self, raw: bytes) -> None:
        view = memoryview(raw)
        while view:
            view = view[os.write(self.fd, view):]

    def sync(self) -> None:
        os.fsync(self.fd)

    def cut(self, size: int) -> None:
        os.ftruncate(self.fd, size)
        os.lseek(self.fd, size, os.SEEK_SET)

    def close(self) -> None:
        os.close(self.fd)


class StreamTarget:
    """A caller's binary stream (``io.BytesIO``, an open file, a socket file...): flushed,
    fsynced when it has a file descriptor, cut back when seekable, never closed by us."""

    def __init__(self, stream: BinaryIO) -> None:
        self.stream = stream

    def write(self, raw: bytes) -> None:
        view = memoryview(raw)
        while view:
            n = self.stream.write(view)
            view = view[len(view) if n is None else n:]

    def sync(self) -> None:
        self.stream.flush()
        try:
            fd = self.stream.fileno()
        except (AttributeError, OSError, ValueError):
            return
        os.fsync(fd)

    def cut(self, size: int) -> None:
        if not (hasattr(self.stream, 'seekable') and self.stream.seekable()):
            raise OSError('stream is not seekable: cannot cut it back')
        self.stream.truncate(size)
        self.stream.seek(size)

    def close(self) -> None:
        try:
            self.stream.flush()
        except (OSError, ValueError):
            pass
