"""One parameter point per lane: transient, record, exponent, on the lane-batched kernel.

Sweeps and atlases both reduce to "run these S points, each from its own carried state":
:func:`run_points` does that for S lanes at once with ``lanes.advance`` (one SIMD engine),
and gives per point the section points, the status, the largest Lyapunov exponent (two lanes
per point: reference and perturbed copy, renormalised every mesh period), the event counts per
kind and the statistics of the recorded motion.  The sequence of operations per point is the
one the scalar sweep always ran, so a lane's numbers equal a scalar run's bit for bit.
"""

from __future__ import annotations

from collections import namedtuple
import math

import numba as nb
import numpy as np

from ...model import lanes
from ...model.kernel import N_KINDS
from ...model.layout import N_STATE, PHI, R_STATE, D, T_COS, T_SIN, T_VALID, VEL
from ...dynamics.lyapunov import GEAR_MASK, perturb, renormalise

STATUS_OK = 0
STATUS_DIVERGED = 1
LYAP_DISCARD = 10           # alignment periods not counted in a point's exponent
LYAP_BLOCKS = 10

Plan = namedtuple('Plan', ['n_trans', 'n_rec', 'spp', 'lyapunov', 'd0', 'limit', 'events',
                           'stats'])
"""Transient and recorded steps, steps per period, exponent wanted, its initial separation,
divergence bound, event counts wanted, motion statistics wanted."""

PointsOut = namedtuple('PointsOut', ['d', 'v', 'count', 'status', 'lyap', 'state_end', 'kinds',
                                     'stats'])
"""Per lane: section D and D' (S, cap) NaN-padded, their count, status, exponent per mesh
period and its error (S, 2), end state (S, 15), event counts per kind over the record (S, 6),
lanes.S_* statistics over the record (S, N_STATS)."""


@nb.njit(cache=True)
def _lyap_stats(logs, n_logs, out):
    """Mean log stretch per mesh period after the alignment periods, batch-means std error.

    Short records shrink the discarded part and the block count (at least 2 blocks of 3)."""
    skip = min(LYAP_DISCARD, n_logs // 4)
    used = n_logs - skip
    blocks = min(LYAP_BLOCKS, used // 3)
    if blocks < 2:
        return
    per = used // blocks
    total = 0.0
    for k in range(skip, n_logs):
        total += logs[k]
    mean = total / used
    ss = 0.0
    for b in range(blocks):
        bm = 0.0
        for k in range(per):
            bm += logs[skip + b * per + k]
        bm /= per
        ss += (bm - mean) ** 2
    out[0] = mean
    out[1] = math.sqrt(ss / (blocks - 1) / blocks)


@nb.njit(cache=True)
def _collect(poincare, lo, hi, d, v, n_pts, j):
    """Section rows lo..hi of lane j appended to its D, D' record (up to its capacity)."""
    cap = d.shape[1]
    for k in range(lo, hi):
        if n_pts[j] < cap:
            d[j, n_pts[j]] = poincare[j, k, R_STATE + D]
            v[j, n_pts[j]] = poincare[j, k, R_STATE + VEL + D]
        n_pts[j] += 1


@nb.njit(cache=True)
def _start_pairs(carry, pair, S, d0):
    """pair = S reference lanes then S perturbed copies (phase and tau shared)."""
    yp = np.empty(N_STATE)
    for j in range(S):
        y = carry.y[:, j].copy()
        perturb(y, yp, GEAR_MASK, d0)
        for i in range(N_STATE):
            pair.y[i, j] = carry.y[i, j]
            pair.dy[i, j] = carry.dy[i, j]
            pair.y[i, S + j] = yp[i]
        for i in range(3):
            pair.trig[i, j] = carry.trig[i, j]
        pair.trig[T_COS, S + j] = carry.trig[T_COS, j]
        pair.trig[T_SIN, S + j] = carry.trig[T_SIN, j]
        pair.trig[T_VALID, S + j] = 0.0
        pair.tau[j] = carry.tau[j]
        pair.tau[S + j] = carry.tau[j]
        pair.status[j] = carry.status[j]
        pair.status[S + j] = carry.status[j]


@nb.njit(cache=True)
def _after_period(pair, S, out, prev, d, v, n_pts, status, logs, n_logs, d0):
    """One renormalisation period done: points kept, separation measured and pulled back.

    A lane whose reference diverged in the period loses the period's points; a lane whose copy
    diverged keeps them; either way both lanes of the pair stop (frozen)."""
    y = np.empty(N_STATE)
    yp = np.empty(N_STATE)
    for j in range(S):
        if status[j] != STATUS_OK:
            continue
        if pair.status[j] != STATUS_OK:
            status[j] = STATUS_DIVERGED
            pair.status[S + j] = STATUS_DIVERGED
            continue
        _collect(out.poincare, prev[j], out.n_poincare[j], d, v, n_pts, j)
        if pair.status[S + j] != STATUS_OK:
            status[j] = STATUS_DIVERGED
            pair.status[j] = STATUS_DIVERGED
            continue
        for i in range(N_STATE):
            y[i] = pair.y[i, j]
            yp[i] = pair.y[i, S + j]
        g = renormalise(y, yp, GEAR_MASK, d0)
        if math.isfinite(g):
            logs[j, n_logs[j]] = g
            n_logs[j] += 1
        else:
            perturb(y, yp, GEAR_MASK, d0)
        for i in range(N_STATE):
            pair.y[i, S + j] = yp[i]
        pair.trig[T_COS, S + j] = math.cos(yp[PHI])
        pair.trig[T_SIN, S + j] = math.sin(yp[PHI])
        pair.trig[T_VALID, S + j] = 0.0
        pair.tau[S + j] = pair.tau[j]


@nb.njit(cache=True)
def _end_pairs(pair, carry, S):
    """The reference lanes back into the carry."""
    for j in range(S):
        for i in range(N_STATE):
            carry.y[i, j] = pair.y[i, j]
            carry.dy[i, j] = pair.dy[i, j]
        for i in range(3):
            carry.trig[i, j] = pair.trig[i, j]
        carry.tau[j] = pair.tau[j]
        carry.status[j] = pair.status[j]


@nb.njit(cache=True)
def _close_points(carry, eq, status, state_end):
    """End states kept; a diverged lane restarts from its static equilibrium, phase kept."""
    for j in range(carry.y.shape[1]):
        for i in range(N_STATE):
            state_end[j, i] = carry.y[i, j]
        if status[j] != STATUS_OK:
            phi = carry.y[PHI, j]
            for i in range(N_STATE):
                carry.y[i, j] = eq[j, i]
            carry.y[PHI, j] = phi
            carry.trig[T_COS, j] = math.cos(phi)
            carry.trig[T_SIN, j] = math.sin(phi)
            carry.trig[T_VALID, j] = 0.0
            carry.status[j] = STATUS_OK


def _record_plain(carry, P, h, plan, advance, res):
    """The record phase in one call; a lane diverging in it keeps no points."""
    S = P.shape[0]
    out = lanes.new_outputs(S, plan.n_rec // plan.spp + 4)
    running = carry.status == STATUS_OK
    advance(carry, P, lanes.LaneRun(h, plan.n_rec, plan.events, plan.stats, plan.limit), out)
    ok = running & (carry.status == STATUS_OK)
    res.status[running & ~ok] = STATUS_DIVERGED
    for j in np.nonzero(ok)[0]:
        _collect(out.poincare, 0, out.n_poincare[j], res.d, res.v, res.count, j)
    return out


def _record_lyapunov(carry, P, h, plan, advance, res):
    """The record phase a mesh period at a time, with a perturbed copy per lane."""
    S = P.shape[0]
    pair = lanes.new_carry(np.zeros((2 * S, N_STATE)))
    _start_pairs(carry, pair, S, plan.d0)
    P2 = np.ascontiguousarray(np.concatenate([P, P]))
    h2 = np.concatenate([h, h])
    out = lanes.new_outputs(2 * S, plan.n_rec // plan.spp + 4)
    periods = plan.n_rec // plan.spp
    logs = np.zeros((S, periods + 1))
    n_logs = np.zeros(S, dtype=np.int64)
    run = lanes.LaneRun(h2, plan.spp, plan.events, plan.stats, plan.limit)
    for _ in range(periods):
        prev = out.n_poincare[:S].copy()
        advance(pair, P2, run, out)
        _after_period(pair, S, out, prev, res.d, res.v, res.count, res.status, logs, n_logs,
                      plan.d0)
    _end_pairs(pair, carry, S)
    for j in range(S):
        if res.status[j] == STATUS_OK:
            _lyap_stats(logs[j], n_logs[j], res.lyap[j])
    return lanes.LaneOutputs(*(a[:S] for a in out))


def run_points(carry: lanes.LaneCarry, P: np.ndarray, h: np.ndarray, eq: np.ndarray,
               plan: Plan, advance=lanes.advance) -> PointsOut:
    """Run one point per lane from the carried states (new parameters ``P``, steps ``h``).

    ``carry`` ends in each lane's final state, or, for a diverged lane, back at its static
    equilibrium ``eq`` (phase kept), ready for the next point of a continuation.
    """
    S = P.shape[0]
    cap = plan.n_rec // plan.spp + 3
    res = PointsOut(np.full((S, cap), np.nan), np.full((S, cap), np.nan),
                    np.zeros(S, dtype=np.int64), np.zeros(S, dtype=np.int64),
                    np.full((S, 2), np.nan), np.zeros((S, N_STATE)),
                    np.zeros((S, N_KINDS), dtype=np.int64), np.zeros((S, lanes.N_STATS)))
    carry.trig[T_VALID] = 0.0                    # new parameters: F(y) must be recomputed
    carry.status[:] = STATUS_OK
    trans = lanes.new_outputs(S, 1)
    advance(carry, P, lanes.LaneRun(h, plan.n_trans, False, False, plan.limit), trans)
    res.status[:] = carry.status
    record = _record_lyapunov if plan.lyapunov else _record_plain
    out = record(carry, P, h, plan, advance, res)
    res.kinds[:] = out.kinds
    res.stats[:] = out.stats
    np.minimum(res.count, cap, out=res.count)
    _close_points(carry, eq, res.status, res.state_end)
    return res
