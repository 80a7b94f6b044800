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

import os
import shutil
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..analysis.explore.tiles import load_tile, map_tiles, tile_path
from .card import CARD, card_text
from .design import Design
from .errors import CorpusError
from .index import INDEX_CSV, INDEX_PARQUET, write_index
from .plan import RunSpec
from .run import ROW_FIELDS, row_of, run_task, sha256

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


def drop_stale(out: str, tiles_dir: str, runs: Sequence[RunSpec],
               on_stale: Optional[Callable[[int, str], None]] = None) -> None:
    """Before a resume: forget the rows whose files are missing or changed (run again)."""
    for k, spec in enumerate(runs):
        arrays, _ = load_tile(tiles_dir, k, spec.key, ROW_FIELDS)
        if arrays is not None and not _files_match(out, row_of(arrays)):
            os.remove(tile_path(tiles_dir, k))
            if on_stale:
                on_stale(k, f'{spec.name}: its files are missing or changed')


def build(design: Design, runs: Sequence[RunSpec], out: str, client: Any,
          resume: bool = False, on_run: Optional[Callable[[int, int], None]] = None,
          on_stale: Optional[Callable[[int, str], None]] = None,
          cpu_s: Optional[Dict[int, float]] = None
          ) -> Tuple[List[Dict[str, Any]], int, List[str]]:
    """Run (or reuse) every run; returns (index rows, runs reused, files of the corpus).
    ``cpu_s`` (when given) receives the CPU time of every run computed, by run index."""
    if not runs:
        raise CorpusError(f'{design.source}: the design has no runs')
    os.makedirs(out, exist_ok=True)
    tiles_dir = os.path.join(out, TILES)
    if resume:
        drop_stale(out, tiles_dir, runs, on_stale)
    rows: List[Optional[Dict[str, Any]]] = [None] * len(runs)
    done = [0, 0]

    def put(k: int, arrays: Dict[str, np.ndarray], reused: bool) -> None:
        row = row_of(arrays)
        if not reused:
            _atomic(os.path.join(out, row['file']), arrays['mcap'].tobytes())
            if row.get('parquet_file'):
                _atomic(os.path.join(out, row['parquet_file']), arrays['parquet'].tobytes())
            if cpu_s is not None:
                cpu_s[k] = float(arrays['cpu_s'])
        rows[k] = row
        done[0] += 1
        done[1] += int(reused)
        if on_run:
            on_run(done[0], done[1])

    reused = map_tiles(client, run_task, list(runs), runs[0].key, tiles_dir, ROW_FIELDS,
                       resume, put, 'corpus', on_stale)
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
