"""examples/corpus_roc, reduced: its design with one speed, one severity and two replicates of
0.6 s, built by the installed ``dataset``, scored by the example's detector.  The ROC's area
is checked against an independent count (Mann-Whitney: the share of faulty-healthy pairs the
score orders right), the confusion matrix against the scores and the index's labels."""

import csv
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

pytestmark = pytest.mark.slow   # a small corpus on a 2-worker cluster
ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / 'examples' / 'corpus_roc'


def test_the_reduced_example_gives_a_consistent_roc(tmp_path):
    design = yaml.safe_load((EXAMPLE / 'design.yaml').read_text())
    design.update(duration=0.6, replicates=2)
    design['factors'].update(speed=[0.7], severity=[0.4])
    path = tmp_path / 'design.yaml'
    path.write_text(yaml.safe_dump(design))
    corpus = tmp_path / 'corpus'
    r = subprocess.run([sys.executable, '-m', 'gear_dyn_ros.cli.dataset', str(path), '--out',
                        str(corpus), '--no-progress'], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    png = tmp_path / 'roc.png'
    r = subprocess.run([sys.executable, str(EXAMPLE / 'roc.py'), str(corpus), '--out',
                        str(png)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 10_000
    summary = json.loads((tmp_path / 'roc.json').read_text())
    with open(tmp_path / 'roc_scores.csv') as f:
        scores = list(csv.DictReader(f))
    index = {row['run']: row for row in pq.read_table(corpus / 'index.parquet').to_pylist()}
    assert sorted(s['run'] for s in scores) == sorted(index) and len(scores) == 4
    for s in scores:
        assert s['fault'] == index[s['run']]['fault']
    faulty = np.array([s['fault'] != 'none' for s in scores])
    x = np.array([float(s['score']) for s in scores])
    pairs = [(a > b) + 0.5 * (a == b) for a in x[faulty] for b in x[~faulty]]
    assert summary['auc'] == pytest.approx(np.mean(pairs), abs=1e-12)
    th = summary['threshold']
    tn, fp = int(np.sum(~faulty & (x < th))), int(np.sum(~faulty & (x >= th)))
    fn, tp = int(np.sum(faulty & (x < th))), int(np.sum(faulty & (x >= th)))
    assert summary['confusion'] == [[tn, fp], [fn, tp]]
    # the crack at 0.4 raises FM4 of the pinion TSA over the healthy runs' at this speed
    assert x[faulty].mean() > x[~faulty].mean()
