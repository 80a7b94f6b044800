"""sensor_msgs/PointCloud2 CDR -> numpy, without rclpy (the reading side of ros/cloud.py).

Reads any PointCloud2 (any fields, both byte orders, organised or not, padding between
points), so recordings of other producers decode too.  ``decode`` takes the CDR bytes as
stored in MCAP; ``from_message`` takes an already decoded message object (rosbags, mcap_ros2,
rclpy) with ``fields``, ``data``, ``point_step`` ... attributes.
"""

from __future__ import annotations

from dataclasses import dataclass
import struct
from typing import Any, Dict, List, Tuple

import numpy as np

from .errors import CloudDecodeError

# PointField datatype -> numpy kind
NUMPY_KINDS = {1: 'i1', 2: 'u1', 3: 'i2', 4: 'u2', 5: 'i4', 6: 'u4', 7: 'f4', 8: 'f8'}


@dataclass(frozen=True)
class PointFieldInfo:
    name: str
    offset: int
    datatype: int
    count: int


@dataclass(frozen=True)
class Cloud:
    """A decoded PointCloud2; ``points`` is a structured array over the data (no copy)."""

    stamp_ns: int
    frame_id: str
    height: int
    width: int
    fields: Tuple[PointFieldInfo, ...]
    is_bigendian: bool
    point_step: int
    row_step: int
    is_dense: bool
    points: np.ndarray

    def __len__(self) -> int:
        return self.height * self.width

    @property
    def names(self) -> Tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def column(self, name: str) -> np.ndarray:
        """One field as a native-endian contiguous array (a copy)."""
        col = self.points[name]
        if not col.dtype.isnative:
            col = col.astype(col.dtype.newbyteorder('='))
        return np.ascontiguousarray(col)

    def columns(self) -> Dict[str, np.ndarray]:
        return {n: self.column(n) for n in self.names}


class _Cursor:
    """XCDR1 reader: alignment relative to the payload start (after the 4-byte header)."""

    def __init__(self, buf: bytes) -> None:
        if len(buf) < 4:
            raise CloudDecodeError('shorter than the CDR encapsulation header')
        kind = buf[1]
        if buf[0] != 0 or kind not in (0, 1):
            raise CloudDecodeError(f'unsupported CDR encapsulation {bytes(buf[:4])!r}')
        self.end = '<' if kind == 1 else '>'
        self.buf = memoryview(buf)[4:]
        self.pos = 0

    def _take(self, fmt: str, size: int):
        self.pos += (-self.pos) % size
        if self.pos + size > len(self.buf):
            raise CloudDecodeError('truncated message')
        (value,) = struct.unpack_from(self.end + fmt, self.buf, self.pos)
        self.pos += size
        return value

    def u8(self) -> int:
        return self._take('B', 1)

    def i32(self) -> int:
        return self._take('i', 4)

    def u32(self) -> int:
        return self._take('I', 4)

    def raw(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > len(self.buf):
            raise CloudDecodeError('truncated message')
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def string(self) -> str:
        n = self.u32()
        data = bytes(self.raw(n))
        if n == 0 or data[-1:] != b'\0':
            raise CloudDecodeError('string without terminating NUL')
        return data[:-1].decode('utf-8')


def point_dtype(fields, point_step: int, bigendian: bool) -> np.dtype:
    """Structured dtype of one point from PointField-like records."""
    key = (tuple((f.name, int(f.offset), int(f.datatype), int(f.count)) for f in fields),
           int(point_step), bool(bigendian))
    dt = _DTYPES.get(key)
    if dt is None:
        dt = _DTYPES[key] = _point_dtype(fields, point_step, bigendian)
    return dt


_DTYPES: Dict[tuple, np.dtype] = {}


def _point_dtype(fields, point_step: int, bigendian: bool) -> np.dtype:
    order = '>' if bigendian else '<'
    names, formats, offsets = [], [], []
    for f in fields:
        kind = NUMPY_KINDS.get(int(f.datatype))
        if kind is None:
            raise CloudDecodeError(f'field {f.name!r}: unknown PointField datatype '
                                   f'{f.datatype}')
        count = int(f.count)
        names.append(f.name)
        formats.append((order + kind, (count,)) if count != 1 else order + kind)
        offsets.append(int(f.offset))
    try:
        return np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                         'itemsize': int(point_step)})
    except ValueError as exc:
        raise CloudDecodeError(f'fields do not fit in point_step {point_step}: {exc}') from None


def _points(data, fields, height, width, point_step, row_step, bigendian) -> np.ndarray:
    dt = point_dtype(fields, point_step, bigendian)
    buf = np.frombuffer(data, dtype=np.uint8)
    n = height * width
    if n == 0:
        return np.zeros(0, dtype=dt)
    if row_step < width * point_step or len(buf) < row_step * (height - 1) + width * point_step:
        raise CloudDecodeError(f'data of {len(buf)} bytes too short for {height} x {width} '
                               f'points of {point_step} bytes (row_step {row_step})')
    if row_step == width * point_step:
        return buf[:n * point_step].view(dt)
    rows = [buf[r * row_step:r * row_step + width * point_step].view(dt) for r in range(height)]
    return np.concatenate(rows)


# Field blocks seen before (bytes from the field count to point_step; they hold no absolute
# alignment, since the block starts 4-aligned and needs no more): one topic has one layout,
# so after its first message only the header and the data are parsed.
_KNOWN_FIELDS: List[Tuple[bytes, Tuple[PointFieldInfo, ...], bool, int]] = []
_MAX_KNOWN = 64


def _fields(c: _Cursor) -> Tuple[Tuple[PointFieldInfo, ...], bool, int]:
    start = c.pos
    for block, fields, bigendian, point_step in _KNOWN_FIELDS:
        if c.buf[start:start + len(block)] == block:
            c.pos = start + len(block)
            return fields, bigendian, point_step
    parsed: List[PointFieldInfo] = []
    for _ in range(c.u32()):
        name = c.string()
        offset = c.u32()
        datatype = c.u8()
        count = c.u32()
        parsed.append(PointFieldInfo(name, offset, datatype, count))
    bigendian = bool(c.u8())
    point_step = c.u32()
    if len(_KNOWN_FIELDS) < _MAX_KNOWN:
        _KNOWN_FIELDS.append((bytes(c.buf[start:c.pos]), tuple(parsed), bigendian, point_step))
    return tuple(parsed), bigendian, point_step


def decode(data: bytes) -> Cloud:
    """PointCloud2 CDR bytes (with the 4-byte encapsulation header) -> Cloud."""
    c = _Cursor(data)
    sec, nsec = c.i32(), c.u32()
    frame_id = c.string()
    height, width = c.u32(), c.u32()
    c.pos += (-c.pos) % 4
    fields, bigendian, point_step = _fields(c)
    row_step = c.u32()
    blob = c.raw(c.u32())
    dense = bool(c.u8())
    pts = _points(blob, fields, height, width, point_step, row_step, bigendian)
    return Cloud(sec * 1_000_000_000 + nsec, frame_id, height, width, fields,
                 bigendian, point_step, row_step, dense, pts)


def from_message(msg: Any) -> Cloud:
    """A PointCloud2 object decoded by rosbags, mcap_ros2 or rclpy -> Cloud."""
    fields = tuple(PointFieldInfo(f.name, int(f.offset), int(f.datatype), int(f.count))
                   for f in msg.fields)
    data = msg.data
    data = data.tobytes() if hasattr(data, 'tobytes') else bytes(data)
    pts = _points(data, fields, int(msg.height), int(msg.width), int(msg.point_step),
                  int(msg.row_step), bool(msg.is_bigendian))
    stamp = msg.header.stamp
    return Cloud(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec), msg.header.frame_id,
                 int(msg.height), int(msg.width), fields, bool(msg.is_bigendian),
                 int(msg.point_step), int(msg.row_step), bool(msg.is_dense), pts)
