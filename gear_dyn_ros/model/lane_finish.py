"""The rare part of a lane's step (lanes.py): finished by the scalar kernel's own code.

A lane is busy when its step needs more than the plain RK4 update: a clearance crossing
(kink splitting, events), the phase wrap (a section point, the next mesh cycle's fault
terms), a sample due on its grid, the divergence test, or a lane that is not running.  Its
block slots are copied to arrays and :func:`kernel.finish_step` (or, for a step that needs
only samples, the same sample code :func:`kernel.sample_rows`) does what the scalar kernel
does, so the lane's outputs are the scalar kernel's bit for bit.
"""

import numba as nb
import numpy as np

from . import kernel
from .faults import cycle_terms
from .kernel import DIVERGED, FASTMATH, OK, TWO_PI
from .lane_step import (_q_of, LW, O_COS, O_H, O_K, O_NS, O_SIN, O_STATUS, O_TAU, O_Y, put_g,
                        V_COS, V_K, V_SIN, V_TAU, V_Y, W_BIG, W_CROSSED)
from .layout import E_KIND, EVENT_ROW, MESH, N_STATE, PHI, ROW

SECTION_ROOM = kernel.MAX_SPLITS + 2        # section rows one step can produce, with margin


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _freeze(b, j):
    """Lane j keeps its state: the step's start is put back."""
    for i in range(N_STATE):
        b[(O_Y + i) * LW + j] = b[(V_Y + i) * LW + j]
        b[(O_K + i) * LW + j] = b[(V_K + i) * LW + j]
    b[O_COS * LW + j] = b[V_COS * LW + j]
    b[O_SIN * LW + j] = b[V_SIN * LW + j]
    b[O_TAU * LW + j] = b[V_TAU * LW + j]


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _stop(b, j, g, step, out):
    b[O_STATUS * LW + j] = DIVERGED
    out.steps[g] = step
    _freeze(b, j)


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _next_sample(grid, g):
    """tau of lane g's next sample, as the scalar kernel's needs_finish computes it."""
    if grid.dtau[g] > 0.0:
        return grid.tau0[g] + grid.k_next[g] * grid.dtau[g]
    return np.inf


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _finish_lane(b, j, g, step, p, run, out, lane, grid, smp):
    """The rare part of lane j's step, by the scalar kernel's finish_step on slot copies.

    g is the lane's index in the caller's arrays, p its packed parameters.  A step that
    diverges inside its kink splitting keeps the rows written before (as kernel.integrate's
    counts do)."""
    if b[O_STATUS * LW + j] != OK:
        _freeze(b, j)
        return
    if not b[W_BIG * LW + j] <= run.limit:
        _stop(b, j, g, step, out)
        return
    y, k1, y1, d1, scratch, sec, ev, sbuf, counts = lane
    for i in range(N_STATE):
        y[i] = b[(V_Y + i) * LW + j]
        k1[i] = b[(V_K + i) * LW + j]
        y1[i] = b[(O_Y + i) * LW + j]
        d1[i] = b[(O_K + i) * LW + j]
    h = b[O_H * LW + j]
    if b[W_CROSSED * LW + j] == 0.0 and b[(O_Y + PHI) * LW + j] < TWO_PI:
        # Only samples are due: what finish_step does then (kernel._outputs's sample rows on
        # the plain step [tau, tau + h]; no crossing, so no events and no split), directly.
        ta = b[V_TAU * LW + j]
        k, n = kernel.sample_rows(ta, ta + h, y, k1, y1, d1, p, grid.tau0[g], grid.dtau[g],
                                  sbuf, grid.k_next[g], 0, scratch[2], scratch[3])
        _store_outputs(g, (k, n, 0, 0), sec, ev, sbuf, out, smp)
        grid.k_next[g] = k
        b[O_NS * LW + j] = _next_sample(grid, g)
        return
    srun = kernel.Run(h, 0, grid.tau0[g], grid.dtau[g], run.want_events, run.limit)
    sout = kernel.Outputs(sbuf, sec, ev, counts)
    status, c1, s1, pos = kernel.finish_step(
        b[V_TAU * LW + j], h, b[W_CROSSED * LW + j] != 0.0, y, k1, y1, d1, b[O_COS * LW + j],
        b[O_SIN * LW + j], p, _q_of(b, j), srun, sout, (grid.k_next[g], 0, 0, 0), scratch)
    _store_outputs(g, pos, sec, ev, sbuf, out, smp)
    grid.k_next[g] = pos[0]
    b[O_NS * LW + j] = _next_sample(grid, g)
    if status == DIVERGED:
        _stop(b, j, g, step, out)
        return
    for i in range(N_STATE):
        b[(O_Y + i) * LW + j] = y1[i]
        b[(O_K + i) * LW + j] = d1[i]
    b[O_COS * LW + j] = c1
    b[O_SIN * LW + j] = s1
    if y1[MESH] != y[MESH]:         # a new mesh cycle: its fault terms (as kernel.integrate)
        put_g(b, j, cycle_terms(y1[MESH], p))


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _append_rows(rows, count, g, src, n_src):
    """Lane g's rows += the first n_src rows of src: stored up to the capacity, all counted."""
    cap = rows.shape[1]
    for k in range(n_src):
        n = count[g]
        if n < cap:
            for c in range(ROW):
                rows[g, n, c] = src[k, c]
        count[g] = n + 1


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _store_outputs(g, pos, sec, ev, sbuf, out, smp):
    """Samples, section rows and events of one lane's step into its output rows; kinds
    counted."""
    _append_rows(smp.rows, smp.n, g, sbuf, pos[1])
    _append_rows(out.poincare, out.n_poincare, g, sec, pos[2])
    cap_e = out.events.shape[1]
    for k in range(pos[3]):
        out.kinds[g, int(ev[k, E_KIND])] += 1
        n = out.n_events[g]
        if n < cap_e:
            for c in range(EVENT_ROW):
                out.events[g, n, c] = ev[k, c]
            out.n_events[g] = n + 1


@nb.njit(cache=True, fastmath=FASTMATH)
def _lane_scratch(sample_room):
    """Slot copies and scalar-kernel buffers for _finish_lane."""
    return (np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE),
            kernel.new_scratch(), np.empty((SECTION_ROOM, ROW)),
            np.empty((kernel.EVENT_ROOM, EVENT_ROW)), np.empty((sample_room, ROW)),
            np.zeros(6, dtype=np.int64))
