"""1-D sweeps (bifurcation diagrams) as tiles on Dask distributed.

A sweep is cut into continuation segments, and each segment is one lane whose numbers do not
depend on the lanes beside it (lanes.py).  So a tile is a run of consecutive segments
(``SEGMENTS_PER_TILE``, one block of SIMD lanes), computed on one core by
:func:`sweep.run_segments`; continuation stays serial inside each segment, exactly as in the
single-process sweep.  With fresh starts every point is its own segment and a tile is
``POINTS_PER_TILE`` points.  The sweep assembled from the tiles is therefore bit-identical
(arrays and files) to :func:`sweep.sweep` with the same segment count, however the tiles were
spread; the segment count is part of the sweep's identity, as it always was.

The cluster, the tile files (written as tiles complete, reused by ``--resume``) and the fault
handling are atlas_dask's.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import pickle
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from ...model import lanes
from ...model.layout import N_STATE
from ...model.params import GearParams
from .tiles import map_tiles
from ...dynamics.lyapunov import DEFAULT_D0
from .decide import DECISION_FIELDS
from .sweep import POINT_FIELDS, result_of, run_segments, segment_points, setup, Setup
from .sweep_result import SweepResult

SEGMENTS_PER_TILE = lanes.LW        # continuation: one block of lanes per tile
POINTS_PER_TILE = 4 * lanes.LW      # fresh starts


@dataclass(frozen=True)
class SweepTile:
    """One task: segments first .. stop-1 of the sweep given by ``args`` (picklable)."""

    args: Tuple[Any, ...]           # setup()'s positional arguments, base as a dict
    first: int
    stop: int


_SETUPS: Dict[bytes, Setup] = {}     # per worker process: the sweeps its tiles belong to


def _setup(args: Tuple[Any, ...]) -> Setup:
    """setup() of the sweep, once per process (the tables of every point take 0.1 s for
    Fig. 2(a), a tenth of a tile's time)."""
    key = hashlib.sha1(pickle.dumps(args)).digest()
    if key not in _SETUPS:
        if len(_SETUPS) >= 4:
            _SETUPS.clear()
        _SETUPS[key] = setup(GearParams(**args[0]), *args[1:])
    return _SETUPS[key]


def run_sweep_tile(tile: SweepTile) -> Dict[str, np.ndarray]:
    """The tile's points (POINT_FIELDS, in sweep order), serial lanes on one core."""
    t0 = time.process_time()
    arrays = run_segments(_setup(tile.args), tile.first, tile.stop, parallel=False)
    arrays['cpu_s'] = np.array(time.process_time() - t0)
    return arrays


def tiles_of(su: Setup, args: Tuple[Any, ...], per_tile: Optional[int] = None) -> List[SweepTile]:
    n_seg = su.seg.lo.size
    per = per_tile or (POINTS_PER_TILE if su.mode == 'fresh' else SEGMENTS_PER_TILE)
    return [SweepTile(args, a, min(a + per, n_seg)) for a in range(0, n_seg, per)]


def sweep_on_dask(client, base: GearParams, name: str, values, transient_periods: int = 300,
                  record_periods: int = 100, mode: str = 'continuation', direction: str = 'up',
                  segments: Optional[int] = None, overlap: int = 0, lyapunov: bool = False,
                  tiles_dir: str = 'sweep_tiles', resume: bool = False,
                  per_tile: Optional[int] = None,
                  on_points: Optional[Callable[[int, int], None]] = None,
                  tile_cpu_s: Optional[Dict[int, float]] = None,
                  decide: int = 0) -> SweepResult:
    """:func:`sweep.sweep` computed as tiles on ``client``'s cluster (same numbers, bit for bit).

    ``segments`` defaults as in sweep() (from this process' numba thread count), so give it
    explicitly to get the same sweep from clients on different machines.  ``on_points(done,
    reused)`` is called after every tile (progress); ``tile_cpu_s`` receives the CPU seconds
    of every tile computed (benchmarks).  ``decide``: as in sweep(), each tile deciding its
    own points (a point's decision depends on nothing else).
    """
    args = (base.to_dict(), name, np.asarray(values, dtype=np.float64), int(transient_periods),
            int(record_periods), mode, direction, segments, int(overlap), bool(lyapunov),
            DEFAULT_D0, 1.0e3, int(decide))
    su = _setup(args)
    args = args[:7] + (int(su.seg.lo.size),) + args[8:]    # the segment count, fixed here
    tiles = tiles_of(su, args, per_tile)
    n = su.values.size
    cap = int(record_periods) + 3
    state = {'d': np.full((n, cap), np.nan), 'v': np.full((n, cap), np.nan),
             'count': np.zeros(n, dtype=np.int64), 'status': np.zeros(n, dtype=np.int64),
             'lyap': np.full((n, 2), np.nan), 'state_end': np.zeros((n, N_STATE))}
    fields = POINT_FIELDS + (DECISION_FIELDS if su.decide else ())
    decision: Dict[str, np.ndarray] = {}
    done = [0, 0]

    def put(k: int, arrays: Dict[str, np.ndarray], reused: bool) -> None:
        idx = segment_points(su, tiles[k].first, tiles[k].stop)
        for f in POINT_FIELDS:
            state[f][idx] = arrays[f]
        for f in fields[len(POINT_FIELDS):]:
            if f not in decision:
                decision[f] = np.zeros((n,) + arrays[f].shape[1:], dtype=arrays[f].dtype)
            decision[f][idx] = arrays[f]
        done[0] += idx.size
        done[1] += idx.size if reused else 0
        if tile_cpu_s is not None and not reused:
            tile_cpu_s[k] = float(arrays['cpu_s'])
        if on_points:
            on_points(done[0], done[1])

    key = hashlib.sha1((su.key + f'|tile={tiles[0].stop - tiles[0].first}').encode()).hexdigest()
    t0 = time.monotonic()
    map_tiles(client, run_sweep_tile, tiles, key, tiles_dir, fields, resume, put, 'sweep')
    res = result_of(su, name, state, time.monotonic() - t0)
    res.decision = decision or None
    return res
