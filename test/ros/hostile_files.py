"""Hostile files for the paths a parameter names (``scenario``, ``--params-file``): hypothesis
strategies for what a careless user or an attacker puts there.

A case is ``(kind, data, line)``: ``data`` is the file's bytes (None for a special file, made
by :func:`materialize`), ``line`` the line the refusal must name (None: any line, or none for
a file that cannot be opened).  Every case must be refused; none may block, take unbounded
memory or time, or end in a traceback.
"""

from __future__ import annotations

import os
from pathlib import Path
import socket
from typing import Optional, Tuple

from hypothesis import strategies as st

SCENARIO_HEAD = 'duration: 2.0\ntimeline:\n  omega_h:\n    - {t: 0.1, ramp_to: 1.2, over: 1.0}\n'
PARAMS_HEAD = 'gear_dyn:\n  ros__parameters:\n    omega_h: 1.0\n'
SPECIAL = ('fifo', 'dev_zero', 'directory', 'socket', 'fifo_symlink', 'dangling_symlink')
# The text a refusal of each special file must contain.
SPECIAL_WORDS = {'fifo': 'FIFO', 'dev_zero': 'character device', 'directory': 'directory',
                 'socket': 'socket', 'fifo_symlink': 'FIFO', 'dangling_symlink': 'no such file'}
Case = Tuple[str, Optional[bytes], Optional[int]]


def _lines(text: str) -> int:
    return text.count('\n') + 1


@st.composite
def alias_bombs(draw, head: str) -> Case:
    """Billion laughs: each level an anchored list of aliases of the level below."""
    width, levels = draw(st.integers(2, 12)), draw(st.integers(1, 12))
    text = head + 'name: &l0 [' + ', '.join(['lol'] * width) + ']\n'
    for k in range(1, levels + 1):
        text += f'l{k}: &l{k} [' + ', '.join([f'*l{k - 1}'] * width) + ']\n'
    return 'alias_bomb', text.encode(), _lines(head) + 1


@st.composite
def deep(draw, head: str) -> Case:
    if draw(st.booleans()):
        depth = draw(st.integers(34, 50000))
        text = head + 'name: ' + '[' * depth + ']' * depth + '\n'
    else:                                   # block style: indentation grows, so not as deep
        depth = draw(st.integers(34, 300))
        text = head + 'name:\n' + ''.join(' ' * (2 * i + 2) + f'k{i}:\n' for i in range(depth))
    return 'deep', text.encode(), None


@st.composite
def oversize(draw, head: str) -> Case:
    extra = draw(st.integers(128 * 1024 + 1, 4 << 20))
    pad = draw(st.sampled_from([b'#', b' ', b'\n']))
    return 'oversize', head.encode() + pad * extra + b'\n', None


@st.composite
def bad_bytes(draw, head: str) -> Case:
    """A byte sequence that is not UTF-8 (or a control character YAML forbids) at a line."""
    lines = head.splitlines(keepends=True)
    at = draw(st.integers(0, len(lines)))
    bad = draw(st.sampled_from([b'\xff', b'\xe9', b'\xc3(', b'\x80abc', b'\xed\xa0\x80',
                                b'\x00', b'\x07', b'\x1b[31m', b'\x7f']))
    body = b''.join(x.encode() for x in lines[:at]) + b'# ' + bad + b'\n' + \
        b''.join(x.encode() for x in lines[at:])
    return 'bad_bytes', body, at + 1


@st.composite
def encodings(draw, head: str) -> Case:
    codec = draw(st.sampled_from(['utf-16', 'utf-16-le', 'utf-32', 'latin-1', 'cp1252']))
    text = head + 'name: "Grüße, 5 µm"\n'
    # with a byte-order mark the first line is refused; without, the first non-ASCII letter
    line = {'utf-16': 1, 'utf-32': 1, 'utf-16-le': None}.get(codec, _lines(head))
    return 'encoding', text.encode(codec), line


@st.composite
def garbage(draw, head: str) -> Case:
    data = draw(st.binary(min_size=1, max_size=400))
    return 'garbage', head.encode() + b'name: ' + data + b'\n\x00', None


@st.composite
def types(draw, head: str) -> Case:
    """Tags and shapes a safe loader must refuse or a node cannot use."""
    value = draw(st.sampled_from([
        '!!python/object/apply:os.system ["true"]', '!!python/name:os.system', '!!int xyz',
        '!!timestamp not-a-date', '!!binary 12345', '!foo bar', '!!float [1, 2]',
        '!!map [1, 2]', '!!str {a: 1}']))
    return 'types', (head + f'name: {value}\n').encode(), _lines(head)


def documents(head: str) -> st.SearchStrategy:
    return st.just(('documents', (head + '---\n' + head).encode(), None))


@st.composite
def cost_bombs(draw) -> Case:
    """Small scenario files that would cost the node unbounded time or memory."""
    kind = draw(st.sampled_from(['interval', 'knots', 'terms']))
    if kind == 'interval':
        dt = draw(st.sampled_from(['1e-9', '1.0e-6', '5e-5', '9.9e-5']))
        return 'cost', f'duration: 10\nupdate_interval: {dt}\n'.encode(), 2
    if kind == 'knots':
        n = draw(st.integers(2, 30))
        entry = '    - {{t: 0, random: {{std: 0.01, correlation_time: 1e-4, seed: {}}}}}\n'
        rows = ''.join(entry.format(i) for i in range(n))
        return 'cost', ('duration: 1e4\nupdate_interval: 1e-4\ntimeline:\n  load_torque:\n'
                        + rows).encode(), 5
    n = draw(st.integers(33, 400))
    rows = ''.join(f'    - {{t: 0, sine: {{amplitude: 0.01, frequency: {1 + i % 40}}}}}\n'
                   for i in range(n))
    return 'cost', ('duration: 10\ntimeline:\n  load_torque:\n' + rows).encode(), 4 + 32


def contents(head: str) -> st.SearchStrategy:
    """Every hostile content kind, for a file that starts with ``head`` (valid so far)."""
    return st.one_of(alias_bombs(head), deep(head), oversize(head), bad_bytes(head),
                     encodings(head), garbage(head), types(head), documents(head))


def cases(head: str) -> st.SearchStrategy:
    """Hostile contents and special files (and, for scenarios, cost bombs)."""
    more = [cost_bombs()] if head == SCENARIO_HEAD else []
    return st.one_of(contents(head), st.sampled_from(SPECIAL).map(lambda k: (k, None, None)),
                     *more)


def materialize(directory: Path, case: Case, name: str = 'hostile.yaml') -> str:
    """Write (or make) the case under ``directory``; its path."""
    kind, data, _ = case
    path = directory / name
    if kind == 'dev_zero':
        return '/dev/zero'
    if kind == 'directory':
        path.mkdir()
    elif kind in ('fifo', 'fifo_symlink'):
        fifo = directory / (name + '.fifo')
        os.mkfifo(fifo)
        if kind == 'fifo':
            return str(fifo)
        path.symlink_to(fifo)
    elif kind == 'socket':
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.bind(str(path))                # the file stays after close: a socket inode
        sock.close()
    elif kind == 'dangling_symlink':
        path.symlink_to(directory / 'nowhere.yaml')
    else:
        path.write_bytes(data)
    return str(path)


def check_refusal(message: str, path: str, case: Case) -> None:
    """One line that names the file (and its line where one is known)."""
    kind, data, line = case
    assert '\n' not in message and 'Traceback' not in message, message
    assert path in message, (path, message)
    if kind in SPECIAL_WORDS:
        assert SPECIAL_WORDS[kind] in message, message
        return
    rest = message[message.index(path) + len(path):]
    assert rest.startswith(':'), message
    if rest[1:].split(':')[0].isdigit():
        n = int(rest[1:].split(':')[0])
        assert 1 <= n <= data.count(b'\n') + 1, message
        if line is not None:
            assert n == line, (line, message)
    else:
        assert kind == 'oversize' and 'limit' in message, message
