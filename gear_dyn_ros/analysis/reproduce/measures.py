"""Statistics of a sweep's labels that the claims are judged on (pure functions of a result)."""

from __future__ import annotations

import math
from typing import Callable, List

import numpy as np

from ...dynamics import classify as cl
from ..explore.sweep_result import SweepResult


def _grid(lo: float, hi: float, step: float) -> np.ndarray:
    n = int(round((hi - lo) / step)) + 1
    return lo + step * np.arange(n)


def _in(res: SweepResult, lo: float, hi: float) -> np.ndarray:
    return (res.values >= lo - 1e-12) & (res.values < hi - 1e-12)


def _frac(res: SweepResult, lo: float, hi: float, pred: Callable[[str], bool]) -> float:
    sel = np.nonzero(_in(res, lo, hi))[0]
    labels = res.labels
    return float(np.mean([pred(labels[i]) for i in sel])) if sel.size else math.nan


def _nonperiodic(label: str) -> bool:
    """Chaotic or quasi-periodic ('unresolved' = negative exponent, no period <= 16T: no)."""
    return label in (cl.CHAOTIC, cl.QUASI_PERIODIC, cl.NONPERIODIC)


def _width(res: SweepResult, label: str = cl.CHAOTIC,
           lo: float = -math.inf, hi: float = math.inf) -> float:
    """Total omega_h extent of the points carrying ``label`` (points x step)."""
    step = float(np.median(np.diff(res.values))) if res.values.size > 1 else 0.0
    labels = res.labels
    return float(sum(step for i, lab in enumerate(labels)
                     if lab == label and lo <= res.values[i] < hi))


def _windows(res: SweepResult, lo: float, hi: float, min_points: int = 3) -> List[dict]:
    """Runs of >= min_points consecutive periodic points inside [lo, hi)."""
    out, run = [], []
    labels = res.labels
    for i in np.nonzero(_in(res, lo, hi))[0]:
        if cl.is_periodic(labels[i]) and (not run or labels[i] == labels[run[-1]]):
            run.append(i)
            continue
        if len(run) >= min_points:
            out.append(run)
        run = [i] if cl.is_periodic(labels[i]) else []
    if len(run) >= min_points:
        out.append(run)
    return [{'class': labels[r[0]], 'from': float(res.values[r[0]]),
             'to': float(res.values[r[-1]]), 'points': len(r)} for r in out]


def _transitions(res: SweepResult, a: str, b: str, max_gap: int = 15) -> List[float]:
    """omega_h where label a gives way to label b (midpoint of the last a and first b).

    Up to ``max_gap`` points of other labels may lie between them: next to a bifurcation the
    convergence is slow and those points are 'unresolved' or look quasi-periodic."""
    labels = res.labels
    out = []
    last_a = None
    for i, lab in enumerate(labels):
        if lab == a:
            last_a = i
        elif lab == b:
            if last_a is not None and i - last_a - 1 <= max_gap:
                out.append(float(0.5 * (res.values[last_a] + res.values[i])))
            last_a = None
    return out


def _mean_d(res: SweepResult) -> np.ndarray:
    with np.errstate(invalid='ignore'):
        return np.nanmean(res.d, axis=1)
