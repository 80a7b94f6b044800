"""One run as a Dask task: its files as bytes and its row of the index.

Why bytes and not files: a worker of a remote scheduler may not share the client's disk, so
the task returns what it made (the MCAP, the optional Parquet of the DAQ channels and the
index row, a few MB) and the client writes the files as each run finishes.  The row goes into
the tile file of :func:`gear_dyn_ros.analysis.explore.tiles.map_tiles`, so ``--resume`` finds
it; the run's files are checked against its SHA-256 before a row is reused.

One task is a batch of replicates of one condition (:func:`gear_dyn_ros.corpus.plan.
batches`): their simulation is the same, so it runs once and only the DAQ chain (its noise
seed) and the file are per run.  A lanes backend would batch wider (runs of one structure,
different faults, one lane each) behind the same entry point, :func:`run_task`, the only one
the scheduler sees.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from typing import Any, Dict, List, Sequence

import numpy as np

from .plan import RunSpec

ROW_FIELDS = ('row',)               # what the tile file keeps (the files are written apart)
PARAMETER_PREFIX = ''               # parameter columns carry the parameter's own name


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def parquet_bytes(t: np.ndarray, channels: Dict[str, np.ndarray]) -> bytes:
    """The DAQ channels of one run as Parquet: float64 t [s], float32 per channel."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pa.table({'t': pa.array(np.asarray(t, dtype=np.float64)),
                      **{k: pa.array(np.asarray(v, dtype=np.float32))
                         for k, v in channels.items()}})
    sink = io.BytesIO()
    pq.write_table(table, sink, compression='zstd')
    return sink.getvalue()


def _cell(value: Any) -> Any:
    """A value as an index cell: numbers and text as they are, lists as JSON, NaN as None."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return value


def index_row(spec: RunSpec, out: Any, files: Dict[str, bytes]) -> Dict[str, Any]:
    """The run's row: identity, condition, labels, files, counts, then every parameter."""
    from ..scenario.format import Scenario
    c = spec.condition
    t = out.truth
    row: Dict[str, Any] = {
        'run': spec.name, 'file': spec.name + '.mcap',
        'sha256': sha256(files['mcap']), 'bytes': len(files['mcap']),
        'split': spec.split, 'seed': spec.seed, 'replicate': spec.replicate,
        'condition': c.index, 'condition_label': c.label,
    }
    row.update({f'factor_{k}': v for k, v in c.levels})
    row.update({'fault': t['fault'], 'fault_parameter': t['fault_parameter'],
                'severity_end': t['severity_end'], 'tooth': t['tooth'],
                'fault_set_s': t['fault_set_s'], 'fault_onset_s': t['fault_onset_s'],
                'duration_s': spec.duration, 'diverged': out.diverged})
    row.update({f'n_{k}': v for k, v in out.counts.items()})
    row['parquet_file'] = spec.name + '.parquet' if 'parquet' in files else ''
    row['parquet_sha256'] = sha256(files['parquet']) if 'parquet' in files else ''
    params = Scenario.from_text(c.scenario_text, spec.base, source=spec.name).start_params()
    row.update({PARAMETER_PREFIX + k: v for k, v in params.to_dict().items()})
    row.update(spec.settings)
    row['channels'] = list(spec.channels)
    return {k: _cell(v) for k, v in row.items()}


def run_task(specs: Sequence[RunSpec]) -> Dict[str, np.ndarray]:
    """The task: simulate a batch of replicates (:func:`gear_dyn_ros.corpus.plan.batches`),
    encode, hash.  Returns ``row`` (the rows as a JSON list), each run's files as uint8
    (``mcap_<j>``, ``parquet_<j>``) and ``cpu_s``, the CPU time the batch took (scaling
    estimates; not part of the corpus)."""
    import time
    from .record import run_batch
    cpu0 = time.process_time()
    rows = []
    arrays: Dict[str, np.ndarray] = {}
    for j, (spec, out) in enumerate(zip(specs, run_batch(specs))):
        files = {'mcap': out.mcap}
        if spec.parquet:
            files['parquet'] = parquet_bytes(out.daq_t, out.daq)
        rows.append(index_row(spec, out, files))
        for k, v in files.items():
            arrays[f'{k}_{j}'] = np.frombuffer(v, dtype=np.uint8)
    arrays['row'] = np.frombuffer(json.dumps(rows).encode(), dtype=np.uint8)
    arrays['cpu_s'] = np.array(time.process_time() - cpu0)
    return arrays


def rows_of(arrays: Dict[str, np.ndarray]) -> List[Dict[str, Any]]:
    """The index rows of a batch's result (or of its tile file)."""
    return json.loads(bytes(arrays['row']).decode())
