"""2-D regime atlases: two parameters on a grid, every point classified, computed in tiles.

An atlas is a grid ``x`` (columns) by ``y`` (rows) of parameter values.  With continuation
(the default) each row is a continuation sweep along x (the state is carried from point to
point, as in a slow experiment); with fresh starts every point starts from the static
equilibrium.  The grid is cut into tiles of rows (and, for fresh starts, of columns); a tile is
one call of :func:`run_tile`, a pure function of its :class:`TileSpec` that runs its points as
lanes of the SIMD kernel on one core.  So a tile's numbers do not depend on where it runs, and
the assembled atlas is the same bit for bit however the tiles were spread (atlas_dask.py).

Per point: the period nT from the section points, the largest Lyapunov exponent and its error
(``lyapunov=True``), the motion class, the impact regime from the contact events counted by
the kernel, the peak mesh force [N] and the RMS housing (bearing) acceleration [m/s^2].
"""

from __future__ import annotations

from dataclasses import dataclass, field
import hashlib
import json
import math
import os
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ...model import kernel, lanes
from ...model.derived import derive, lane_refusal, lane_table, static_equilibrium
from ...model.layout import PHI, T_COS
from ...model.params import GearParams, STRUCTURAL, UNITS
from ...dynamics import poincare as pc
from ...dynamics.lyapunov import DEFAULT_D0
from .errors import ExploreError
from .points import Plan, run_points, STATUS_OK
from .sweep import point_params

TILE_ROWS = lanes.LW        # rows per tile: one block of lanes
TILE_COLS = 4 * lanes.LW    # columns per tile with fresh starts (rows x cols lanes)
MAX_MEMORY_FRACTION = 0.5   # of the available memory the assembled atlas may take

REGIME_NAMES = ('none', 'single-sided', 'double-sided', 'bearing contact')
REGIME_NONE, REGIME_SINGLE, REGIME_DOUBLE, REGIME_BEARING = range(4)


@dataclass(frozen=True)
class Axis:
    """One grid axis: a live scalar model parameter over ``count`` evenly spaced values."""

    name: str
    start: float
    stop: float
    count: int

    @property
    def values(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.count)

    @property
    def unit(self) -> str:
        return UNITS.get(self.name, '1')

    @classmethod
    def parse(cls, text: str) -> 'Axis':
        """``name:start:stop:count``, e.g. ``omega_h:0.2:2.3:421``."""
        parts = text.split(':')
        if len(parts) != 4:
            raise ExploreError(f'axis {text!r}: expected name:start:stop:count')
        name = parts[0].strip()
        try:
            start, stop = float(parts[1]), float(parts[2])
            count = int(parts[3])
        except ValueError:
            raise ExploreError(f'axis {text!r}: start and stop must be numbers and count an '
                               f'integer') from None
        return cls(name, start, stop, count)

    def check(self, base: GearParams) -> None:
        """Clear errors for an unknown or read-only parameter or an empty/inverted range."""
        if self.name in STRUCTURAL:
            raise ExploreError(f'axis {self.name!r}: read-only (structural) parameter; an atlas '
                               f'varies live parameters only')
        if not (math.isfinite(self.start) and math.isfinite(self.stop)):
            raise ExploreError(f'axis {self.name!r}: start and stop must be finite')
        if self.count < 1:
            raise ExploreError(f'axis {self.name!r}: empty range (count {self.count})')
        if self.count > 1 and not self.stop > self.start:
            raise ExploreError(f'axis {self.name!r}: inverted or empty range {self.start} .. '
                               f'{self.stop} (need start < stop)')
        for v in (self.start, self.stop):
            point_params(base, self.name, v)        # unknown names and bounds: ValueError


@dataclass(frozen=True)
class TileSpec:
    """Everything a tile needs (picklable, small): which points and how to run them."""

    base: Dict[str, Any]            # GearParams.to_dict()
    x: Axis
    y: Axis
    rows: Tuple[int, ...]
    cols: Tuple[int, ...]
    continuation: bool
    transient_periods: int
    record_periods: int
    lyapunov: bool
    d0: float = DEFAULT_D0
    limit: float = 1.0e3


@dataclass
class AtlasSpec:
    """The whole atlas: axes, mode, periods; its identity key decides what --resume reuses."""

    base: GearParams
    x: Axis
    y: Axis
    continuation: bool = True
    transient_periods: int = 300
    record_periods: int = 100
    lyapunov: bool = False
    tile_rows: int = TILE_ROWS
    tile_cols: int = TILE_COLS
    extra: Dict[str, Any] = field(default_factory=dict)

    def config(self) -> Dict[str, Any]:
        return {'base_params': self.base.to_dict(), 'x': vars(self.x), 'y': vars(self.y),
                'mode': 'continuation' if self.continuation else 'fresh',
                'transient_periods': int(self.transient_periods),
                'record_periods': int(self.record_periods), 'lyapunov': bool(self.lyapunov),
                'tile_rows': int(self.tile_rows), 'tile_cols': int(self.tile_cols),
                'd0': DEFAULT_D0}

    def key(self) -> str:
        return hashlib.sha1(json.dumps(self.config(), sort_keys=True).encode()).hexdigest()

    def check(self) -> None:
        """Every input checked before any work starts (ValueError with the reason)."""
        self.x.check(self.base)
        self.y.check(self.base)
        if self.x.name == self.y.name:
            raise ExploreError(f'x and y are both {self.x.name!r}')
        names = (self.x.name, self.y.name)
        if 'load_coefficient' in names and 'lambda_e' in names:
            raise ExploreError('load_coefficient sets lambda_e: do not vary both')
        if self.transient_periods < 0 or self.record_periods < 4:
            raise ExploreError('need --transient >= 0 and --record >= 4 mesh periods')
        if self.tile_rows < 1 or self.tile_cols < 1:
            raise ExploreError('tile sizes must be >= 1')
        for yv in (self.y.start, self.y.stop):       # corners: combined bounds
            for xv in (self.x.start, self.x.stop):
                p = point_params(point_params(self.base, self.y.name, yv), self.x.name, xv)
                why = lane_refusal(p)   # axes are linear: set inside means set at a corner
                if why:
                    raise ExploreError(f'{self.x.name} = {xv:g}, {self.y.name} = {yv:g}: {why}')

    def memory_bytes(self) -> int:
        """What the assembled atlas holds (section points dominate), plus one tile in flight."""
        n = self.x.count * self.y.count
        cap = self.record_periods + 3
        per_point = 8 * (2 * cap + 16)
        cols = self.x.count if self.continuation else self.tile_cols
        tile = 8 * (4 * cap + 64) * self.tile_rows * cols
        return n * per_point * 2 + tile

    def tiles(self) -> List[TileSpec]:
        rows = list(range(self.y.count))
        cols = list(range(self.x.count))
        col_groups = ([tuple(cols)] if self.continuation else
                      [tuple(cols[i:i + self.tile_cols])
                       for i in range(0, len(cols), self.tile_cols)])
        out = []
        for r in range(0, len(rows), self.tile_rows):
            for cg in col_groups:
                out.append(TileSpec(self.base.to_dict(), self.x, self.y,
                                    tuple(rows[r:r + self.tile_rows]), cg, self.continuation,
                                    int(self.transient_periods), int(self.record_periods),
                                    bool(self.lyapunov)))
        return out


def _point(base: GearParams, spec: TileSpec, row: int, col: int) -> GearParams:
    by = point_params(base, spec.y.name, float(spec.y.values[row]))
    return point_params(by, spec.x.name, float(spec.x.values[col]))


def _plan(spec: TileSpec, spp: int) -> Plan:
    return Plan(spec.transient_periods * spp, spec.record_periods * spp, spp, spec.lyapunov,
                spec.d0, spec.limit, True, True)


def _start(plist: List[GearParams]) -> lanes.LaneCarry:
    """Lanes at the static equilibrium of their first point, phase and tau zero."""
    y0 = np.stack([static_equilibrium(p) for p in plist])
    y0[:, PHI] = 0.0
    carry = lanes.new_carry(y0)
    carry.trig[:] = 0.0
    carry.trig[T_COS] = 1.0
    return carry


def run_tile(spec: TileSpec) -> Dict[str, np.ndarray]:
    """Compute one tile on one core (serial lanes); arrays indexed [row, col] of the tile.

    ``cpu_s`` is the CPU time the tile took (for scaling estimates; not part of the result).
    """
    cpu0 = time.process_time()
    base = GearParams(**spec.base)
    R, C = len(spec.rows), len(spec.cols)
    plan = _plan(spec, base.steps_per_period)
    cap = spec.record_periods + 3
    res = {'d': np.full((R, C, cap), np.nan), 'v': np.full((R, C, cap), np.nan),
           'count': np.zeros((R, C), np.int64), 'status': np.zeros((R, C), np.int64),
           'lyap': np.full((R, C, 2), np.nan),
           'kinds': np.zeros((R, C, kernel.N_KINDS), np.int64),
           'stats': np.zeros((R, C, lanes.N_STATS))}
    if spec.continuation:
        batches = [[(r, c) for r in range(R)] for c in range(C)]
        carry = _start([_point(base, spec, spec.rows[r], spec.cols[0]) for r in range(R)])
    else:
        batches = [[(r, c) for r in range(R) for c in range(C)]]
        carry = None
    for batch in batches:
        plist = [_point(base, spec, spec.rows[r], spec.cols[c]) for r, c in batch]
        if carry is None:
            carry = _start(plist)
        P = lane_table(plist, 'atlas')
        h = np.array([derive(p).step for p in plist])
        eq = np.stack([static_equilibrium(p) for p in plist])
        out = run_points(carry, P, h, eq, plan)
        for j, (r, c) in enumerate(batch):
            res['d'][r, c] = out.d[j]
            res['v'][r, c] = out.v[j]
            res['count'][r, c] = out.count[j]
            res['status'][r, c] = out.status[j]
            res['lyap'][r, c] = out.lyap[j]
            res['kinds'][r, c] = out.kinds[j]
            res['stats'][r, c] = out.stats[j]
    res['cpu_s'] = np.array(time.process_time() - cpu0)
    return res


@dataclass
class AtlasResult:
    """The assembled atlas, arrays indexed [y row, x column]."""

    spec: AtlasSpec
    d: np.ndarray
    v: np.ndarray
    count: np.ndarray
    status: np.ndarray
    lyap: np.ndarray
    kinds: np.ndarray
    stats: np.ndarray
    elapsed_s: float = 0.0
    tile_cpu_s: Dict[int, float] = field(default_factory=dict)     # tiles computed this run
    _cache: Dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def empty(cls, spec: AtlasSpec) -> 'AtlasResult':
        ny, nx, cap = spec.y.count, spec.x.count, spec.record_periods + 3
        return cls(spec, np.full((ny, nx, cap), np.nan), np.full((ny, nx, cap), np.nan),
                   np.zeros((ny, nx), np.int64), np.zeros((ny, nx), np.int64),
                   np.full((ny, nx, 2), np.nan), np.zeros((ny, nx, kernel.N_KINDS), np.int64),
                   np.zeros((ny, nx, lanes.N_STATS)))

    def put(self, tile: TileSpec, arrays: Dict[str, np.ndarray]) -> None:
        ix = np.ix_(tile.rows, tile.cols)
        for name in ('d', 'v', 'count', 'status', 'lyap', 'kinds', 'stats'):
            getattr(self, name)[ix] = arrays[name]
        self._cache.clear()

    # -- per-point quantities -----------------------------------------------------------------
    @property
    def period(self) -> np.ndarray:
        """nT (n >= 1), 0 = no period up to pc.N_MAX, -1 = diverged."""
        if 'period' not in self._cache:
            ny, nx, cap = self.d.shape
            per = pc.detect_periods(self.d.reshape(-1, cap), self.v.reshape(-1, cap))
            per = np.where(self.status.reshape(-1) == STATUS_OK, per, -1)
            self._cache['period'] = per.reshape(ny, nx)
        return self._cache['period']

    @property
    def labels(self) -> np.ndarray:
        """Motion class per point (1T, 2T, ..., chaotic, quasi-periodic, unresolved, diverged).

        TODO(lead, at the merge with classify): take the classifier from analysis/classify.py;
        until then the sweep's label_points, the same rule the bifurcation tool uses.
        """
        if 'labels' not in self._cache:
            from .sweep_result import SweepResult
            ny, nx, cap = self.d.shape
            flat = SweepResult(name='atlas', values=np.zeros(ny * nx),
                               d=self.d.reshape(-1, cap), v=self.v.reshape(-1, cap),
                               count=self.count.reshape(-1), status=self.status.reshape(-1),
                               lyap=self.lyap.reshape(-1, 2) if self.spec.lyapunov else None)
            self._cache['labels'] = np.array(flat.labels, dtype=object).reshape(ny, nx)
        return self._cache['labels']

    @property
    def regime(self) -> np.ndarray:
        """Impact regime code (REGIME_NAMES) from the contact events of the record.

        Double-sided when back-side impacts occurred, else single-sided when the drive-side
        teeth separated and re-impacted, else bearing contact when a bearing crossed its
        clearance, else none.  TODO(lead): classify.py's impact-regime function at the merge.
        """
        k = self.kinds
        out = np.full(self.count.shape, REGIME_NONE, np.int64)
        out[k[..., kernel.BEARING_CONTACT] > 0] = REGIME_BEARING
        out[k[..., kernel.DRIVE_IMPACT] > 0] = REGIME_SINGLE
        out[k[..., kernel.BACK_IMPACT] > 0] = REGIME_DOUBLE
        return out

    def per_period(self, kind: int) -> np.ndarray:
        """Events of one kind per recorded mesh period."""
        return self.kinds[..., kind] / float(self.spec.record_periods)

    @property
    def max_mesh_force(self) -> np.ndarray:
        """Peak mesh force k(t) f(delta) + c_m delta' over the record at step ends [N]."""
        d = derive(self.spec.base)
        f = self.stats[..., lanes.S_FORCE_MAX] * d.k_m * d.b_c
        return np.where(self.status == STATUS_OK, f, np.nan)

    @property
    def housing_acc_rms(self) -> np.ndarray:
        """RMS over the record and the six bearing axes of the housing acceleration [m/s^2]."""
        d = derive(self.spec.base)
        n = np.maximum(self.stats[..., lanes.S_STEPS], 1.0)
        with np.errstate(invalid='ignore'):
            a = np.sqrt(self.stats[..., lanes.S_ACC2] / (6.0 * n)) * d.b_c * d.omega_n ** 2
        return np.where(self.status == STATUS_OK, a, np.nan)


def available_memory() -> int:
    """MemAvailable of /proc/meminfo [bytes] (free pages where that file does not exist)."""
    try:
        with open('/proc/meminfo', encoding='ascii') as f:
            for line in f:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf('SC_AVPHYS_PAGES') * os.sysconf('SC_PAGE_SIZE')


def check_memory(spec: AtlasSpec, available: Optional[int] = None) -> None:
    """ValueError if the atlas would take more than MAX_MEMORY_FRACTION of free memory."""
    if available is None:
        available = available_memory()
    need = spec.memory_bytes()
    if need > MAX_MEMORY_FRACTION * available:
        raise ExploreError(f'too many points for the memory: {spec.x.count} x {spec.y.count} '
                           f'points with {spec.record_periods} recorded periods need about '
                           f'{need / 2**30:.1f} GiB, {available / 2**30:.1f} GiB are free; '
                           f'use fewer points or --record periods')
