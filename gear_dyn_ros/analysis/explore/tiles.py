"""Tiles on Dask distributed: an embedded LocalCluster on 127.0.0.1, or a scheduler.

The atlas (:func:`run_atlas`) and the 1-D sweeps of sweep_dask share this: the cluster
(:func:`connect`), the tile files and :func:`map_tiles`.  Each tile is one task (one core).
The client writes every tile's arrays to ``<out>/tiles/`` as soon as the tile completes
(atomically: temporary file, then rename), so

* a worker killed mid-run loses only its tiles in flight: the scheduler re-runs them on the
  workers left (Dask's own fault tolerance; ``retries`` covers exceptions too);
* a client killed mid-run and started again with ``resume=True`` loads the tiles already
  written (checked against the atlas' identity key) and submits only the others.

A tile is a pure function of its specification, so the result is bit-identical however the
tiles were spread.
"""

from __future__ import annotations

import logging
import os
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from .atlas import AtlasResult, AtlasSpec, run_tile, TileSpec

TILE_FIELDS = ('d', 'v', 'count', 'status', 'lyap', 'kinds', 'stats')
DEFAULT_TIMEOUT_S = 10.0


class SchedulerUnreachable(ConnectionError):
    """The scheduler given with --scheduler did not answer within the time-out."""


def connect(scheduler: Optional[str] = None, workers: int = 2, dashboard: bool = False,
            timeout: float = DEFAULT_TIMEOUT_S):
    """(client, cluster or None): join ``scheduler`` or start a LocalCluster on 127.0.0.1.

    The embedded cluster has ``workers`` single-threaded worker processes (one tile per core),
    everything bound to 127.0.0.1.  Its dashboard is off unless ``dashboard``, then on
    127.0.0.1:8787; without it the scheduler's plain HTTP endpoints (health, metrics) take a
    free loopback port instead of 8787, so that concurrent atlases do not collide.
    """
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout=timeout), None
        except (OSError, TimeoutError) as exc:
            raise SchedulerUnreachable(
                f'cannot reach the Dask scheduler at {scheduler} within {timeout:g} s ({exc}); '
                f'start one with "dask scheduler --host 127.0.0.1 --port 8786" or drop '
                f'--scheduler to use an embedded cluster') from None
    http = {'dashboard': bool(dashboard),
            'dashboard_address': '127.0.0.1:8787' if dashboard else '127.0.0.1:0'}
    cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=http['dashboard_address'],
                           worker_dashboard_address=None, scheduler_kwargs=http,
                           silence_logs=logging.ERROR)
    return Client(cluster, timeout=timeout), cluster


def tile_path(tiles_dir: str, k: int) -> str:
    return os.path.join(tiles_dir, f'tile_{k:05d}.npz')


def write_tile(tiles_dir: str, k: int, key: str, arrays: Dict[str, np.ndarray],
               fields: Sequence[str] = TILE_FIELDS) -> None:
    """Atomically: a kill never leaves half a tile file."""
    path = tile_path(tiles_dir, k)
    tmp = path + '.tmp.npz'
    np.savez(tmp, key=key, **{f: arrays[f] for f in fields})
    os.replace(tmp, path)


def read_tile(tiles_dir: str, k: int, key: str,
              fields: Sequence[str] = TILE_FIELDS) -> Optional[Dict[str, np.ndarray]]:
    """A tile written by an earlier run of the same job, else None (absent or unreadable)."""
    path = tile_path(tiles_dir, k)
    if not os.path.exists(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z['key']) != key:
                return None
            return {f: z[f].copy() for f in fields}
    except (OSError, ValueError, KeyError):
        return None


def map_tiles(client, func: Callable[[Any], Dict[str, np.ndarray]], tiles: Sequence[Any],
              key: str, tiles_dir: str, fields: Sequence[str], resume: bool = False,
              on_result: Optional[Callable[[int, Dict[str, np.ndarray], bool], None]] = None,
              label: str = 'tile') -> int:
    """``func(tiles[k])`` for every k on the cluster, each result written to ``tiles_dir`` as it
    completes; with ``resume`` the tiles already there (same ``key``) are reused.

    ``on_result(k, arrays, reused)`` is called once per tile (reused ones first).  Returns the
    number of tiles reused.  A lost worker's tiles are re-run by the scheduler; ``retries``
    covers tiles that raise.
    """
    from distributed import as_completed
    os.makedirs(tiles_dir, exist_ok=True)
    todo = []
    for k in range(len(tiles)):
        arrays = read_tile(tiles_dir, k, key, fields) if resume else None
        if arrays is None:
            todo.append(k)
        elif on_result:
            on_result(k, arrays, True)
    futures = {client.submit(func, tiles[k], key=f'{label}-{key[:16]}-{k}', pure=False,
                             retries=2): k for k in todo}
    for fut in as_completed(list(futures)):
        k = futures[fut]
        arrays = fut.result()
        write_tile(tiles_dir, k, key, arrays, fields)
        if on_result:
            on_result(k, arrays, False)
        fut.release()
    return len(tiles) - len(todo)


def run_atlas(spec: AtlasSpec, client, tiles_dir: str, resume: bool = False,
              on_tile: Optional[Callable[[int, int], None]] = None) -> Tuple[AtlasResult, int]:
    """Compute (or reload) every tile; returns the atlas and the number of tiles reused.

    ``on_tile(points_done, points_reused)`` is called after each tile (progress bar).
    """
    key = spec.key()
    tiles = spec.tiles()
    result = AtlasResult.empty(spec)
    done = [0, 0]                   # points done, points reused

    def put(k: int, arrays: Dict[str, np.ndarray], reused: bool) -> None:
        result.put(tiles[k], arrays)
        if not reused:
            result.tile_cpu_s[k] = float(arrays['cpu_s'])
        done[0] += _points(tiles[k])
        done[1] += _points(tiles[k]) if reused else 0
        if on_tile:
            on_tile(done[0], done[1])

    reused = map_tiles(client, run_tile, tiles, key, tiles_dir, TILE_FIELDS, resume, put,
                       'atlas')
    return result, reused


def _points(tile: TileSpec) -> int:
    return len(tile.rows) * len(tile.cols)
