"""Points whose evidence is ambiguous, run longer until they decide (or are undecided).

A sweep point's class rests on a short record: its section points and an in-sweep Lyapunov
exponent with a batch-means standard error.  Where that evidence cannot decide
(``classify.ambiguity``: an exponent whose SIGMA-interval straddles an edge of the zero band,
a near-miss return, still-contracting section points, a period with a chaotic exponent), the
point is continued from its own final state for ``periods x 2**k`` mesh periods, k = 1 ..
budget, each round judged on its own record alone.  The first round that decides gives the
point's class and figures; a point still ambiguous after the last round is ``undecided``,
reported with the last round's figures.

Every round runs the pending points as lanes of ``run_points`` (one pair of lanes per point),
whose numbers do not depend on the lanes beside them, so a point's decision is a function of
its parameters, final state and evidence alone: the same in the serial sweep, the parallel
lanes and any tiling on Dask.
"""

from __future__ import annotations

from typing import Dict

import numpy as np

from ...model import lanes
from ...dynamics import classify as cl
from ...dynamics import poincare as pc
from .points import Plan, run_points, STATUS_OK
from .sweep_result import decided_labels, DECISION_FIELDS, undecided_figures  # noqa: F401


def evidence(d: np.ndarray, v: np.ndarray, count: np.ndarray) -> tuple:
    """(period, spread ratio, near-miss return) of rows of section points."""
    return (pc.detect_periods(d, v), cl.spread_ratio(d, v, count), pc.near_return(d, v))


def reasons(period: np.ndarray, lyap: np.ndarray, ratio: np.ndarray, near: np.ndarray,
            status: np.ndarray) -> np.ndarray:
    """classify.ambiguity of every row."""
    return np.array([cl.ambiguity(int(period[i]), float(lyap[i, 0]), float(lyap[i, 1]),
                                  float(ratio[i]), float(near[i]), int(status[i]))
                     for i in range(period.size)], dtype=np.int64)


def _round(todo: np.ndarray, tables, spp: int, periods: int, states: np.ndarray, d0: float,
           limit: float, advance) -> tuple:
    """Run the points ``todo`` for ``periods`` mesh periods from ``states``: their evidence."""
    carry = lanes.new_carry(states[todo])
    plan = Plan(0, int(periods) * spp, spp, True, float(d0), float(limit), False, False)
    out = run_points(carry, tables.p[todo], tables.h[todo], tables.eq[todo], plan, advance)
    return out, evidence(out.d, out.v, out.count)


def decide_points(tables, spp: int, periods: int, state_end: np.ndarray, d: np.ndarray,
                  v: np.ndarray, count: np.ndarray, lyap: np.ndarray, status: np.ndarray,
                  budget: int = cl.DECIDE_BUDGET, d0: float = 1.0e-8, limit: float = 1.0e3,
                  advance=lanes.advance) -> Dict[str, np.ndarray]:
    """The decision arrays (DECISION_FIELDS) of points with these records.

    ``tables``: the points' (p, h, eq) rows; ``periods``: the length of the record the
    given evidence came from (round k runs ``periods * 2**k``).
    """
    n = int(np.asarray(status).size)
    period, ratio, near = evidence(d, v, count)
    period = np.where(np.asarray(status) == STATUS_OK, period, -1)
    dec = {'dec_period': period.astype(np.int64), 'dec_lyap': np.array(lyap, dtype=float),
           'dec_ratio': np.asarray(ratio, dtype=float).reshape(n),
           'dec_near': np.asarray(near, dtype=float).reshape(n),
           'dec_rounds': np.zeros(n, dtype=np.int64),
           'dec_status': np.array(status, dtype=np.int64),
           'dec_periods': np.full(n, int(periods), dtype=np.int64)}
    dec['dec_reason'] = reasons(dec['dec_period'], dec['dec_lyap'], dec['dec_ratio'],
                                dec['dec_near'], dec['dec_status'])
    states = np.array(state_end, dtype=float)
    for k in range(1, int(budget) + 1):
        todo = np.nonzero(dec['dec_reason'] != cl.DECIDED)[0]
        if todo.size == 0:
            break
        length = int(periods) * 2 ** k
        out, (per, rat, nr) = _round(todo, tables, spp, length, states, d0, limit, advance)
        per = np.where(out.status == STATUS_OK, per, -1)
        states[todo] = out.state_end
        dec['dec_period'][todo] = per
        dec['dec_lyap'][todo] = out.lyap
        dec['dec_ratio'][todo] = rat
        dec['dec_near'][todo] = nr
        dec['dec_status'][todo] = out.status
        dec['dec_rounds'][todo] = k
        dec['dec_periods'][todo] = length
        dec['dec_reason'][todo] = reasons(per, out.lyap, rat, nr, out.status)
    return dec
