"""The numpy views a recording is read into, and how each recorded layout becomes them.

Why apart from the reader: the reader finds and decodes messages; what a column set or a list
of decoded rows means (which field is delta, how event codes become names, how older files'
JointTrajectory, PointStamped and DiagnosticArray streams map onto the same arrays) is the
layout's business, and is the same whichever file the columns came from.  Every builder takes
the file's path and topic only to name them in its :class:`McapReadError`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from .errors import McapReadError
from .. import contract

# uint8 codes of the ~/events cloud (contract/events.py), as names indexed by code
KIND_NAMES = tuple(contract.KIND_NAMES[k] for k in range(len(contract.KIND_NAMES)))
CHANNEL_NAMES = contract.CHANNEL_NAMES
Statuses = List[Tuple[str, Dict[str, str]]]     # one DiagnosticArray: [(name, {key: value})]


@dataclass
class SampleArrays:
    """Full-rate samples; columns of the (n, 7) arrays follow contract.JOINT_NAMES."""

    t: np.ndarray
    delta: np.ndarray
    delta_dot: np.ndarray
    delta_ddot: np.ndarray
    mesh_force: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    effort: np.ndarray
    joint_names: Tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class PoincareArrays:
    t: np.ndarray
    delta: np.ndarray
    delta_dot: np.ndarray
    mesh_force: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class EventArrays:
    t: np.ndarray
    kind: np.ndarray
    channel: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    delta: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class DaqArrays:
    """The virtual DAQ: sample times and one array per channel (engineering units)."""

    t: np.ndarray                       # [s], on t0 + k / rate
    channels: Dict[str, np.ndarray]     # name -> values (float32 as recorded)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def rate(self) -> float:
        """Sample rate [Hz] from the median spacing (nan with fewer than 2 samples)."""
        return 1.0 / float(np.median(np.diff(self.t))) if self.t.shape[0] > 1 else math.nan


# --- PointCloud2 columns (contract/layouts.py) ----------------------------------------------

def samples_from_columns(path: str, topic: str, c: Dict[str, np.ndarray]) -> SampleArrays:
    """BLOCK_LAYOUT columns -> SampleArrays (positions etc. in contract.JOINT_NAMES order)."""
    if not c:
        z = np.empty(0)
        e = np.empty((0, len(contract.JOINT_NAMES)))
        return SampleArrays(t=z, delta=z, delta_dot=z, delta_ddot=z, mesh_force=z,
                            positions=e, velocities=e, accelerations=e, effort=e,
                            joint_names=contract.JOINT_NAMES)
    axes = ('x1', 'y1', 'z1', 'x2', 'y2', 'z2')
    try:
        pos = np.column_stack([c['delta']] + [c[a] for a in axes])
        vel = np.column_stack([c['delta_dot']] + [c[a + '_dot'] for a in axes])
        acc = np.column_stack([c['delta_ddot']] + [c[a + '_ddot'] for a in axes])
        t, force = c['t'], c['mesh_force']
    except KeyError as exc:
        raise McapReadError(f'{path}: {topic} clouds lack the block field {exc}') from exc
    effort = np.full(pos.shape, np.nan)
    effort[:, 0] = force
    return SampleArrays(t=t, delta=pos[:, 0].copy(), delta_dot=vel[:, 0].copy(),
                        delta_ddot=acc[:, 0].copy(), mesh_force=force, positions=pos,
                        velocities=vel, accelerations=acc, effort=effort,
                        joint_names=contract.JOINT_NAMES)


def poincare_from_columns(path: str, topic: str, cols: Dict[str, np.ndarray]
                          ) -> PoincareArrays:
    """POINCARE_LAYOUT columns -> PoincareArrays (NaN for a field the clouds lack)."""
    n = len(cols.get('t', ()))
    get = (lambda k: cols[k] if k in cols else np.full(n, np.nan))
    if n and 't' not in cols:
        raise McapReadError(f'{path}: {topic} clouds have no t field')
    return PoincareArrays(t=get('t') if n else np.empty(0), delta=get('delta'),
                          delta_dot=get('delta_dot'), mesh_force=get('mesh_force'))


def events_from_columns(path: str, topic: str, c: Dict[str, np.ndarray]) -> EventArrays:
    """EVENT_LAYOUT columns -> EventArrays with kind and channel names."""
    if not c:
        z = np.empty(0)
        return EventArrays(t=z, kind=np.array([], dtype=str), channel=np.array([], dtype=str),
                           velocity=z, position=z, delta=z)
    try:
        kinds = np.array(KIND_NAMES + ('',), dtype=object)
        chans = np.array(CHANNEL_NAMES + ('',), dtype=object)
        k = np.minimum(c['kind'].astype(np.int64), len(KIND_NAMES))
        ch = np.minimum(c['channel'].astype(np.int64), len(CHANNEL_NAMES))
        return EventArrays(t=c['t'], kind=kinds[k].astype(str), channel=chans[ch].astype(str),
                           velocity=c['velocity'], position=c['position'], delta=c['delta'])
    except KeyError as exc:
        raise McapReadError(f'{path}: {topic} clouds lack the event field {exc}') from exc


def daq_from_columns(path: str, sources: Sequence[Tuple[str, Dict[str, np.ndarray]]]
                     ) -> DaqArrays:
    """(channel-name prefix, DAQ_LAYOUT columns) per DAQ topic -> one DaqArrays; the topics
    must share their sample times."""
    t: Optional[np.ndarray] = None
    channels: Dict[str, np.ndarray] = {}
    for prefix, cols in sources:
        if not cols:
            continue
        if 't' not in cols:
            raise McapReadError(f'{path}: DAQ clouds without a t field')
        if t is None:
            t = cols['t']
        elif not np.array_equal(t, cols['t']):
            raise McapReadError(f'{path}: the DAQ clouds disagree in their times')
        channels.update({prefix + k: v for k, v in cols.items() if k != 't'})
    return DaqArrays(t=np.empty(0) if t is None else t, channels=channels)


# --- decoded messages of older files ----------------------------------------------------------

def samples_from_trajectories(path: str, topic: str, names: Tuple[str, ...],
                              ts: List[np.ndarray], vals: List[np.ndarray]) -> SampleArrays:
    """JointTrajectory blocks ((n,) t_ns and (4, n, k) values each) -> time-sorted
    SampleArrays; column 0 of each (n, k) array is the mesh channel."""
    k = len(names) if names else len(contract.JOINT_NAMES)
    if ts:
        if len({v.shape[2] for v in vals}) != 1:
            raise McapReadError(f'{path}: {topic} blocks differ in joint count')
        t_ns = np.concatenate(ts)
        v = np.concatenate(vals, axis=1)
        order = np.argsort(t_ns, kind='stable')
        if np.any(order != np.arange(order.shape[0])):
            t_ns, v = t_ns[order], v[:, order]
    else:
        t_ns, v = np.empty(0, dtype=np.int64), np.empty((4, 0, k))
    t = t_ns * 1e-9
    if v.shape[2] == 0:
        raise McapReadError(f'{path}: {topic} blocks name no joints')
    return SampleArrays(t=t, delta=v[0, :, 0].copy(), delta_dot=v[1, :, 0].copy(),
                        delta_ddot=v[2, :, 0].copy(), mesh_force=v[3, :, 0].copy(),
                        positions=v[0], velocities=v[1], accelerations=v[2], effort=v[3],
                        joint_names=names)


def poincare_from_rows(rows: List[Tuple[int, float, float, float]]) -> PoincareArrays:
    """PointStamped section points as (stamp_ns, x = delta, y = delta_dot, z = F_n) ->
    time-sorted PoincareArrays."""
    a = np.array(rows, dtype=np.float64).reshape(-1, 4)
    ns = np.array([r[0] for r in rows], dtype=np.int64)
    order = np.argsort(ns, kind='stable')
    a = a[order]
    return PoincareArrays(t=ns[order] * 1e-9, delta=a[:, 1].copy(),
                          delta_dot=a[:, 2].copy(), mesh_force=a[:, 3].copy())


def events_from_statuses(arrays: Iterable[Tuple[int, Statuses]]) -> EventArrays:
    """~/impacts DiagnosticArrays as (stamp_ns, statuses), one status per event with the
    values contract.EVENT_KEYS -> time-sorted EventArrays."""
    t, kind, chan, vel, pos, dl = [], [], [], [], [], []
    for stamp, statuses in arrays:
        hdr = stamp * 1e-9
        for name, kv in statuses:
            t.append(_float(kv.get('time'), hdr))
            kind.append(kv.get('kind', ''))
            channel = kv.get('channel', '')
            if not channel and name.startswith('gear_dyn/'):
                channel = name[len('gear_dyn/'):]
            chan.append(channel)
            vel.append(_float(kv.get('velocity')))
            pos.append(_float(kv.get('position')))
            dl.append(_float(kv.get('delta')))
    order = np.argsort(np.array(t, dtype=np.float64), kind='stable')

    def arr(x: List[Any], dtype: Any = np.float64) -> np.ndarray:
        return np.array(x, dtype=dtype)[order] if x else np.array([], dtype=dtype)

    return EventArrays(t=arr(t), kind=arr(kind, str), channel=arr(chan, str),
                       velocity=arr(vel), position=arr(pos), delta=arr(dl))


def _float(v: Optional[str], default: float = float('nan')) -> float:
    if v is None or v == '':
        return default
    try:
        return float(v)
    except ValueError:
        return default
