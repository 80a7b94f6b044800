"""CDR of any rclpy message object, with zero padding and the exact length.

Why not ``rclpy.serialization.serialize_message``: it writes into a buffer it does not clear,
so every alignment gap carries whatever was in that memory before (different on every call,
process memory on the wire, in recordings and at every Foxglove client), and for some types it
returns more bytes than the message has.  The node's low-rate messages built as rclpy objects
(``/diagnostics``, ``~/spectrum``, service responses to Foxglove) go through :func:`serialize`
instead: it walks the message's own type description (``SLOT_TYPES``, the rosidl definition
the generated class carries) and writes XCDR1 little endian as rmw_fastrtps does, alignment
relative to the payload start, every gap zero.  The high-rate streams keep their templates
(messages.py, cloud.py); this is for objects, at the rate of a few per second.
"""

from __future__ import annotations

import struct
from typing import Any, Dict, Tuple

import numpy as np
from rosidl_parser import definition as d

from .cdr import ENCAPSULATION

# rosidl basic type -> (struct format, numpy type); size = alignment
_BASIC = {
    'boolean': ('?', 'u1'), 'octet': ('B', 'u1'), 'char': ('B', 'u1'),
    'uint8': ('B', 'u1'), 'int8': ('b', 'i1'), 'uint16': ('<H', '<u2'), 'int16': ('<h', '<i2'),
    'uint32': ('<I', '<u4'), 'int32': ('<i', '<i4'), 'uint64': ('<Q', '<u8'),
    'int64': ('<q', '<i8'), 'float': ('<f', '<f4'), 'double': ('<d', '<f8'),
}


class _Writer:
    """A growing payload; ``align(n)`` pads with zeros relative to the payload start."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def align(self, n: int) -> None:
        self.buf += bytes(-len(self.buf) % n)

    def scalar(self, typename: str, value: Any) -> None:
        fmt, _ = _BASIC[typename]
        size = struct.calcsize(fmt)
        self.align(size)
        if typename == 'octet' and isinstance(value, (bytes, bytearray)):
            value = value[0]
        self.buf += struct.pack(fmt, value)

    def u32(self, value: int) -> None:
        self.scalar('uint32', value)

    def string(self, text: str) -> None:
        data = text.encode('utf-8') + b'\0'
        self.u32(len(data))
        self.buf += data

    def basic_array(self, typename: str, values: Any) -> None:
        """Consecutive elements; no gap before an empty array (as Fast CDR writes it)."""
        n = len(values)
        if n == 0:
            return
        _, dtype = _BASIC[typename]
        if typename == 'octet' and isinstance(values[0], (bytes, bytearray)):
            data = b''.join(values)
        else:
            data = np.asarray(values, dtype=dtype).tobytes()
        self.align(np.dtype(dtype).itemsize)
        self.buf += data


def _value(w: _Writer, kind: Any, value: Any) -> None:
    if isinstance(kind, d.BasicType):
        if kind.typename not in _BASIC:
            raise TypeError(f'CDR of {kind.typename} is not supported')
        w.scalar(kind.typename, value)
    elif isinstance(kind, d.AbstractString):
        w.string(value)
    elif isinstance(kind, d.AbstractWString):
        raise TypeError('CDR of wstring is not supported')
    elif isinstance(kind, d.NamespacedType):
        _struct(w, value)
    elif isinstance(kind, (d.Array, d.AbstractSequence)):
        if isinstance(kind, d.AbstractSequence):
            w.u32(len(value))
        item = kind.value_type
        if isinstance(item, d.BasicType) and item.typename in _BASIC:
            w.basic_array(item.typename, value)
        else:
            for element in value:
                _value(w, item, element)
    else:
        raise TypeError(f'CDR of {type(kind).__name__} is not supported')


_FIELDS: Dict[type, Tuple[Tuple[str, Any], ...]] = {}


def _fields(cls: type) -> Tuple[Tuple[str, Any], ...]:
    """(field name, rosidl type) in declaration order, once per message class."""
    fields = _FIELDS.get(cls)
    if fields is None:
        fields = _FIELDS[cls] = tuple(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES))
    return fields


def _struct(w: _Writer, msg: Any) -> None:
    fields = _fields(type(msg))
    if not fields:                      # an empty message has one uint8 member (rosidl)
        w.scalar('uint8', 0)
        return
    for name, kind in fields:
        _value(w, kind, getattr(msg, name))


def serialize(msg: Any) -> bytes:
    """The CDR bytes of an rclpy message object (encapsulation header included)."""
    w = _Writer()
    _struct(w, msg)
    return ENCAPSULATION + bytes(w.buf)
