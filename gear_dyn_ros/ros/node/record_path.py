"""Checking and creating a recording target without leaving anything behind.

Why: a ``record_path`` that cannot work must be refused when it is set (with the reason), not
accepted and then silently record nothing; and nothing may be created on disk until a
recording really starts, so a failed start removes the folders it made.
"""

from __future__ import annotations

import os
import tempfile
from typing import List

from ...recording.writer import resolve_record_path

NAME_MAX = 255          # bytes per path component (Linux)
PATH_MAX = 4096         # bytes per path, including the timestamped file name


def check(path: str) -> None:
    """ValueError with the reason if ``path`` ('' = off) cannot take a new recording."""
    try:
        _check(path)
    except ValueError as exc:
        raise ValueError(f'{exc} (record_path {path!r})') from None


def _check(path: str) -> None:
    if path == '':
        return
    if not path.strip():
        raise ValueError("record_path: only white space; set '' to stop recording")
    target = os.path.abspath(resolve_record_path(path))
    if len(target.encode()) >= PATH_MAX:
        raise ValueError(f'record_path: the file name would be {len(target.encode())} bytes '
                         f'long (the limit is {PATH_MAX - 1})')
    for part in target.split(os.sep):
        if len(part.encode()) > NAME_MAX:
            raise ValueError(f'record_path: the name {part[:40]!r}... is {len(part.encode())} '
                             f'bytes long (the limit is {NAME_MAX})')
    if os.path.exists(target):
        raise ValueError(f'record_path: {target} exists; a recording never overwrites a file')
    _no_dangling_link(target)
    ancestor = os.path.dirname(target)
    while not os.path.exists(ancestor):
        _no_dangling_link(ancestor)
        ancestor = os.path.dirname(ancestor)
    if not os.path.isdir(ancestor):
        raise ValueError(f'record_path: {ancestor} is not a folder')
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f'record_path: no permission to write in {ancestor}')
    if os.statvfs(ancestor).f_flag & os.ST_RDONLY:
        raise ValueError(f'record_path: {ancestor} is on a read-only file system')
    _probe(ancestor)


def _no_dangling_link(path: str) -> None:
    """A symbolic link whose target does not exist cannot be recorded through: the file is
    created with O_EXCL (never through a link), and a missing folder cannot be made in its
    place.  A link to an existing folder is followed like the folder itself."""
    if os.path.islink(path):
        raise ValueError(f'record_path: {path} is a symbolic link to {os.readlink(path)!r}, '
                         'which does not exist; point it at a folder or give the real path')


def _probe(folder: str) -> None:
    """Create and at once remove a file in ``folder``: the one writability test that also
    holds for root and for special file systems (access() says yes to root everywhere)."""
    try:
        fd, name = tempfile.mkstemp(prefix='.gear_dyn_probe_', dir=folder)
    except OSError as exc:
        raise ValueError(f'record_path: cannot create files in {folder}: '
                         f'{exc.strerror or exc}') from exc
    os.close(fd)
    os.unlink(name)


def make_parents(target: str) -> List[str]:
    """Create the missing folders of ``target``; returns them, deepest last."""
    missing = []
    folder = os.path.dirname(os.path.abspath(target))
    while not os.path.exists(folder):
        missing.append(folder)
        folder = os.path.dirname(folder)
    created = []
    try:
        for folder in reversed(missing):
            os.mkdir(folder)
            created.append(folder)
    except OSError:
        remove(created)
        raise
    return created


def remove(folders: List[str]) -> None:
    """Remove folders made by :func:`make_parents` (deepest first) if they are still empty."""
    for folder in reversed(folders):
        try:
            os.rmdir(folder)
        except OSError:
            return
