"""Received messages as named numpy columns, and the check that no sample is missing.

PointCloud2 blocks decode through ``gear_dyn_ros.recording.cloud_decode`` (every field a
column, the blocks concatenated); JointState gives ``<joint>_position``, ``_velocity`` and
``_effort`` per joint name, Imu ``linear_acceleration_x`` ... ``orientation_w``, WrenchStamped
``force_x`` ... ``torque_z``, Clock ``t`` alone.  ``t`` [s] is the per-sample time: the cloud's
own ``t`` field, otherwise the header stamp (or the clock value).
"""

from __future__ import annotations

from typing import Any, Dict, Iterable, List, Optional

import numpy as np

from ..recording import cloud_decode

POINTCLOUD2 = 'sensor_msgs/msg/PointCloud2'
JOINT_STATE = 'sensor_msgs/msg/JointState'
IMU = 'sensor_msgs/msg/Imu'
WRENCH = 'geometry_msgs/msg/WrenchStamped'
CLOCK = 'rosgraph_msgs/msg/Clock'
SUPPORTED = (POINTCLOUD2, JOINT_STATE, IMU, WRENCH, CLOCK)
# Within this fraction of the period a spacing is "one period" (stamps are whole ns).
PERIOD_TOLERANCE = 0.25
# A sample this close to a window edge counts as on it (float64 rounding of k / rate).
EDGE_S = 1e-9


class SampleGap(AssertionError):
    """The per-sample time of a stream jumps (or runs backwards, or stops short)."""


class Columns(dict):
    """name -> 1-D numpy array, all of one length; ``topic`` and ``period`` [s] attached."""

    def __init__(self, topic: str, data: Dict[str, np.ndarray],
                 period: Optional[float] = None) -> None:
        super().__init__(data)
        self.topic = topic
        self.period = period

    def __len__(self) -> int:
        return len(self['t']) if 't' in self else 0

    @property
    def names(self) -> List[str]:
        return list(self.keys())

    def between(self, since: float, until: Optional[float]) -> 'Columns':
        """The samples with ``since <= t < until``."""
        t = self['t']
        keep = t >= since - EDGE_S
        if until is not None:
            keep &= t < until - EDGE_S
        return Columns(self.topic, {k: v[keep] for k, v in self.items()}, self.period)


def _stamp(header: Any) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def _clouds(raw: Iterable[bytes]) -> Dict[str, np.ndarray]:
    parts: Dict[str, List[np.ndarray]] = {}
    for data in raw:
        for name, col in cloud_decode.decode(data).columns().items():
            parts.setdefault(name, []).append(col)
    return {k: np.concatenate(v) for k, v in parts.items()}


def _joint_states(msgs: List[Any], topic: str) -> Dict[str, np.ndarray]:
    if not msgs:
        return {'t': np.empty(0)}
    names = list(msgs[0].name)
    out: Dict[str, np.ndarray] = {'t': np.array([_stamp(m.header) for m in msgs])}
    for field in ('position', 'velocity', 'effort'):
        rows = [list(getattr(m, field)) for m in msgs]
        if not any(rows):
            continue
        if any(len(r) != len(names) for r in rows) or any(list(m.name) != names for m in msgs):
            raise ValueError(f'{topic}: JointState {field} or names change from message to '
                             'message; cannot make columns')
        values = np.array(rows, dtype=np.float64)
        for j, joint in enumerate(names):
            out[f'{joint}_{field}'] = values[:, j]
    return out


def _vectors(msgs: List[Any], groups: Dict[str, Any]) -> Dict[str, np.ndarray]:
    out: Dict[str, np.ndarray] = {'t': np.array([_stamp(m.header) for m in msgs])}
    for prefix, (get, axes) in groups.items():
        for axis in axes:
            out[f'{prefix}_{axis}'] = np.array([getattr(get(m), axis) for m in msgs],
                                               dtype=np.float64)
    return out


def decode(topic: str, type_name: str, raw: List[bytes], messages) -> Dict[str, np.ndarray]:
    """The columns of ``raw`` (``messages()`` gives them deserialised, for the non-clouds)."""
    if type_name == POINTCLOUD2:
        return _clouds(raw)
    if type_name == JOINT_STATE:
        return _joint_states(messages(), topic)
    if type_name == IMU:
        xyz = ('x', 'y', 'z')
        return _vectors(messages(), {
            'linear_acceleration': (lambda m: m.linear_acceleration, xyz),
            'angular_velocity': (lambda m: m.angular_velocity, xyz),
            'orientation': (lambda m: m.orientation, xyz + ('w',))})
    if type_name == WRENCH:
        xyz = ('x', 'y', 'z')
        return _vectors(messages(), {'force': (lambda m: m.wrench.force, xyz),
                                     'torque': (lambda m: m.wrench.torque, xyz)})
    if type_name == CLOCK:
        return {'t': np.array([m.clock.sec + m.clock.nanosec * 1e-9 for m in messages()])}
    raise ValueError(f'{topic}: collect() makes columns of {", ".join(SUPPORTED)}, not '
                     f'{type_name}')


def check_spacing(cols: Columns, period: float, since: Optional[float] = None,
                  until: Optional[float] = None) -> None:
    """:class:`SampleGap` unless consecutive ``t`` are one ``period`` apart, the first sample
    lies within a period of ``since`` and the last within a period of ``until`` (each end
    checked when given)."""
    t = cols['t']
    name = cols.topic
    tol = PERIOD_TOLERANCE * period
    if len(t) == 0:
        raise SampleGap(f'{name}: no samples in [{since or 0.0:.6f}, {until:.6f}) s'
                        if until is not None else f'{name}: no samples')
    dt = np.diff(t)
    bad = np.flatnonzero(np.abs(dt - period) > tol)
    if len(bad):
        i = int(bad[0])
        what = ('runs backwards' if dt[i] < 0 else 'repeats' if dt[i] <= tol else
                f'jumps by {dt[i] * 1e3:.4g} ms ({int(round(dt[i] / period)) - 1} samples '
                'missing)')
        raise SampleGap(f'{name}: gap in the per-sample time: t {what} between '
                        f'{t[i]:.9f} s and {t[i + 1]:.9f} s (period {period * 1e3:.4g} ms; '
                        f'{len(bad)} such place(s) in {len(t)} samples)')
    if since is not None and t[0] - since > period + tol:
        raise SampleGap(f'{name}: gap in the per-sample time: the first sample is at '
                        f'{t[0]:.9f} s, {(t[0] - since) * 1e3:.4g} ms after the start '
                        f'{since:.9f} s (period {period * 1e3:.4g} ms)')
    if until is not None and until - t[-1] > period + tol:
        raise SampleGap(f'{name}: gap in the per-sample time: the last sample is at '
                        f'{t[-1]:.9f} s, {(until - t[-1]) * 1e3:.4g} ms before the end '
                        f'{until:.9f} s (period {period * 1e3:.4g} ms)')


def median_period(t: np.ndarray) -> Optional[float]:
    """The typical spacing of ``t`` (None with fewer than two samples)."""
    if len(t) < 2:
        return None
    return float(np.median(np.diff(t)))
