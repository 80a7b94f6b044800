"""Period of the motion from its Poincare points (one per mesh period, at phi = 0).

An nT-periodic orbit returns to the same section point after exactly n mesh periods, so the
smallest n with ``r_n = max_k |P[k+n] - P[k]| <= tol`` is the period.  The tolerance is
relative to the spread of the points (the distance scale of the set being tested) plus a small
absolute floor for a 1T orbit, whose points have no spread at all:
``tol = rtol * spread + atol``.  For n > 1 the return after n periods must also be ``rtol``
times closer than after any shorter m (``r_n <= rtol * min_{m<n} r_m``): a transient still
spiralling in with a complex Floquet multiplier comes back closer after 3 periods than after
1, but not a thousand times closer, so it is not taken for a 3T orbit.
The points are ``(D, D')`` = ``(delta/b_c, d(delta/b_c)/dtau)``.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .classify import spread

N_MAX = 16          # longest period searched (mesh periods)
RTOL = 1e-3         # relative to the spread of the points
ATOL = 1e-6         # absolute floor in b_c units (1e-11 m at b_c = 10 um)
_spread = spread     # the former private name, for callers not yet moved to classify.spread


def return_residuals(d: np.ndarray, v: np.ndarray, n_max: int = N_MAX) -> np.ndarray:
    """``r[..., n-1] = max_k |P[k+n] - P[k]|`` for n = 1..n_max along the last axis."""
    d = np.asarray(d, dtype=float)
    v = np.asarray(v, dtype=float)
    m = d.shape[-1]
    out = np.full(d.shape[:-1] + (n_max,), np.nan)
    for n in range(1, min(n_max, m - 1) + 1):
        dist = np.hypot(d[..., n:] - d[..., :-n], v[..., n:] - v[..., :-n])
        with np.errstate(invalid='ignore'):
            ok = np.any(np.isfinite(dist), axis=-1)
            r = np.where(ok, np.nanmax(np.where(np.isfinite(dist), dist, -1.0), axis=-1),
                         np.nan)
        out[..., n - 1] = r
    return out


def detect_periods(d: np.ndarray, v: np.ndarray, n_max: int = N_MAX, rtol: float = RTOL,
                   atol: float = ATOL, min_repeats: int = 3) -> np.ndarray:
    """Period n per row (last axis = successive section points); 0 = none up to n_max.

    A period n is accepted only if the record holds at least ``min_repeats`` returns
    (n * (min_repeats + 1) points).  Rows without finite points give -1.
    """
    d = np.atleast_2d(np.asarray(d, dtype=float))
    v = np.atleast_2d(np.asarray(v, dtype=float))
    count = np.sum(np.isfinite(d) & np.isfinite(v), axis=-1)
    res = return_residuals(d, v, n_max)
    tol = rtol * spread(d, v) + atol
    period = np.zeros(d.shape[0], dtype=np.int64)
    shorter = np.full(d.shape[0], np.inf)         # min of r_m over m < n
    accepted = np.zeros(d.shape[0], dtype=bool)
    for n in range(1, n_max + 1):       # ascending: the smallest n that passes wins
        r = res[:, n - 1]
        with np.errstate(invalid='ignore'):
            ok = ((r <= tol) & (r <= rtol * shorter) & (count >= n * (min_repeats + 1))
                  & ~accepted)
        period[ok] = n
        accepted |= ok
        shorter = np.fmin(shorter, r)
    period[count == 0] = -1
    return period


def near_return(d: np.ndarray, v: np.ndarray, n_max: int = N_MAX, rtol: float = RTOL,
                atol: float = ATOL) -> np.ndarray:
    """Per row, the smallest return residual r_n (n = 1..n_max) over the period tolerance.

    A row without a detected period but with a value near 1 came back almost as close as an
    nT orbit does: a slow approach to a periodic orbit, which a longer record settles
    (``classify.NEAR_RETURN``).  Rows without finite residuals give +inf.
    """
    d = np.atleast_2d(np.asarray(d, dtype=float))
    v = np.atleast_2d(np.asarray(v, dtype=float))
    res = return_residuals(d, v, n_max)
    tol = rtol * spread(d, v) + atol
    with np.errstate(invalid='ignore', divide='ignore'):
        q = res / tol[:, None]
    q = np.where(np.isfinite(q), q, np.inf)
    return np.min(q, axis=-1) if q.shape[-1] else np.full(d.shape[0], np.inf)


def count_clusters(d: np.ndarray, v: np.ndarray, tol: float) -> int:
    """Number of groups of points closer than tol to their group's first point."""
    centres: list = []
    for x, y in zip(np.asarray(d, float), np.asarray(v, float)):
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        for cx, cy in centres:
            if np.hypot(x - cx, y - cy) <= tol:
                break
        else:
            centres.append((x, y))
    return len(centres)


def analyse_section(d: np.ndarray, v: np.ndarray, n_max: int = N_MAX, rtol: float = RTOL,
                    atol: float = ATOL, max_clusters: Optional[int] = 64) -> dict:
    """Period, residuals, tolerance and the cluster count of one set of section points."""
    d = np.asarray(d, dtype=float)
    v = np.asarray(v, dtype=float)
    size = float(spread(d, v)) if d.size else float('nan')
    tol = rtol * size + atol
    n = int(detect_periods(d, v, n_max, rtol, atol)[0]) if d.size else -1
    res = return_residuals(d, v, n_max)
    clusters = count_clusters(d[:max_clusters * 4], v[:max_clusters * 4], tol) \
        if d.size else 0
    return {
        'period': n, 'points': int(d.size), 'spread': size, 'tolerance': tol,
        'rtol': rtol, 'atol': atol, 'n_max': n_max,
        'residuals': [float(r) for r in res],
        'clusters': int(clusters),
        'mean_D': float(np.mean(d)) if d.size else float('nan'),
    }
