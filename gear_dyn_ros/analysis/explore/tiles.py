"""Tiles on Dask distributed: an embedded LocalCluster on 127.0.0.1, or a scheduler.

The atlas (:func:`run_atlas`) and the 1-D sweeps of sweep_dask share this: the cluster
(:func:`connect`), the tile files and :func:`map_tiles`.  Each tile is one task (one core).
The client writes every tile's arrays to ``<out>/tiles/`` as soon as the tile completes
(atomically: temporary file, then rename), so

* a worker killed mid-run loses only its tiles in flight: the scheduler re-runs them on the
  workers left (Dask's own fault tolerance; ``retries`` covers exceptions too);
* a client killed mid-run and started again with ``resume=True`` loads the tiles already
  written and submits only the others.  Each file carries the key of its own slot (the job's
  identity and the tile index, :func:`tile_key`), so a tile copied over another slot, left by
  another job, or truncated is computed again, never reused.

A tile is a pure function of its specification, so the result is bit-identical however the
tiles were spread.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import logging
import os
from typing import Any, Callable, Dict, Optional, Sequence, Tuple
import zipfile
import zlib

import numpy as np

from .atlas import AtlasResult, AtlasSpec, run_tile, TileSpec
from .errors import ExploreError

TILE_FIELDS = ('d', 'v', 'count', 'status', 'lyap', 'kinds', 'stats')
DEFAULT_TIMEOUT_S = 10.0


class SchedulerUnreachable(ExploreError, ConnectionError):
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


def tile_key(key: str, k: int) -> str:
    """The identity of tile slot ``k`` of the job ``key``: a tile file copied over another
    slot, or left by another job, carries a different one and is computed again."""
    return hashlib.sha1(f'{key}|tile {k}'.encode()).hexdigest()


def write_tile(tiles_dir: str, k: int, key: str, arrays: Dict[str, np.ndarray],
               fields: Sequence[str] = TILE_FIELDS) -> None:
    """Atomically: a kill never leaves half a tile file.  Stores the job's ``key`` and the
    slot's :func:`tile_key`."""
    path = tile_path(tiles_dir, k)
    tmp = path + '.tmp.npz'
    np.savez(tmp, key=tile_key(key, k), job=key, **{f: arrays[f] for f in fields})
    os.replace(tmp, path)


def load_tile(tiles_dir: str, k: int, key: str, fields: Sequence[str] = TILE_FIELDS
              ) -> Tuple[Optional[Dict[str, np.ndarray]], Optional[str]]:
    """(arrays, None) of tile ``k`` written by an earlier run of the same job into this very
    slot, else (None, why not); (None, None) when there is no file."""
    path = tile_path(tiles_dir, k)
    if not os.path.exists(path):
        return None, None
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z['key']) != tile_key(key, k):
                job = str(z['job']) if 'job' in z.files else None
                return None, ('written for another tile slot' if job == key else
                              'written for another job (or by an older version)')
            return {f: z[f].copy() for f in fields}, None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        return None, f'unreadable ({type(exc).__name__}: {exc})'


def read_tile(tiles_dir: str, k: int, key: str,
              fields: Sequence[str] = TILE_FIELDS) -> Optional[Dict[str, np.ndarray]]:
    """A tile written by an earlier run of the same job into slot ``k``, else None."""
    return load_tile(tiles_dir, k, key, fields)[0]


class ClusterLost(ExploreError):
    """The scheduler (or every worker) went away mid-run; the tiles written stay."""


# What the client raises when the cluster goes away under it: a closed connection (OSError),
# futures cancelled with the connection, a time-out waiting for the scheduler.
_LOST = (OSError, concurrent.futures.CancelledError, TimeoutError)


def map_tiles(client, func: Callable[[Any], Dict[str, np.ndarray]], tiles: Sequence[Any],
              key: str, tiles_dir: str, fields: Sequence[str], resume: bool = False,
              on_result: Optional[Callable[[int, Dict[str, np.ndarray], bool], None]] = None,
              label: str = 'tile',
              on_stale: Optional[Callable[[int, str], None]] = None) -> int:
    """``func(tiles[k])`` for every k on the cluster, each result written to ``tiles_dir`` as it
    completes; with ``resume`` the tiles already there (same job ``key``, same slot) are
    reused, and ``on_stale(k, why)`` hears of each file that could not be (it is recomputed).

    ``on_result(k, arrays, reused)`` is called once per tile (reused ones first).  Returns the
    number of tiles reused.  A lost worker's tiles are re-run by the scheduler; ``retries``
    covers tiles that raise; a lost scheduler raises :class:`ClusterLost`.
    """
    from distributed import as_completed
    os.makedirs(tiles_dir, exist_ok=True)
    todo = []
    for k in range(len(tiles)):
        arrays, why = load_tile(tiles_dir, k, key, fields) if resume else (None, None)
        if arrays is None:
            todo.append(k)
            if why and on_stale:
                on_stale(k, why)
        elif on_result:
            on_result(k, arrays, True)
    try:
        futures = {client.submit(func, tiles[k], key=f'{label}-{key[:16]}-{k}', pure=False,
                                 retries=2): k for k in todo}
        for fut in as_completed(list(futures)):
            k = futures[fut]
            arrays = fut.result()
            write_tile(tiles_dir, k, key, arrays, fields)
            if on_result:
                on_result(k, arrays, False)
            fut.release()
    except _LOST as exc:
        if isinstance(exc, OSError) and getattr(exc, 'filename', None):
            raise                           # a tile file that cannot be written: not the cluster
        raise ClusterLost(f'lost the Dask cluster mid-run ({type(exc).__name__}: {exc}); the '
                          f'finished tiles are in {tiles_dir}: rerun the same command with '
                          f'--resume') from None
    return len(tiles) - len(todo)


def quiet_client_logs() -> None:
    """Let a command-line client's own one-line errors speak: distributed's client logs a
    traceback of its reconnection attempts when the scheduler dies, before the futures fail
    and :func:`map_tiles` raises :class:`ClusterLost` (the embedded cluster's processes are
    silenced by ``LocalCluster(silence_logs=...)`` already).  distributed configures its
    loggers when imported (``distributed.client`` has a level of its own), so import it first
    and quiet every one of them."""
    import distributed  # noqa: F401 - its logging configuration, applied at import
    for name in ['distributed', *logging.root.manager.loggerDict]:
        if name == 'distributed' or name.startswith('distributed.'):
            logging.getLogger(name).setLevel(logging.CRITICAL)


def close_quietly(client, cluster=None, timeout: float = 10.0) -> None:
    """Close the client (and an embedded cluster) without hanging on, or raising about, a
    scheduler that is already gone: the run's own result or error is what the user needs."""
    try:
        client.close(timeout=timeout)
    except Exception:  # noqa: B902 - a dead scheduler's close errors say nothing new
        pass
    if cluster is not None:
        cluster.close()


def run_atlas(spec: AtlasSpec, client, tiles_dir: str, resume: bool = False,
              on_tile: Optional[Callable[[int, int], None]] = None,
              on_stale: Optional[Callable[[int, str], None]] = None
              ) -> Tuple[AtlasResult, int]:
    """Compute (or reload) every tile; returns the atlas and the number of tiles reused.

    ``on_tile(points_done, points_reused)`` is called after each tile (progress bar),
    ``on_stale(k, why)`` for each tile file ``resume`` found but could not reuse.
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
                       'atlas', on_stale)
    return result, reused


def _points(tile: TileSpec) -> int:
    return len(tile.rows) * len(tile.cols)
