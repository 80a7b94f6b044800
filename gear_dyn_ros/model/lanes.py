"""Lane-batched kernel: L independent trajectories advanced in lockstep, lane-innermost.

Sweeps, bifurcation diagrams, Lyapunov estimates and atlases integrate many trajectories that
differ in their parameters (and so in omega_h and the step h) but all take the same number of
steps per mesh period.  Here they advance together: the state is stored as ``(16, L)`` arrays
(structure of arrays, lane innermost), so the plain RK4 update of all lanes is one loop over
lanes that the compiler vectorises (SIMD across lanes).  Inside, lanes go in blocks of LW = 8
that keep every per-lane quantity in one flat array (the block's slots and its SIMD pass are
lane_step.py).  Blocks are independent, so they also run in parallel
(:data:`advance_parallel`).  Everything else a step may need (kink
splitting, the section point, events, the phase wrap, the divergence stop) is rare, and a lane
that needs it is finished by the scalar kernel's own :func:`kernel.finish_step` on a copy of
its column.

Bit-identity with the scalar kernel: the vector loop runs :func:`kernel.rk4_core` and
:func:`kernel.derivative`, the same code the scalar kernel runs, with the same operands in the
same order; with strict IEEE arithmetic (no fast-math, no contraction) a SIMD lane computes
exactly what a scalar register computes.  The rare part is the scalar code itself.  So each
lane reproduces ``kernel.integrate`` bit for bit on the same inputs (test/model/test_lanes.py).

Lanes carry a status: a lane that leaves ``|q| <= limit`` (or goes non-finite) is frozen at its
last good step with status DIVERGED while the others go on.  Lanes write section points,
events (rows up to a capacity, plus a count per kind that never overflows) and per-lane
statistics of the recorded motion; :func:`advance_sampled` also writes samples on each lane's
time grid and lets each lane take its own number of steps (lanes of different omega_h
advanced by the same time: a corpus, lane_group.py).
"""

from collections import namedtuple
import math

import numba as nb
import numpy as np

from . import gate, kernel
from .kernel import FASTMATH, OK, DIVERGED  # noqa: F401 (DIVERGED: lanes' status codes)
from .lane_finish import _finish_lane, _freeze, _lane_scratch, _next_sample
from .faults import cycle_terms, runout_force, window
from .lane_step import (_q_of, LW, N_SLOTS, O_CH, O_COS, O_G, O_H, O_K, O_NS,  # noqa: F401
                        O_Q, O_SH, O_SIN, O_STATUS, O_TAU, O_Y, put_g, V_COS, V_K, V_SIN, V_TAU,
                        V_Y, vector_step, vector_step_general, W_BIG, W_BUSY, W_CROSSED)
from .layout import (D, EVENT_ROW, MESH, N_PARAMS, N_STATE, P_BACKLASH, P_CRACK_S,
                     P_DAMP_GATE, P_EPS, P_OMEGA_H, P_PIT_F, P_RUN_ON, P_ZETA_M, PHI, ROW,
                     T_COS, T_SIN, T_VALID, VEL)

__all__ = ['LaneCarry', 'LaneGrid', 'LaneOutputs', 'LaneRun', 'LaneSamples', 'advance',
           'advance_parallel', 'advance_sampled', 'new_carry', 'new_outputs', 'PAUSED',
           'N_STATS', 'S_FORCE_MAX', 'S_FORCE_MIN', 'S_ACC2', 'S_STEPS']

LaneCarry = namedtuple('LaneCarry', ['y', 'dy', 'trig', 'tau', 'status'])
"""y (16, L), dy (16, L) = F(y), trig (3, L) [cos phi, sin phi, F valid], tau (L), status (L)."""
LaneRun = namedtuple('LaneRun', ['h', 'n_steps', 'want_events', 'want_stats', 'limit'])
"""h (L) step per lane [tau], steps (all lanes), events wanted, statistics wanted, |q| bound."""
LaneOutputs = namedtuple('LaneOutputs', ['poincare', 'n_poincare', 'events', 'n_events',
                                         'kinds', 'stats', 'steps'])
"""poincare (L, cap, ROW) and n_poincare (L) (counts every point, stores the first cap);
events (L, cap_e, EVENT_ROW) and n_events (L) stored rows; kinds (L, N_KINDS) count of each
event kind; stats (L, N_STATS) accumulated over the steps (see S_*); steps (L) done."""
LaneGrid = namedtuple('LaneGrid', ['tau0', 'dtau', 'k_next', 'n_steps'])
"""Per lane: the sample grid tau0 + k dtau (dtau <= 0: no samples), the grid index k of the
next sample (int64, carried across calls by the caller as the scalar kernel carries
counts[C_NEXT_SAMPLE]) and the steps of this call (int64: lanes may take different numbers)."""
LaneSamples = namedtuple('LaneSamples', ['rows', 'n'])
"""rows (L, cap, ROW): each lane's sample rows, the scalar kernel's; n (L) rows written (it
counts on past cap: the caller's capacity was too small and the rows beyond are lost)."""

PAUSED = 3      # status of a lane that has done its own n_steps while its block goes on

# Statistics accumulated per lane over the steps of calls with want_stats, at the step ends:
S_FORCE_MAX = 0     # max of the mesh force k(t) f(D) + 2 zeta_m D' (per k_m b_c)
S_FORCE_MIN = 1     # min of the same
S_ACC2 = 2          # sum over steps of the six bearing accelerations squared (dimensionless)
S_STEPS = 3         # steps accumulated
N_STATS = 4

_vector_step = vector_step     # the SIMD pass of the default readings (lane_step.py)


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _accumulate(b, P, g0, n_real, stats):
    """Statistics at the step end of every running lane: mesh force range, acceleration sum."""
    for j in range(n_real):
        if b[O_STATUS * LW + j] != OK:
            continue
        g = g0 + j
        c = b[O_COS * LW + j]
        k_t = 1.0 - b[(O_Q + P_EPS) * LW + j] * c
        s_cyc = b[O_G * LW + j]
        if s_cyc != 0.0:            # a cracked tooth in mesh: its stiffness (faults.py)
            k_t = k_t * (1.0 - s_cyc * window(c))
        dz = kernel.dead_zone(b[(O_Y + D) * LW + j], b[(O_Q + P_BACKLASH) * LW + j])
        damping = 2.0 * P[g, P_ZETA_M] * b[(O_Y + VEL + D) * LW + j]
        if P[g, P_DAMP_GATE] != 0.0 and dz == 0.0:
            damping = 0.0       # mesh_damping 'in_contact': F_n = 0 inside the backlash
        f = k_t * dz + damping
        stats[g, S_FORCE_MAX] = max(stats[g, S_FORCE_MAX], f)
        stats[g, S_FORCE_MIN] = min(stats[g, S_FORCE_MIN], f)
        a2 = 0.0
        for i in range(6):
            a = b[(O_K + VEL + i) * LW + j]
            a2 += a * a
        stats[g, S_ACC2] += a2
        stats[g, S_STEPS] += 1.0


@nb.njit(cache=True, fastmath=FASTMATH)
def _load_block(carry, P, run, grid, g0, b):
    """Block slots from lanes g0 .. g0+LW-1 (the last lane repeated to fill the block, with
    no samples); also the coefficients, the half-step rotations and F(y) where it is
    invalid."""
    L = P.shape[0]
    y = np.empty(N_STATE)
    dy = np.empty(N_STATE)
    for j in range(LW):
        g = min(g0 + j, L - 1)
        q = kernel.frozen(P[g])
        for k in range(N_PARAMS):
            b[(O_Q + k) * LW + j] = q[k]
        w = P[g, P_OMEGA_H]
        h = run.h[g]
        b[O_H * LW + j] = h
        b[O_CH * LW + j] = math.cos(0.5 * h * w)
        b[O_SH * LW + j] = math.sin(0.5 * h * w)
        for i in range(N_STATE):
            y[i] = carry.y[i, g]
            dy[i] = carry.dy[i, g]
        terms = cycle_terms(y[MESH], P[g])
        put_g(b, j, terms)
        if carry.trig[T_VALID, g] == 0.0:
            kernel.rhs_trig(y, q, carry.trig[T_COS, g], carry.trig[T_SIN, g], dy, terms,
                            runout_force(y[MESH], y[PHI], P[g]), gate.STATE)
        for i in range(N_STATE):
            b[(O_Y + i) * LW + j] = y[i]
            b[(O_K + i) * LW + j] = dy[i]
        b[O_COS * LW + j] = carry.trig[T_COS, g]
        b[O_SIN * LW + j] = carry.trig[T_SIN, g]
        b[O_TAU * LW + j] = carry.tau[g]
        b[O_STATUS * LW + j] = carry.status[g]
        b[O_NS * LW + j] = _next_sample(grid, g) if g == g0 + j else np.inf


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _store_block(b, g0, n_real, carry):
    for j in range(n_real):
        g = g0 + j
        for i in range(N_STATE):
            carry.y[i, g] = b[(O_Y + i) * LW + j]
            carry.dy[i, g] = b[(O_K + i) * LW + j]
        carry.trig[T_COS, g] = b[O_COS * LW + j]
        carry.trig[T_SIN, g] = b[O_SIN * LW + j]
        carry.trig[T_VALID, g] = 1.0
        carry.tau[g] = b[O_TAU * LW + j]
        carry.status[g] = int(b[O_STATUS * LW + j])


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _next_pause(grid, g0, n_real, step, n_block):
    """The first step after ``step`` at which a lane of the block has done its own steps."""
    at = n_block
    for j in range(n_real):
        n = grid.n_steps[g0 + j]
        if step < n < at:
            at = n
    return at


@nb.njit(cache=True, fastmath=FASTMATH)
def advance_block(carry, P, run, out, blk, grid, smp):
    """Block blk (lanes blk*LW ...) through each lane's grid.n_steps.

    The block steps as long as its longest lane; a lane that has done its own steps is
    PAUSED (a frozen lane, as a diverged one is) for the rest of the call."""
    L = P.shape[0]
    g0 = blk * LW
    n_real = min(LW, L - g0)
    b = np.empty(N_SLOTS * LW)
    _load_block(carry, P, run, grid, g0, b)
    room = 4
    n_block = 0
    for j in range(n_real):
        g = g0 + j
        out.steps[g] = grid.n_steps[g] if carry.status[g] == OK else 0
        n_block = max(n_block, grid.n_steps[g])
        if grid.dtau[g] > 0.0:
            room = max(room, int(run.h[g] / grid.dtau[g]) + 4)
    lane = _lane_scratch(room)
    general = _needs_general(P, g0, n_real)
    pause_at = _next_pause(grid, g0, n_real, -1, n_block)
    for step in range(n_block):
        if step == pause_at:
            for j in range(n_real):
                if grid.n_steps[g0 + j] == step and b[O_STATUS * LW + j] == OK:
                    b[O_STATUS * LW + j] = PAUSED
            pause_at = _next_pause(grid, g0, n_real, step, n_block)
        if vector_step_general(b, run.limit) if general else vector_step(b, run.limit):
            for j in range(n_real):
                if b[W_BUSY * LW + j] != 0.0:
                    _finish_lane(b, j, g0 + j, step, P[g0 + j], run, out, lane, grid, smp)
            for j in range(n_real, LW):     # padding lanes: any outputs are thrown away
                if b[W_BUSY * LW + j] != 0.0:
                    _freeze(b, j)
        if run.want_stats:
            _accumulate(b, P, g0, n_real, out.stats)
    for j in range(n_real):
        if b[O_STATUS * LW + j] == PAUSED:
            b[O_STATUS * LW + j] = OK
    _store_block(b, g0, n_real, carry)


@nb.njit(cache=True, fastmath=FASTMATH)
def _plain_grid(L, n_steps):
    """No samples, every lane run.n_steps: what advance and advance_parallel run with."""
    return (LaneGrid(np.zeros(L), np.zeros(L), np.zeros(L, dtype=np.int64),
                     np.full(L, n_steps, dtype=np.int64)),
            LaneSamples(np.empty((1, 1, ROW)), np.zeros(L, dtype=np.int64)))


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _needs_general(P, g0, n_real):
    """Whether a lane of the block has the mesh damping gated (mesh_damping in_contact) or a
    seeded fault (crack, pitting, run-out): then the block runs the general SIMD pass."""
    for j in range(n_real):
        p = P[g0 + j]
        if (p[P_DAMP_GATE] != 0.0 or p[P_CRACK_S] != 0.0 or p[P_CRACK_S + 1] != 0.0
                or p[P_PIT_F] != 0.0 or p[P_PIT_F + 1] != 0.0 or p[P_RUN_ON] != 0.0):
            return True
    return False


@nb.njit(cache=True, fastmath=FASTMATH)
def advance(carry, P, run, out):
    """Advance every lane by ``run.n_steps`` steps of its own size ``run.h[l]``.

    ``P`` is (L, N_PARAMS): lane l's packed parameters (derived.pack).  Lane l ends exactly
    where ``kernel.integrate`` on its column would (bit for bit), with the same section points
    and events.  The output counters are *added to* (a run may span several calls); the caller
    zeroes them.  ``out.steps`` is set to the steps each lane did in this call.
    """
    grid, smp = _plain_grid(P.shape[0], run.n_steps)
    for blk in range((P.shape[0] + LW - 1) // LW):
        advance_block(carry, P, run, out, blk, grid, smp)


@nb.njit(cache=True, fastmath=FASTMATH)
def advance_sampled(carry, P, run, grid, out, smp):
    """:func:`advance` with samples on each lane's grid and each lane's own number of steps
    (``grid``; ``run.n_steps`` is not read).

    Lane l writes the sample rows ``kernel.integrate`` would write on its grid
    (``smp.rows[l, :smp.n[l]]``, counters added to) and ``grid.k_next[l]`` moves on as the
    scalar kernel's counts[C_NEXT_SAMPLE] does, so a lane's samples, section points and events
    equal the scalar kernel's bit for bit however the calls are cut.
    """
    for blk in range((P.shape[0] + LW - 1) // LW):
        advance_block(carry, P, run, out, blk, grid, smp)


# Its own function, not a second njit of ``advance``'s Python function: numba names a cache
# entry by the function's name and line and does not key it on ``parallel``, so the two
# variants shared one entry and the threaded sweep loaded the serial code from the cache
# (2 threads, 1 busy: measured 0.96 s wall for 1.08 CPU s against 0.44 s for 0.84 compiled
# afresh).  test/model/test_model_lanes.py checks that both threads work.
@nb.njit(cache=True, fastmath=FASTMATH, parallel=True)
def _advance_threads(carry, P, run, out, grid, smp):
    """:func:`advance` with its blocks spread over numba's threads.

    (grid and smp come in as arguments: a tuple unpacked inside a parallel function is
    something numba's parfor lowering cannot pass to the loop body.)"""
    for blk in nb.prange((P.shape[0] + LW - 1) // LW):
        advance_block(carry, P, run, out, blk, grid, smp)


def advance_parallel(carry, P, run, out):
    """advance with its blocks spread over numba's threads (same results: blocks are
    independent).

    Blocks differ in cost (crossings, divergence), so the threads take them one at a time
    instead of in equal shares (numba's default), and no thread idles at the end of a call.
    (Set from Python: numba cannot cache a kernel that sets the chunk size itself.)
    """
    grid, smp = _plain_grid(P.shape[0], run.n_steps)
    with nb.parallel_chunksize(1):
        _advance_threads(carry, P, run, out, grid, smp)


@nb.njit(cache=True, fastmath=FASTMATH)
def invalidate(carry, j):
    """After lane j's state or parameters changed: cos/sin from its phase, F(y) to recompute.

    (libm through numba, as the scalar side's stepper.invalidate: numpy's own cos/sin may
    differ from libm in the last bit.)"""
    carry.trig[T_COS, j] = math.cos(carry.y[PHI, j])
    carry.trig[T_SIN, j] = math.sin(carry.y[PHI, j])
    carry.trig[T_VALID, j] = 0.0


@nb.njit(cache=True, fastmath=FASTMATH)
def invalidate_all(carry):
    for j in range(carry.y.shape[1]):
        invalidate(carry, j)


def new_carry(states: np.ndarray) -> LaneCarry:
    """Lanes starting from ``states`` (L, 16) at tau = 0, F(y) still to compute."""
    y = np.ascontiguousarray(np.asarray(states, dtype=np.float64).T)
    L = y.shape[1]
    carry = LaneCarry(y, np.zeros((N_STATE, L)), np.zeros((3, L)), np.zeros(L),
                      np.zeros(L, dtype=np.int64))
    invalidate_all(carry)
    return carry


def new_outputs(lanes: int, section_capacity: int, event_capacity: int = 0) -> LaneOutputs:
    """Zeroed outputs for ``lanes`` lanes (statistics start at +-inf for the force range)."""
    stats = np.zeros((lanes, N_STATS))
    stats[:, S_FORCE_MAX] = -np.inf
    stats[:, S_FORCE_MIN] = np.inf
    return LaneOutputs(np.full((lanes, max(1, section_capacity), ROW), np.nan),
                       np.zeros(lanes, dtype=np.int64),
                       np.zeros((lanes, max(1, event_capacity), EVENT_ROW)),
                       np.zeros(lanes, dtype=np.int64),
                       np.zeros((lanes, kernel.N_KINDS), dtype=np.int64), stats,
                       np.zeros(lanes, dtype=np.int64))
