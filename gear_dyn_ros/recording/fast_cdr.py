"""Fixed-layout CDR decoders of the message types older recordings hold, without rclpy.

Why vectorised: a 51.2 kHz run of an older file is mostly JointTrajectory blocks of hundreds of
points; after the first point every point has the same 8-aligned layout, so one structured
numpy view per block replaces per-point Python.  The ``~/impacts`` DiagnosticArray and the
PointStamped section points get a plain walk of their fixed layout.  Each fast path covers the
little-endian XCDR1 that rmw_fastrtps writes; anything else (big-endian, other layouts) raises
:class:`LayoutMismatch` (or ``struct.error``/``ValueError`` on short bytes), and the caller
decodes that message with the generic :mod:`.cdr` decoder and the schema stored in the file.
"""

from __future__ import annotations

import struct
from typing import Any, Dict, List, Tuple

import numpy as np

from . import cdr, schemas
from .errors import CdrError, RecordingError

_U32 = struct.Struct('<I')
_TIME = struct.Struct('<iI')
_XYZ = struct.Struct('<ddd')


class LayoutMismatch(RecordingError):
    """The bytes are not the layout the fast path expects: use the generic decoder.

    A signal between this module and the reader, which always catches it: never seen by a
    caller of :class:`~.reader.RunReader`, so not drawn in the tree of :mod:`.errors`."""


def _string(body: memoryview, o: int) -> Tuple[str, int]:
    o = (o + 3) & ~3
    (n,) = _U32.unpack_from(body, o)
    o += 4
    s = bytes(body[o:o + n - 1]).decode('utf-8') if n else ''
    return s, o + n


def _header(body: memoryview) -> Tuple[int, str, int]:
    sec, nsec = _TIME.unpack_from(body, 0)
    frame, o = _string(body, 8)
    return sec * 1_000_000_000 + nsec, frame, o


def _le_body(data: bytes) -> memoryview:
    if len(data) < 4 or data[1] != 1:
        raise LayoutMismatch('not little-endian CDR')
    return memoryview(data)[4:]


def _point_dtype(k: int) -> np.dtype:
    fields = []
    for name in ('p', 'v', 'a', 'e'):
        fields += [(name + 'n', '<u4'), (name + 'pad', '<u4'), (name, '<f8', (k,))]
    fields += [('sec', '<i4'), ('nsec', '<u4')]
    return np.dtype(fields)


def decode_joint_trajectory(data: bytes) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """One JointTrajectory CDR -> (joint_names, t_ns (n,), values (4, n, k)) without rclpy."""
    body = _le_body(data)
    stamp, _, o = _header(body)
    o = (o + 3) & ~3
    (nj,) = _U32.unpack_from(body, o)
    o += 4
    names = []
    for _ in range(nj):
        s, o = _string(body, o)
        names.append(s)
    o = (o + 3) & ~3
    (n,) = _U32.unpack_from(body, o)
    o += 4
    k = nj
    values = np.empty((4, n, k))
    t_ns = np.empty(n, dtype=np.int64)
    if n == 0:
        return tuple(names), t_ns, values
    if k == 0:
        raise LayoutMismatch('no joints')
    # First point: generic walk (its alignment depends on the strings before it).
    for j in range(4):
        o = (o + 3) & ~3
        (c,) = _U32.unpack_from(body, o)
        o += 4
        if c != k:
            raise LayoutMismatch('array length differs from joint count')
        o = (o + 7) & ~7
        values[j, 0] = np.frombuffer(body, dtype='<f8', count=k, offset=o)
        o += 8 * k
    o = (o + 3) & ~3
    sec, nsec = _TIME.unpack_from(body, o)
    o += 8
    t_ns[0] = sec * 1_000_000_000 + nsec
    if n > 1:
        if o % 8:
            raise LayoutMismatch('unaligned point')
        dt = _point_dtype(k)
        if o + (n - 1) * dt.itemsize != len(body):
            raise LayoutMismatch('size mismatch')
        pts = np.frombuffer(body, dtype=dt, count=n - 1, offset=o)
        for j, name in enumerate('pvae'):
            if not np.all(pts[name + 'n'] == k):
                raise LayoutMismatch('array length differs from joint count')
            values[j, 1:] = pts[name]
        t_ns[1:] = pts['sec'].astype(np.int64) * 1_000_000_000 + pts['nsec']
    elif o != len(body):
        raise LayoutMismatch('size mismatch')
    t_ns += stamp
    return tuple(names), t_ns, values


def trajectory_values(msg: cdr.Message) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """A decoded JointTrajectory -> (joint_names, t_ns, values (4, n, k)); NaN where a point
    lacks an array."""
    k = len(msg.joint_names)
    n = len(msg.points)
    stamp = cdr.stamp_ns(msg.header.stamp)
    values = np.full((4, n, k), np.nan)
    t_ns = np.empty(n, dtype=np.int64)
    for i, p in enumerate(msg.points):
        for j, arr in enumerate((p.positions, p.velocities, p.accelerations, p.effort)):
            if len(arr) == k:
                values[j, i] = arr
        t_ns[i] = stamp + cdr.stamp_ns(p.time_from_start)
    return tuple(msg.joint_names), t_ns, values


def trajectory_arrays(data: bytes, schema_text: str = ''
                      ) -> Tuple[Tuple[str, ...], np.ndarray, np.ndarray]:
    """Fast path, with the generic decoder (the given or installed schema) as fallback."""
    try:
        return decode_joint_trajectory(data)
    except (LayoutMismatch, struct.error, ValueError):
        text = schema_text or schemas.message_definition('trajectory_msgs/msg/JointTrajectory')
        dec = cdr.decoder_for('trajectory_msgs/msg/JointTrajectory', text)
        return trajectory_values(dec.decode(data))


def decode_diagnostic_array(data: bytes) -> Tuple[int, List[Tuple[str, Dict[str, str]]]]:
    """DiagnosticArray CDR -> (stamp_ns, [(status name, {key: value})]) without rclpy."""
    body = _le_body(data)
    stamp, _, o = _header(body)
    o = (o + 3) & ~3
    (n,) = _U32.unpack_from(body, o)
    o += 4
    out = []
    for _ in range(n):
        o += 1                                  # level (byte)
        name, o = _string(body, o)
        _, o = _string(body, o)                 # message
        _, o = _string(body, o)                 # hardware_id
        o = (o + 3) & ~3
        (m,) = _U32.unpack_from(body, o)
        o += 4
        kv = {}
        for _ in range(m):
            key, o = _string(body, o)
            value, o = _string(body, o)
            kv[key] = value
        out.append((name, kv))
    if o != len(body):
        raise LayoutMismatch('size mismatch')
    return stamp, out


def diagnostics_generic(data: bytes, schema_text: str
                        ) -> Tuple[int, List[Tuple[str, Dict[str, str]]]]:
    """DiagnosticArray CDR of any layout -> as :func:`decode_diagnostic_array`."""
    msg = cdr.decoder_for('diagnostic_msgs/msg/DiagnosticArray', schema_text).decode(data)
    return (cdr.stamp_ns(msg.header.stamp),
            [(st.name, {v.key: v.value for v in st.values}) for st in msg.status])


def decode_point_stamped(data: bytes) -> Tuple[int, float, float, float]:
    """PointStamped CDR -> (stamp_ns, x, y, z) without rclpy."""
    body = _le_body(data)
    stamp, _, o = _header(body)
    o = (o + 7) & ~7
    x, y, z = _XYZ.unpack_from(body, o)
    return stamp, x, y, z


def schema_record_text(schema: Any) -> str:
    """The ``ros2msg`` text of a schema record (a CdrError when it is not utf-8)."""
    try:
        return bytes(schema.data).decode('utf-8')
    except (AttributeError, UnicodeDecodeError) as exc:
        raise CdrError(f'unreadable schema: {exc}') from exc
