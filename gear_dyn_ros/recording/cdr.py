"""Decode any ROS 2 message from its CDR bytes and the ``ros2msg`` schema stored in the file.

Why our own decoder: the file format room must read recordings without rclpy (analysis,
recover, CI machines without ROS), and a recording is self-describing: its schema record holds
the full ``.msg`` text of the type and every dependency.  This is XCDR1 as rmw_fastrtps writes
it (little- or big-endian by the encapsulation header), the same rules as ``rosbags``' and
``mcap_ros2``' decoders: primitives aligned to their size (8 at most) from the start of the
body, strings as uint32 length (with the NUL) + bytes, sequences as uint32 count + items,
fixed arrays without a count, an empty struct as one uint8.

Decoded messages are :class:`Message` objects with one attribute per field; numeric primitive
arrays are numpy arrays, ``byte[]``/``uint8[]`` are ``bytes``.
"""

from __future__ import annotations

from dataclasses import dataclass
import struct
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from . import schemas
from .errors import CdrError


# type -> (struct code, size); 'string' and 'wstring' are handled apart.
_PRIMITIVES = {
    'bool': ('?', 1), 'byte': ('B', 1), 'char': ('B', 1), 'uint8': ('B', 1), 'int8': ('b', 1),
    'uint16': ('H', 2), 'int16': ('h', 2), 'uint32': ('I', 4), 'int32': ('i', 4),
    'uint64': ('Q', 8), 'int64': ('q', 8), 'float32': ('f', 4), 'float64': ('d', 8),
}
_STRINGS = ('string', 'wstring')


@dataclass(frozen=True)
class Field:
    """One field of a message definition."""

    name: str
    type: str                  # primitive name, 'string'/'wstring', or 'pkg/msg/Type'
    array: Optional[int]       # None: scalar; -1: sequence; n >= 0: fixed array of n


class Message:
    """A decoded message: attributes named after the fields (repr shows them)."""

    def __init__(self, type_name: str, /, **fields: Any) -> None:
        self.__dict__.update(fields)        # ROS field names start with a letter: no clash
        self._type = type_name

    def __repr__(self) -> str:
        body = ', '.join(f'{k}={v!r}' for k, v in self.__dict__.items() if k != '_type')
        return f'{self._type}({body})'


def parse_fields(text: str, package: str) -> List[Field]:
    """Fields (constants and comments dropped) of one ``.msg`` text."""
    out = []
    for m in schemas.field_lines(text):
        if m.group(7):
            continue                                       # constant
        kind = m.group(1)
        if kind not in _PRIMITIVES and kind not in _STRINGS:
            kind = schemas.normalize_type_name(kind if '/' in kind else f'{package}/{kind}')
        array = None
        if m.group(3):
            array = -1 if (m.group(4) or not m.group(5)) else int(m.group(5))
        out.append(Field(m.group(6), kind, array))
    return out


def parse_schema(type_name: str, text: str) -> Dict[str, List[Field]]:
    """{'pkg/msg/Type': fields} for the root type and every dependency in a ros2msg schema."""
    root = schemas.normalize_type_name(type_name)
    types = {}
    for name, body in schemas.split_definition(text):
        full = root if not name else schemas.normalize_type_name(name)
        types[full] = parse_fields(body, schemas.split_type_name(full)[0])
    return types


class Decoder:
    """Decodes one type's CDR bytes; build once per schema (``decoder_for`` caches)."""

    def __init__(self, type_name: str, schema_text: str) -> None:
        self.type_name = schemas.normalize_type_name(type_name)
        self.types = parse_schema(self.type_name, schema_text)

    def decode(self, data: bytes) -> Message:
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError('not plain CDR (encapsulation header is not CDR_BE/CDR_LE)')
        state = _State(memoryview(data)[4:], '<' if data[1] == 1 else '>')
        try:
            return self._struct(self.type_name, state, 0)
        except (struct.error, IndexError, UnicodeDecodeError, ValueError) as exc:
            raise CdrError(f'{self.type_name}: {exc}') from exc

    def _struct(self, type_name: str, st: '_State', depth: int) -> Message:
        fields = self.types.get(type_name)
        if fields is None:
            raise CdrError(f'schema lacks the definition of {type_name}')
        if depth > 64:
            raise CdrError('nesting too deep')
        if not fields:
            st.read('B', 1)                       # structure_needs_at_least_one_member
            return Message(type_name)
        values = {f.name: self._field(f, st, depth) for f in fields}
        return Message(type_name, **values)

    def _field(self, f: Field, st: '_State', depth: int) -> Any:
        if f.array is None:
            return self._one(f.type, st, depth)
        n = st.count() if f.array < 0 else f.array
        if f.type in _PRIMITIVES:
            return st.array(f.type, n)
        return [self._one(f.type, st, depth) for _ in range(n)]

    def _one(self, kind: str, st: '_State', depth: int) -> Any:
        prim = _PRIMITIVES.get(kind)
        if prim is not None:
            return st.read(*prim)
        if kind == 'string':
            return st.string()
        if kind == 'wstring':
            return st.wstring()
        return self._struct(kind, st, depth + 1)


class _State:
    """Read position in a CDR body, with alignment from the body start."""

    def __init__(self, body: memoryview, order: str) -> None:
        self.body = body
        self.order = order
        self.o = 0

    def _align(self, size: int) -> None:
        self.o = (self.o + size - 1) & ~(size - 1)

    def _take(self, n: int) -> memoryview:
        if n < 0 or self.o + n > len(self.body):
            raise CdrError(f'truncated: needs {n} bytes at offset {self.o} of {len(self.body)}')
        view = self.body[self.o:self.o + n]
        self.o += n
        return view

    def read(self, code: str, size: int) -> Any:
        self._align(size)
        return struct.unpack(self.order + code, self._take(size))[0]

    def count(self) -> int:
        n = self.read('I', 4)
        if n > len(self.body) - self.o:          # every item takes at least one byte
            raise CdrError(f'sequence length {n} exceeds the message')
        return n

    def string(self) -> str:
        n = self.count()
        raw = bytes(self._take(n))
        return raw[:-1].decode('utf-8') if n else ''

    def wstring(self) -> str:
        n = self.count()
        raw = bytes(self._take(4 * n))
        return raw.decode('utf-32-le' if self.order == '<' else 'utf-32-be').rstrip('\0')

    def array(self, kind: str, n: int) -> Any:
        code, size = _PRIMITIVES[kind]
        if n:
            self._align(size)
        raw = self._take(n * size)
        if kind in ('byte', 'uint8', 'char'):
            return bytes(raw)
        if kind == 'bool':
            return np.frombuffer(raw, dtype=np.uint8).astype(bool)
        return np.frombuffer(raw, dtype=np.dtype(self.order + code)).copy()


_DECODERS: Dict[Tuple[str, str], Decoder] = {}


def decoder_for(type_name: str, schema_text: str) -> Decoder:
    """Cached :class:`Decoder` per (type, schema text)."""
    key = (type_name, schema_text)
    dec = _DECODERS.get(key)
    if dec is None:
        dec = _DECODERS[key] = Decoder(type_name, schema_text)
    return dec


def stamp_ns(time_msg: Message) -> int:
    """builtin_interfaces/Time (or Duration) -> integer nanoseconds."""
    return int(time_msg.sec) * 1_000_000_000 + int(time_msg.nanosec)


# rcl_interfaces/msg/ParameterType -> field of ParameterValue holding the value.
_PARAMETER_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                     5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                     8: 'double_array_value', 9: 'string_array_value'}


def parameter_value(value: Message) -> Any:
    """rcl_interfaces/ParameterValue -> Python value (as rclpy's parameter_value_to_python)."""
    name = _PARAMETER_FIELDS.get(int(value.type))
    if name is None:
        return None
    v = getattr(value, name)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, bytes):
        return [bytes([b]) for b in v]
    return v
