"""Bifurcation sweeps on the lane-batched kernel: continuation segments run as lanes.

A sweep visits parameter values in order (up, or down with ``direction='down'``) and, in
continuation mode, starts each point from the state the previous one ended in, so coexisting
attractors and jumps show up as they do in a slow experiment.  The range is cut into
independent continuation segments; each segment is one lane of ``model/lanes.py``, so all
segments advance together in SIMD (and their blocks of lanes in parallel over numba's threads
with ``parallel=True``; the serial path gives the same numbers bit for bit).  ``overlap`` lets a
segment warm up over the points just before its first one (discarded), which hides the
restart at the segment boundary.  ``mode='fresh'`` starts every point from the static
equilibrium instead (points are then independent, many lanes per round).

The Python driver only loops over *rounds* (a few points per segment) to draw the progress
bar and to write a checkpoint from which an interrupted sweep resumes exactly.
"""

from __future__ import annotations

from collections import namedtuple
import hashlib
import json
import math
import os
import time
from typing import Any, Dict, List, Optional, Sequence

import numba as nb
import numpy as np

from ...model import lanes
from ...model.derived import derive, lane_table, static_equilibrium
from ...model.layout import N_STATE, PHI, T_COS
from ...model.params import GearParams, LIVE
from ...dynamics.classify import (label_points, LYAP_CHAOS,  # noqa: F401 (re-exported)
                                  SETTLING_RATIO)
from ...dynamics.lyapunov import DEFAULT_D0, estimate_from_logs, lane_exponents
from .errors import ExploreError
from .points import Plan, run_points, STATUS_DIVERGED, STATUS_OK  # noqa: F401
from .progress import Progress
from .sweep_result import SweepResult

PSEUDO = ('load_coefficient',)    # f = f_m / lambda (paper Section 3.3): sets lambda_e
SEGMENTS_PER_THREAD = 4 * lanes.LW   # default continuation segments (lanes) per thread ...
MIN_SEGMENT_POINTS = 16             # ... as long as each segment keeps this many points

Tables = namedtuple('Tables', ['p', 'h', 'eq'])
"""Per parameter value: packed parameters (n, N_PARAMS), RK4 step (n), static equilibrium."""
Results = namedtuple('Results', ['d', 'v', 'count', 'status', 'lyap', 'state_end'])
"""Per parameter value: section points, their count, status, exponent, final state."""
Segments = namedtuple('Segments', ['lo', 'hi', 'store_from'])
"""Per segment: first position (warm-up included), end, first stored position."""


def _carry_of(state: Dict[str, np.ndarray], segs: np.ndarray) -> lanes.LaneCarry:
    """The carried integrator state of some segments as lanes."""
    return lanes.LaneCarry(np.ascontiguousarray(state['Y'][segs].T),
                           np.ascontiguousarray(state['DY'][segs].T),
                           np.ascontiguousarray(state['TRIG'][segs].T),
                           state['TAU'][segs, 0].copy(), np.zeros(segs.size, dtype=np.int64))


def _keep_carry(state: Dict[str, np.ndarray], segs: np.ndarray, carry: lanes.LaneCarry) -> None:
    state['Y'][segs] = carry.y.T
    state['DY'][segs] = carry.dy.T
    state['TRIG'][segs] = carry.trig.T
    state['TAU'][segs, 0] = carry.tau


def _run_round(ids: np.ndarray, lo: np.ndarray, hi: np.ndarray, seg: Segments,
               order: np.ndarray, tables: Tables, state: Dict[str, np.ndarray], plan: Plan,
               advance) -> None:
    """Positions lo[j]..hi[j] of segments ids[j]: one point of every segment per lane batch."""
    for k in range(int(np.max(hi - lo))):
        act = np.nonzero(lo + k < hi)[0]
        segs = ids[act]
        pos = lo[act] + k
        idx = order[pos]
        carry = _carry_of(state, segs)
        out = run_points(carry, tables.p[idx], tables.h[idx], tables.eq[idx], plan, advance)
        _keep_carry(state, segs, carry)
        keep = pos >= seg.store_from[segs]
        i = idx[keep]
        state['d'][i] = out.d[keep]
        state['v'][i] = out.v[keep]
        state['count'][i] = out.count[keep]
        state['status'][i] = out.status[keep]
        state['lyap'][i] = out.lyap[keep]
        state['state_end'][i] = out.state_end[keep]
    state['cur'][ids] = hi


def refine_exponents(res: SweepResult, base: GearParams, periods: int = 600,
                     discard: int = 30, which: Optional[np.ndarray] = None,
                     d0: float = DEFAULT_D0) -> int:
    """Recompute the exponent of nonperiodic points over ``periods`` mesh periods.

    The in-sweep estimate (one per recorded period) is too short to separate chaos from
    quasi-periodicity reliably; this reruns the two-trajectory estimator from each point's
    final state, on the lane-batched kernel (one pair of lanes per point; the same numbers as
    the scalar two-trajectory estimator).  Returns the number of points refined.
    """
    if res.state_end is None:
        raise ExploreError('the sweep result holds no final states')
    if which is None:
        which = np.nonzero((res.period == 0) & (res.status == STATUS_OK))[0]
    which = np.asarray(which, dtype=np.int64)
    if which.size == 0:
        return 0
    plist = [point_params(base, res.name, float(res.values[i])) for i in which]
    logs, stored = lane_exponents(plist, res.state_end[which], periods, discard, d0)
    if res.lyap is None:
        res.lyap = np.full((res.values.size, 2), np.nan)
    for j, i in enumerate(which):
        est = estimate_from_logs(logs[j, :stored[j]], 1.0)      # per mesh period
        res.lyap[i] = (est.exponent, est.stderr)
    res.config['refined_exponents'] = {'periods': int(periods), 'points': int(which.size)}
    return int(which.size)


def decide_result(res: SweepResult, base: GearParams, budget: int = 3,
                  periods: Optional[int] = None, parallel: bool = True) -> None:
    """decide.decide_points of every point of a finished sweep (``res.decision``, in place).

    ``periods``: the length of the record behind ``res.lyap`` (default: the sweep's record,
    or the refined exponent's where refine_exponents ran).
    """
    from .decide import decide_points
    cfg = res.config
    if res.lyap is None or res.state_end is None:
        raise ExploreError('deciding needs a sweep with exponents (lyapunov) and final states')
    if periods is None:
        periods = max(int(cfg.get('record_periods', res.d.shape[1] - 3)),
                      int(cfg.get('refined_exponents', {}).get('periods', 0)))
    tab = _tables([point_params(base, res.name, float(x)) for x in res.values])
    res.decision = decide_points(tab, base.steps_per_period, periods, res.state_end, res.d,
                                 res.v, res.count, res.lyap, res.status, budget,
                                 float(cfg.get('d0', DEFAULT_D0)), float(cfg.get('limit', 1e3)),
                                 lanes.advance_parallel if parallel else lanes.advance)
    cfg['decided'] = {'budget': int(budget), 'periods': int(periods),
                      'undecided': len(res.undecided())}


# -- driver -----------------------------------------------------------------------------------

def point_params(base: GearParams, name: str, value: float) -> GearParams:
    """Parameter set of one sweep point (``load_coefficient`` f sets lambda_e = f_m / f)."""
    if name == 'load_coefficient':
        return base.with_changes(lambda_e=base.f_m / value)
    not_scalar = ('steps_per_period', 'force_sign', 'bearing_damping_ratios',
                  'bearing_half_clearance', 'split_at_clearances')
    if name not in LIVE or name in not_scalar:
        raise ExploreError(f'cannot sweep {name!r}: choose a live scalar parameter '
                           f'(omega_h, zeta, f_m, lambda_e, epsilon, half_backlash, ...) or '
                           f'load_coefficient')
    return base.with_changes(**{name: float(value)})


def _config(base: GearParams, name: str, values: np.ndarray, **kw: Any) -> Dict[str, Any]:
    cfg = {'base_params': base.to_dict(), 'name': name,
           'values_sha1': hashlib.sha1(np.ascontiguousarray(values).tobytes()).hexdigest(),
           'n_values': int(values.size), 'first': float(values[0]), 'last': float(values[-1])}
    cfg.update(kw)
    return cfg


def _tables(plist: List[GearParams]) -> Tables:
    return Tables(lane_table(plist, 'sweep'),
                  np.array([derive(q).step for q in plist]),
                  np.ascontiguousarray(np.stack([static_equilibrium(q) for q in plist])))


def _segments(n: int, mode: str, segments: Optional[int], overlap: int) -> Segments:
    """Continuation segments (or one per point for fresh starts)."""
    if mode == 'fresh':
        lo = np.arange(n, dtype=np.int64)
        return Segments(lo, lo + 1, lo.copy())
    n_seg = int(segments or min(SEGMENTS_PER_THREAD * nb.get_num_threads(),
                                n // MIN_SEGMENT_POINTS))
    n_seg = max(1, min(n_seg, n))
    bounds = np.linspace(0, n, n_seg + 1).round().astype(np.int64)
    store_from = bounds[:-1].copy()
    lo = np.maximum(0, store_from - int(overlap))
    lo[0] = 0
    return Segments(lo, bounds[1:].copy(), store_from)


def _fresh_state(tables: Tables, order: np.ndarray, seg: Segments, cap: int) -> Dict:
    """Every segment at the static equilibrium of its first point, phase and tau zero."""
    n = order.size
    n_seg = seg.lo.size
    Y = np.ascontiguousarray(tables.eq[order[seg.lo]])
    Y[:, PHI] = 0.0
    trig = np.zeros((n_seg, 3))
    trig[:, T_COS] = 1.0
    return {
        'Y': Y, 'DY': np.zeros((n_seg, N_STATE)), 'TRIG': trig,
        'TAU': np.zeros((n_seg, 1)), 'cur': seg.lo.copy(),
        'd': np.full((n, cap), np.nan), 'v': np.full((n, cap), np.nan),
        'count': np.zeros(n, dtype=np.int64), 'status': np.zeros(n, dtype=np.int64),
        'lyap': np.full((n, 2), np.nan), 'state_end': np.zeros((n, N_STATE)),
        'elapsed': np.zeros(1),
    }


def _load_checkpoint(checkpoint: Optional[str], resume: bool, key: str) -> Optional[Dict]:
    if not (resume and checkpoint and os.path.exists(checkpoint)):
        return None
    z = np.load(checkpoint, allow_pickle=False)
    if str(z['key']) != key:
        raise ExploreError(f'{checkpoint} belongs to a different sweep configuration')
    return {k: z[k].copy() for k in z.files if k != 'key'}


Setup = namedtuple('Setup', ['values', 'tables', 'order', 'seg', 'plan', 'mode', 'config',
                             'key', 'decide'])
"""Everything a sweep (or a range of its segments) runs from; ``key`` is its identity;
``decide`` the record doublings an ambiguous point may get (0: no decision stage)."""


def setup(base: GearParams, name: str, values: Sequence[float], transient_periods: int = 300,
          record_periods: int = 100, mode: str = 'continuation', direction: str = 'up',
          segments: Optional[int] = None, overlap: int = 0, lyapunov: bool = False,
          d0: float = DEFAULT_D0, limit: float = 1.0e3, decide: int = 0) -> Setup:
    """Check the inputs and build the tables, segments and identity of a sweep."""
    if decide and not lyapunov:
        raise ExploreError('deciding ambiguous points needs the exponent (lyapunov)')
    if mode not in ('continuation', 'fresh'):
        raise ExploreError("mode must be 'continuation' or 'fresh'")
    if direction not in ('up', 'down'):
        raise ExploreError("direction must be 'up' or 'down'")
    values = np.asarray(values, dtype=np.float64)
    n = values.size
    if n == 0:
        raise ExploreError('no parameter values to sweep')
    tables = _tables([point_params(base, name, float(v)) for v in values])
    order = np.arange(n, dtype=np.int64)
    if direction == 'down':
        order = order[::-1].copy()
    seg = _segments(n, mode, segments, overlap)
    overlap = 0 if mode == 'fresh' else overlap
    spp = base.steps_per_period
    plan = Plan(int(transient_periods) * spp, int(record_periods) * spp, spp, bool(lyapunov),
                float(d0), float(limit), False, False)
    cfg = _config(base, name, values, transient_periods=int(transient_periods),
                  record_periods=int(record_periods), mode=mode, direction=direction,
                  segments=int(seg.lo.size), overlap=int(overlap), lyapunov=bool(lyapunov),
                  d0=float(d0), limit=float(limit))
    if decide:
        cfg['decide_budget'] = int(decide)      # absent when 0: older identities unchanged
    return Setup(values, tables, order, seg, plan, mode, cfg, json.dumps(cfg, sort_keys=True),
                 int(decide))


def sweep(base: GearParams, name: str, values: Sequence[float], transient_periods: int = 300,
          record_periods: int = 100, mode: str = 'continuation', direction: str = 'up',
          segments: Optional[int] = None, overlap: int = 0, parallel: bool = True,
          lyapunov: bool = False, d0: float = DEFAULT_D0, limit: float = 1.0e3,
          checkpoint: Optional[str] = None, resume: bool = False,
          checkpoint_every_s: float = 10.0, progress: bool = True,
          rounds: int = 50, stop_after_rounds: Optional[int] = None,
          decide: int = 0) -> SweepResult:
    """Sweep ``name`` over ``values``; returns the section points of every value.

    ``decide`` > 0 runs every ambiguous point longer, up to that many record doublings, and
    labels those still ambiguous 'undecided' (:mod:`.decide`; needs ``lyapunov``).

    ``segments`` (continuation mode) defaults to SEGMENTS_PER_THREAD x numba's thread count
    (fewer if a segment would get less than MIN_SEGMENT_POINTS points): one segment is one lane
    of the SIMD kernel, so the lanes need many segments to fill.  It is part of the result's
    identity (recorded in ``config``), the thread count and ``parallel`` are not.
    ``stop_after_rounds`` raises KeyboardInterrupt after that many rounds (tests of resume).
    """
    su = setup(base, name, values, transient_periods, record_periods, mode, direction,
               segments, overlap, lyapunov, d0, limit, decide)
    state = (_load_checkpoint(checkpoint, resume, su.key)
             or _fresh_state(su.tables, su.order, su.seg, int(record_periods) + 3))
    elapsed = _run_rounds(state, su.seg, su.order, su.tables, su.plan, su.mode, rounds,
                          parallel, Progress(int(np.sum(su.seg.hi - su.seg.lo)),
                                             f'sweep {name}', enabled=progress),
                          checkpoint, su.key, checkpoint_every_s, stop_after_rounds)
    if checkpoint and os.path.exists(checkpoint):
        os.remove(checkpoint)
    res = result_of(su, name, state, elapsed)
    if su.decide:
        t0 = time.monotonic()
        res.decision = decide_rows(su, np.arange(su.values.size), state, parallel)
        res.elapsed_s += time.monotonic() - t0
    return res


def decide_rows(su: Setup, idx: np.ndarray, arrays: Dict[str, np.ndarray],
                parallel: bool = False) -> Dict[str, np.ndarray]:
    """decide.decide_points of the points ``idx`` of the sweep, from their arrays (rows in
    the order of ``idx``)."""
    from .decide import decide_points
    rows = np.arange(idx.size)
    tab = Tables(su.tables.p[idx], su.tables.h[idx], su.tables.eq[idx])
    return decide_points(tab, su.plan.spp, su.plan.n_rec // su.plan.spp,
                         arrays['state_end'][rows], arrays['d'][rows], arrays['v'][rows],
                         arrays['count'][rows], arrays['lyap'][rows], arrays['status'][rows],
                         su.decide, su.plan.d0, su.plan.limit,
                         lanes.advance_parallel if parallel else lanes.advance)


def result_of(su: Setup, name: str, state: Dict[str, np.ndarray],
              elapsed: float) -> SweepResult:
    """The SweepResult of a finished sweep's state (``d, v, count, status, lyap, state_end``)."""
    return SweepResult(name=name, values=su.values, d=state['d'], v=state['v'],
                       count=state['count'], status=state['status'],
                       lyap=state['lyap'] if su.plan.lyapunov else None,
                       state_end=state['state_end'], config=su.config, elapsed_s=elapsed)


POINT_FIELDS = ('d', 'v', 'count', 'status', 'lyap', 'state_end')


def segment_points(su: Setup, first: int, stop: int) -> np.ndarray:
    """Indices into ``values`` of the points that segments first .. stop-1 store."""
    if stop <= first:
        return np.zeros(0, dtype=np.int64)
    return su.order[int(su.seg.store_from[first]):int(su.seg.hi[stop - 1])]


def run_segments(su: Setup, first: int, stop: int, parallel: bool = False,
                 rounds: int = 50) -> Dict[str, np.ndarray]:
    """Segments first .. stop-1 alone: their points' arrays (POINT_FIELDS), in the order of
    :func:`segment_points`.

    A segment is one lane whose numbers do not depend on the lanes beside it, so these are
    bit for bit the rows the whole sweep gives those points (the tiles of sweep_dask).
    """
    state = _fresh_state(su.tables, su.order, su.seg, su.plan.n_rec // su.plan.spp + 3)
    outside = np.ones(su.seg.lo.size, dtype=bool)
    outside[first:stop] = False
    state['cur'][outside] = su.seg.hi[outside]
    _run_rounds(state, su.seg, su.order, su.tables, su.plan, su.mode, rounds, parallel,
                Progress(1, '', enabled=False), None, su.key, 0.0, None)
    idx = segment_points(su, first, stop)
    out = {f: state[f][idx] for f in POINT_FIELDS}
    if su.decide:
        out.update(decide_rows(su, idx, out, parallel))
    return out


def _run_rounds(state: Dict, seg: Segments, order: np.ndarray, tables: Tables, plan: Plan,
                mode: str, rounds: int, parallel: bool, bar: 'Progress',
                checkpoint: Optional[str], key: str, checkpoint_every_s: float,
                stop_after_rounds: Optional[int]) -> float:
    """Rounds until every segment is done; checkpoints as it goes.  Returns elapsed seconds."""
    n_seg = seg.lo.size
    if mode == 'fresh':
        per_round_segs = max(1, math.ceil(n_seg / rounds))
        step = 1
    else:
        per_round_segs = n_seg
        step = max(1, math.ceil(int(np.max(seg.hi - seg.lo)) / rounds))
    advance = lanes.advance_parallel if parallel else lanes.advance
    cur = state['cur']
    done0 = int(np.sum(cur - seg.lo))
    t0 = time.monotonic()
    elapsed0 = float(state['elapsed'][0])
    last_save = t0
    n_rounds = 0
    try:
        while True:
            active = np.nonzero(cur < seg.hi)[0]
            if active.size == 0:
                break
            ids = active[:per_round_segs].astype(np.int64)
            lo = cur[ids].copy()
            hi = np.minimum(lo + step, seg.hi[ids])
            _run_round(ids, lo, hi, seg, order, tables, state, plan, advance)
            n_rounds += 1
            bar.update(int(np.sum(cur - seg.lo)), done0)
            now = time.monotonic()
            state['elapsed'][0] = elapsed0 + now - t0
            if checkpoint and now - last_save > checkpoint_every_s:
                _save_checkpoint(checkpoint, key, state)
                last_save = now
            if stop_after_rounds is not None and n_rounds >= stop_after_rounds:
                raise KeyboardInterrupt
    except KeyboardInterrupt:
        if checkpoint:
            state['elapsed'][0] = elapsed0 + time.monotonic() - t0
            _save_checkpoint(checkpoint, key, state)
        raise
    return elapsed0 + time.monotonic() - t0


def _save_checkpoint(path: str, key: str, state: Dict[str, np.ndarray]) -> None:
    """Write atomically (temporary file, then rename), so a kill never leaves half a file."""
    tmp = path + '.tmp.npz'
    np.savez(tmp, key=key, **state)
    os.replace(tmp, path)
