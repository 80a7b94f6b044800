"""Building a corpus folder on a Dask client: the runs as tiles, the files as they finish.

The runs go through :func:`gear_dyn_ros.analysis.explore.tiles.map_tiles`, the atlas's
machinery: one task per run, its index row kept in ``<out>/.tiles/`` (keyed by the design's
identity and the run's slot) as soon as the client has it, the run's files written at the same
moment (atomically: temporary name, then rename).  So a killed worker's runs are run again by
the scheduler, and ``resume`` after a killed client reuses every run whose row and files are
there and whose files still have the row's SHA-256.  When every run is in, the index, the
card and a copy of the design are written and the tile folder is removed: the corpus is the
same bytes however it was spread.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..analysis.explore.tiles import load_tile, map_tiles, tile_path
from .card import CARD, card_text
from .design import Design
from .errors import CorpusError
from .index import INDEX_CSV, INDEX_PARQUET, write_index
from .plan import batches, LANES, RunSpec
from .run import ROW_FIELDS, rows_of, run_task, sha256

TILES = '.tiles'
DESIGN_COPY = 'design.yaml'


def _atomic(path: str, data: bytes) -> None:
    tmp = path + '.tmp'
    with open(tmp, 'wb') as f:
        f.write(data)
    os.replace(tmp, path)


def check_folder(out: str, resume: bool) -> None:
    """A fresh corpus goes into an empty (or new) folder; ``resume`` needs its own."""
    if not os.path.isdir(out):
        if os.path.exists(out):
            raise CorpusError(f'{out}: exists and is not a folder')
        return
    names = [n for n in os.listdir(out) if n != TILES]
    if resume and INDEX_PARQUET in names and not os.path.isdir(os.path.join(out, TILES)):
        raise CorpusError(f'{out}: a finished corpus (its index is written); nothing to '
                          'resume')
    if names and not resume and not os.path.isdir(os.path.join(out, TILES)):
        raise CorpusError(f'{out}: not empty ({len(names)} entries); choose a new folder')
    if os.path.isdir(os.path.join(out, TILES)) and not resume:
        raise CorpusError(f'{out}: holds an unfinished corpus; add --resume to finish it, '
                          'or choose a new folder')


def _files_match(out: str, row: Dict[str, Any]) -> bool:
    for name, digest in ((row['file'], row['sha256']),
                         (row.get('parquet_file'), row.get('parquet_sha256'))):
        if not name:
            continue
        path = os.path.join(out, name)
        if not os.path.isfile(path):
            return False
        with open(path, 'rb') as f:
            if sha256(f.read()) != digest:
                return False
    return True


def task_key(tasks: Sequence[Tuple[RunSpec, ...]]) -> str:
    """The tiles' job key: the design's and the grouping of the runs into tasks, so that a
    resume with another ``batch`` or ``lanes`` reuses nothing (a slot would hold other runs)."""
    sizes = ','.join(str(len(t)) for t in tasks)
    return hashlib.sha256(f'{tasks[0][0].key}|{sizes}'.encode()).hexdigest()


def drop_stale(out: str, tiles_dir: str, tasks: Sequence[Tuple[RunSpec, ...]],
               on_stale: Optional[Callable[[int, str], None]] = None) -> None:
    """Before a resume: forget the batches with a run whose files are missing or changed
    (they are run again)."""
    key = task_key(tasks)
    for k, batch in enumerate(tasks):
        arrays, _ = load_tile(tiles_dir, k, key, ROW_FIELDS)
        if arrays is None:
            continue
        bad = [r['run'] for r in rows_of(arrays) if not _files_match(out, r)]
        if bad:
            os.remove(tile_path(tiles_dir, k))
            if on_stale:
                on_stale(k, f'{", ".join(bad)}: files missing or changed')


def build(design: Design, runs: Sequence[RunSpec], out: str, client: Any,
          resume: bool = False, on_run: Optional[Callable[[int, int], None]] = None,
          on_stale: Optional[Callable[[int, str], None]] = None,
          cpu_s: Optional[Dict[int, float]] = None, batch: int = 0, lanes: int = LANES
          ) -> Tuple[List[Dict[str, Any]], int, List[str]]:
    """Run (or reuse) every run; returns (index rows, runs reused, files of the corpus).
    Tasks hold at most ``lanes`` conditions and ``batch`` runs (0: no limit; plan.batches).
    ``cpu_s`` (when given) receives the CPU time of every task computed, by task index."""
    if not runs:
        raise CorpusError(f'{design.source}: the design has no runs')
    os.makedirs(out, exist_ok=True)
    tiles_dir = os.path.join(out, TILES)
    tasks = batches(runs, batch, lanes)
    if resume:
        drop_stale(out, tiles_dir, tasks, on_stale)
    rows: List[Optional[Dict[str, Any]]] = [None] * len(runs)
    done = [0, 0]

    def put(k: int, arrays: Dict[str, np.ndarray], reused: bool) -> None:
        for j, (spec, row) in enumerate(zip(tasks[k], rows_of(arrays))):
            if not reused:
                _atomic(os.path.join(out, row['file']), arrays[f'mcap_{j}'].tobytes())
                if row.get('parquet_file'):
                    _atomic(os.path.join(out, row['parquet_file']),
                            arrays[f'parquet_{j}'].tobytes())
            rows[spec.index] = row
        if cpu_s is not None and not reused:
            cpu_s[k] = float(arrays['cpu_s'])
        done[0] += len(tasks[k])
        done[1] += len(tasks[k]) if reused else 0
        if on_run:
            on_run(done[0], done[1])

    map_tiles(client, run_task, tasks, task_key(tasks), tiles_dir, ROW_FIELDS, resume, put,
              'corpus', on_stale)
    reused = done[1]
    final = [r for r in rows if r is not None]
    files = finish(design, final, out)
    shutil.rmtree(tiles_dir, ignore_errors=True)
    return final, reused, files


def finish(design: Design, rows: Sequence[Dict[str, Any]], out: str) -> List[str]:
    """The index, the card and the design copy (everything but the runs' own files)."""
    paths = write_index(out, rows)
    card = os.path.join(out, CARD)
    _atomic(card, card_text(design, rows).encode('utf-8'))
    copy = os.path.join(out, DESIGN_COPY)
    _atomic(copy, design.text.encode('utf-8'))
    return paths + [card, copy]


def corpus_files(out: str) -> List[str]:
    """Every file of a finished corpus, sorted (what 'byte-identical' compares)."""
    if not os.path.isdir(out):
        return []
    return sorted(n for n in os.listdir(out) if n != TILES and not n.endswith('.tmp'))


__all__ = ['build', 'check_folder', 'corpus_files', 'DESIGN_COPY', 'finish', 'INDEX_CSV',
           'INDEX_PARQUET', 'TILES']
