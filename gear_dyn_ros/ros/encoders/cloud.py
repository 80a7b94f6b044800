"""Vectorised CDR encoders for sensor_msgs/PointCloud2: one message per chunk, binary fields.

Why PointCloud2: it is the standard message for "a table of n records with named, typed
fields" (PointField), carries a Header (stamp, frame), is shown by RViz and Foxglove and read by
every ROS tool, and its data is one byte blob, so a whole chunk is one numpy structured array
and one ``tobytes()``.  The layouts the node uses (section points, contact events, the full-
rate block, DAQ channels) are named in ``contract/layouts.py``; ``recording/cloud_decode.py``
reads any of them back without rclpy.  Units are SI, given per field in ``CloudLayout.units``
and docs/stream.md.
"""

from __future__ import annotations

from typing import Dict, Mapping, Sequence, Tuple

import numpy as np

from ...contract import layouts
from .cdr import ENCAPSULATION, Layout, split_stamp

# sensor_msgs/msg/PointField datatype constants
POINT_FIELD_TYPES = {'i1': 1, 'u1': 2, 'i2': 3, 'u2': 4, 'i4': 5, 'u4': 6, 'f4': 7, 'f8': 8}


class CloudLayout:
    """Named fields, naturally aligned, in the given order; ``point_step`` padded to the widest.

    ``fields`` are ``(name, numpy type, unit)``, e.g. ``('t', 'f8', 's')``.
    """

    def __init__(self, fields: Sequence[Tuple[str, str, str]]) -> None:
        names = [f[0] for f in fields]
        if len(set(names)) != len(names):
            raise ValueError(f'duplicate field names: {names}')
        offsets, offset, widest = [], 0, 1
        for name, kind, _ in fields:
            kind = np.dtype(kind).str.lstrip('<>|=')
            if kind not in POINT_FIELD_TYPES:
                raise ValueError(f'{name}: PointField has no type for {kind!r}')
            size = np.dtype(kind).itemsize
            offset += (-offset) % size
            offsets.append(offset)
            offset += size
            widest = max(widest, size)
        self.names: Tuple[str, ...] = tuple(names)
        self.kinds: Tuple[str, ...] = tuple(np.dtype(f[1]).str.lstrip('<>|=') for f in fields)
        self.units: Dict[str, str] = {f[0]: f[2] for f in fields}
        self.offsets: Tuple[int, ...] = tuple(offsets)
        self.point_step = offset + (-offset) % widest
        self.dtype = np.dtype({'names': list(self.names),
                               'formats': ['<' + k for k in self.kinds],
                               'offsets': list(self.offsets), 'itemsize': self.point_step})


class CloudEncoder:
    """Unordered (height 1) PointCloud2 messages of one layout and frame.

    The byte prefix (header up to the data length) is a template; per message only the stamp,
    width, row_step and data length change.  ``is_dense`` is true: no point is invalid.
    """

    def __init__(self, frame_id: str, layout: CloudLayout) -> None:
        self.frame_id = frame_id
        self.layout = layout
        lay = Layout()
        lay.header(frame_id)
        lay.u32(1)                                  # height
        lay.u32(0, 'width')
        lay.u32(len(layout.names))
        for name, kind, off in zip(layout.names, layout.kinds, layout.offsets):
            lay.string(name)
            lay.u32(off)
            lay.u8(POINT_FIELD_TYPES[kind])
            lay.u32(1)                              # count
        lay.u8(0)                                   # is_bigendian
        lay.u32(layout.point_step)
        lay.u32(0, 'row_step')
        lay.u32(0, 'data_len')
        self._prefix = np.frombuffer(ENCAPSULATION + bytes(lay.buf), dtype=np.uint8)
        self._prefix_dtype = lay.dtype(shift=len(ENCAPSULATION))

    def points(self, n: int) -> np.ndarray:
        """A zeroed structured array of n points to fill column by column."""
        return np.zeros(n, dtype=self.layout.dtype)

    def encode_points(self, stamp_ns: int, points: np.ndarray) -> bytes:
        if points.dtype != self.layout.dtype:
            raise ValueError('points must have this encoder\'s layout dtype')
        n = len(points)
        head = self._prefix.copy()
        view = head.view(self._prefix_dtype)
        view['sec'], view['nanosec'] = split_stamp(np.array([stamp_ns]))
        view['width'] = n
        view['row_step'] = n * self.layout.point_step
        view['data_len'] = n * self.layout.point_step
        return b''.join((head.tobytes(), points.tobytes(), b'\x01'))

    def encode(self, stamp_ns: int, columns: Mapping[str, np.ndarray]) -> bytes:
        """One message from one array per field (all of the same length)."""
        missing = set(self.layout.names) - set(columns)
        extra = set(columns) - set(self.layout.names)
        if missing or extra:
            raise ValueError(f'columns must be exactly {self.layout.names}: '
                             f'missing {sorted(missing)}, unknown {sorted(extra)}')
        lengths = {len(np.atleast_1d(columns[n])) for n in self.layout.names}
        if len(lengths) != 1:
            raise ValueError(f'columns of different lengths: {sorted(lengths)}')
        pts = self.points(lengths.pop())
        for name in self.layout.names:
            pts[name] = columns[name]
        return self.encode_points(stamp_ns, pts)


# -- the node's layouts (contract/layouts.py names their fields) ---------------------------
POINCARE_LAYOUT = CloudLayout(layouts.POINCARE_FIELDS)
EVENT_LAYOUT = CloudLayout(layouts.EVENT_FIELDS)
BEARING_AXES = layouts.BEARING_AXES
BLOCK_LAYOUT = CloudLayout(layouts.BLOCK_FIELDS)


def daq_layout(channels: Sequence[Tuple[str, str]], kind: str = 'f4') -> CloudLayout:
    """DAQ block: float64 sample time ``t`` plus one field per (name, unit) channel."""
    return CloudLayout(layouts.daq_fields(channels, kind))


def poincare_columns(section, b_c: float, omega_n: float) -> Dict[str, np.ndarray]:
    """Columns of POINCARE_LAYOUT from a ``model.Samples`` of section points."""
    return {'x': section.delta / b_c, 'y': section.delta_dot / (b_c * omega_n),
            'z': np.zeros(len(section)), 't': section.t, 'delta': section.delta,
            'delta_dot': section.delta_dot, 'mesh_force': section.mesh_force}


def event_columns(events, delta: np.ndarray) -> Dict[str, np.ndarray]:
    """Columns of EVENT_LAYOUT from ``model.Events`` (in time order) and delta at each."""
    return {'t': events.t, 'velocity': events.velocity, 'position': events.position,
            'delta': delta, 'kind': events.kind, 'channel': events.channel}


def block_columns(samples) -> Dict[str, np.ndarray]:
    """Columns of BLOCK_LAYOUT from a ``model.Samples`` chunk."""
    cols = {'t': samples.t, 'delta': samples.delta, 'delta_dot': samples.delta_dot,
            'delta_ddot': samples.delta_ddot, 'mesh_force': samples.mesh_force,
            'phi': samples.phi}
    for i, a in enumerate(BEARING_AXES):
        cols[a] = samples.disp[:, i]
        cols[a + '_dot'] = samples.vel[:, i]
        cols[a + '_ddot'] = samples.acc[:, i]
    return cols
