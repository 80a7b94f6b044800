"""A simple crack detector on a labelled corpus, scored against the corpus's own labels.

    python examples/corpus_roc/roc.py <corpus folder> [--out roc.png] [--indicator fm4]

For each run of the corpus (its index.parquet): the pinion accelerometer of the run's ~/daq,
resampled to the pinion angle from the tacho pulses in ~/events (the angle between two pulses
by linear interpolation: the runs are at constant speed), its time-synchronous average over
the revolutions after the fault onset (or after ``--skip`` s for a healthy run), and one
condition indicator of the TSA (FM4 by default; ``--indicator sideband_level_factor`` for
the sideband level).  The ground truth is the index's ``fault`` column.  Written: the ROC
curve (every threshold), the confusion matrix at the threshold of the largest Youden index
(TPR - FPR), the indicator by severity, as one figure; the scores as CSV; the summary as JSON.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from typing import Dict, List, Sequence, Tuple

import numpy as np

from gear_dyn_ros.analysis.nvh.condition import indicators
from gear_dyn_ros.analysis.nvh.orders import angle_at, tsa
from gear_dyn_ros.contract.events import PINION_TACHO
from gear_dyn_ros.corpus.index import read_index
from gear_dyn_ros.recording.reader import RunReader

PINION_TEETH = 8
SAMPLES_PER_REV = 256           # TSA resolution: orders up to 128 (mesh harmonics 8, 16, ...)
CHANNEL = 'pinion_accel_x'


def score(path: str, start: float, indicator: str) -> float:
    """The indicator of the TSA of the pinion accelerometer from ``start`` s on."""
    with RunReader(path) as run:
        daq = run.daq()
        ev = run.events()
    kind = np.asarray(ev.kind)
    pulses = (kind == PINION_TACHO) | (kind == 'pinion_tacho')
    t_p = np.asarray(ev.t)[pulses]
    angle_p = np.asarray(ev.position)[pulses]          # 2 pi k at revolution k
    t = np.asarray(daq.t)
    keep = (t >= max(start, t_p[0])) & (t <= t_p[-1])
    x = np.asarray(daq.channels[CHANNEL], dtype=float)[keep]
    angle = angle_at(t[keep], t_p, angle_p)
    angle = angle - 2 * math.pi * math.ceil(angle[0] / (2 * math.pi))   # whole revolutions
    avg = tsa(x[angle >= 0], angle[angle >= 0], SAMPLES_PER_REV)
    return float(indicators(avg.values, PINION_TEETH)[indicator])


def roc(scores: np.ndarray, faulty: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(FPR, TPR, thresholds): 'faulty' when score >= threshold, every distinct threshold."""
    thresholds = np.concatenate([[np.inf], np.unique(scores)[::-1]])
    tpr = np.array([np.mean(scores[faulty] >= th) for th in thresholds])
    fpr = np.array([np.mean(scores[~faulty] >= th) for th in thresholds])
    return fpr, tpr, thresholds


def auc(fpr: np.ndarray, tpr: np.ndarray) -> float:
    return float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2.0))


def evaluate(folder: str, indicator: str = 'fm4', skip: float = 0.1) -> Dict:
    rows = read_index(folder)
    out: List[Dict] = []
    for r in rows:
        onset = r['fault_onset_s'] if r['fault_onset_s'] is not None else 0.0
        s = score(os.path.join(folder, r['file']), max(onset, skip), indicator)
        out.append({'run': r['run'], 'fault': r['fault'], 'severity': r['severity_end'],
                    'speed': r.get('factor_speed', ''), 'split': r['split'], 'score': s})
    scores = np.array([o['score'] for o in out])
    faulty = np.array([o['fault'] != 'none' for o in out])
    fpr, tpr, th = roc(scores, faulty)
    best = int(np.argmax(tpr - fpr))
    predicted = scores >= th[best]
    matrix = [[int(np.sum(~faulty & ~predicted)), int(np.sum(~faulty & predicted))],
              [int(np.sum(faulty & ~predicted)), int(np.sum(faulty & predicted))]]
    return {'indicator': indicator, 'runs': out, 'fpr': fpr.tolist(), 'tpr': tpr.tolist(),
            'auc': auc(fpr, tpr), 'threshold': float(th[best]), 'confusion': matrix}


def figure(result: Dict, path: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    ax[0].plot(result['fpr'], result['tpr'], drawstyle='steps-post')
    ax[0].plot([0, 1], [0, 1], ':', color='grey')
    ax[0].set(xlabel='false positive rate', ylabel='true positive rate',
              title=f'ROC of {result["indicator"]}: AUC {result["auc"]:.3f}')
    m = np.array(result['confusion'])
    ax[1].imshow(m, cmap='Blues')
    for i in range(2):
        for j in range(2):
            ax[1].text(j, i, str(m[i, j]), ha='center', va='center', fontsize=14)
    ax[1].set(xticks=[0, 1], yticks=[0, 1], xticklabels=['healthy', 'faulty'],
              yticklabels=['healthy', 'faulty'], xlabel='detected', ylabel='true',
              title=f'threshold {result["threshold"]:.3g} (max TPR - FPR)')
    sev = sorted({r['severity'] for r in result['runs']})
    for k, s in enumerate(sev):
        y = [r['score'] for r in result['runs'] if r['severity'] == s]
        ax[2].plot(np.full(len(y), k), y, 'o', alpha=0.6)
    ax[2].axhline(result['threshold'], color='grey', ls='--')
    ax[2].set(xticks=range(len(sev)), xticklabels=[f'{s:g}' for s in sev],
              xlabel='crack severity at the end', ylabel=result['indicator'])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('corpus')
    ap.add_argument('--out', default='roc.png')
    ap.add_argument('--indicator', default='fm4')
    ap.add_argument('--skip', type=float, default=0.1, help='s of start-up left out')
    args = ap.parse_args(argv)
    result = evaluate(args.corpus, args.indicator, args.skip)
    figure(result, args.out)
    stem = os.path.splitext(args.out)[0]
    with open(stem + '_scores.csv', 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(result['runs'][0]))
        w.writeheader()
        w.writerows(result['runs'])
    with open(stem + '.json', 'w') as f:
        json.dump({k: v for k, v in result.items() if k != 'runs'}, f, indent=1)
    print(f'{len(result["runs"])} runs: AUC {result["auc"]:.3f}, threshold '
          f'{result["threshold"]:.4g}, confusion [[TN, FP], [FN, TP]] = {result["confusion"]}; '
          f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
