"""The fresh 211-point strip over omega_h 0.20-2.30 with the decision stage, four ways.

    python bench/bench_decide_strip.py

Serial lanes, parallel lanes, and Dask tiles (embedded cluster, 2 workers on 127.0.0.1) of
the default and of 7 points: every array and every class must agree bit for bit.  Prints the
wall times, the classes with and without the decision stage, the points whose class the
stage changed and the undecided points with their figures (JSON).
"""

from collections import Counter
import json
import tempfile
import time

import numpy as np

from gear_dyn_ros.analysis.explore.sweep import sweep
from gear_dyn_ros.analysis.explore.sweep_dask import sweep_on_dask
from gear_dyn_ros.analysis.explore.tiles import close_quietly, connect
from gear_dyn_ros.analysis.reproduce.settings import PAPER_BASE
from gear_dyn_ros.model.params import GearParams

KW = dict(transient_periods=300, record_periods=100, mode='fresh', lyapunov=True)


def _same(x, y) -> bool:
    arrays = ['d', 'v', 'count', 'status', 'lyap', 'state_end']
    return (all(np.array_equal(getattr(x, f), getattr(y, f), equal_nan=True) for f in arrays)
            and all(np.array_equal(x.decision[k], y.decision[k], equal_nan=True)
                    for k in x.decision))


def main() -> None:
    base = GearParams().with_changes(**PAPER_BASE)
    w = 0.2 + 0.01 * np.arange(211)
    out, runs = {}, {}
    t = time.monotonic()
    plain = sweep(base, 'omega_h', w, progress=False, parallel=False, **KW)
    out['plain_serial_s'] = time.monotonic() - t
    for key, par in (('serial', False), ('lanes', True)):
        t = time.monotonic()
        runs[key] = sweep(base, 'omega_h', w, progress=False, parallel=par, decide=3, **KW)
        out[f'{key}_s'] = time.monotonic() - t
    client, cluster = connect(workers=2)
    try:
        for key, per in (('dask', None), ('dask7', 7)):
            t = time.monotonic()
            runs[key] = sweep_on_dask(client, base, 'omega_h', w, decide=3, per_tile=per,
                                      tiles_dir=tempfile.mkdtemp(prefix='strip'), **KW)
            out[f'{key}_s'] = time.monotonic() - t
    finally:
        close_quietly(client, cluster)
    a = runs['serial']
    out['bit_identical'] = {k: _same(a, r) for k, r in runs.items() if k != 'serial'}
    out['labels_equal'] = all(r.labels == a.labels for r in runs.values())
    out['classes'] = Counter(a.labels)
    out['plain_classes'] = Counter(plain.labels)
    out['changed'] = [(round(float(w[i]), 4), p, q)
                      for i, (p, q) in enumerate(zip(plain.labels, a.labels)) if p != q]
    out['extra_rounds'] = Counter(a.decision['dec_rounds'].tolist())
    out['undecided'] = a.undecided()
    print(json.dumps(out, indent=1, default=str))


if __name__ == '__main__':
    main()
