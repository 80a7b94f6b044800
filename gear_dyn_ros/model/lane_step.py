"""The SIMD pass of the lane-batched kernel (lanes.py): one plain RK4 step of a block of lanes.

A block keeps every per-lane quantity (state, F, trigonometry, coefficients, work rows) in one
flat array at compile-time offsets ``slot * LW + lane``: the compiler then knows that no store
of the SIMD loop overlaps another slot, and vectorises without run-time alias checks (with
separate 2-D arrays it did not vectorise at all).

Two passes run the same RK4 step over the LW lanes of a block:

* :func:`vector_step`: no gate code (gate.NONE, a compile-time constant), the plain model's
  loop, for blocks whose lanes all have the ungated mesh damping (the default);
* :func:`vector_step_general`, for a block with a lane whose mesh damping is gated
  (``mesh_damping: in_contact``) or that has a seeded fault: the gate by the state
  (gate.STATE) where the lane's reading asks for it, and the fault terms of the lane's mesh
  cycle (slots O_G, faults.cycle_terms, refreshed by lanes.py whenever the cycle changes) and
  its run-out excitation at the stage phases, exactly as kernel.integrate passes them.

A lane computes the same operations in either pass (the gate test and the faults' flag only
select), so its numbers do not depend on its neighbours, and a healthy block runs the plain
pass with no fault code at all.
"""

import numba as nb

from . import gate, kernel
from .codegen import simd_frame
from .faults import runout_force
from .kernel import FASTMATH, OK, TWO_PI
from .layout import MESH, N_PARAMS, N_STATE, P_OMEGA_H, P_RUN_ON, PHI

# Rows ("slots") of a block: every per-lane quantity at slot * LW + lane.
LW = 8
O_Y = 0                         # state (16): updated in place by the step
O_K = O_Y + N_STATE             # F(state) (16)
O_COS = O_K + N_STATE
O_SIN = O_COS + 1
O_TAU = O_COS + 2
O_STATUS = O_COS + 3
O_H = O_COS + 4
O_CH = O_COS + 5                # cos / sin of half a step's phase advance
O_SH = O_COS + 6
O_Q = O_COS + 7                 # frozen coefficients (N_PARAMS)
O_V = O_Q + N_PARAMS            # the step's start: state (16), F (16), cos, sin, tau; flags
V_Y = O_V
V_K = O_V + N_STATE
V_COS = V_K + N_STATE
V_SIN = V_COS + 1
V_TAU = V_COS + 2
W_BIG = V_COS + 3
W_CROSSED = V_COS + 4
W_BUSY = V_COS + 5
O_G = V_COS + 6                 # the mesh cycle's fault terms (faults.cycle_terms, 8 entries)
O_RM = O_G + 8                  # run-out excitation at the half step and at the step's end
O_R1 = O_RM + 1
O_NS = O_R1 + 1                 # tau of the lane's next sample (+inf: none; lanes.py)
N_SLOTS = O_NS + 1


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _q_of(b, j):
    """Lane j's frozen coefficient tuple (kernel.frozen, all N_PARAMS entries) from block b.

    Entries the step does not read cost nothing: their loads are dead code to LLVM."""
    r = O_Q
    return (b[(r + 0) * LW + j], b[(r + 1) * LW + j], b[(r + 2) * LW + j], b[(r + 3) * LW + j],
            b[(r + 4) * LW + j], b[(r + 5) * LW + j], b[(r + 6) * LW + j], b[(r + 7) * LW + j],
            b[(r + 8) * LW + j], b[(r + 9) * LW + j], b[(r + 10) * LW + j], b[(r + 11) * LW + j],
            b[(r + 12) * LW + j], b[(r + 13) * LW + j], b[(r + 14) * LW + j], b[(r + 15) * LW + j],
            b[(r + 16) * LW + j], b[(r + 17) * LW + j], b[(r + 18) * LW + j], b[(r + 19) * LW + j],
            b[(r + 20) * LW + j], b[(r + 21) * LW + j], b[(r + 22) * LW + j], b[(r + 23) * LW + j],
            b[(r + 24) * LW + j], b[(r + 25) * LW + j], b[(r + 26) * LW + j], b[(r + 27) * LW + j],
            b[(r + 28) * LW + j], b[(r + 29) * LW + j], b[(r + 30) * LW + j], b[(r + 31) * LW + j],
            b[(r + 32) * LW + j], b[(r + 33) * LW + j], b[(r + 34) * LW + j], b[(r + 35) * LW + j],
            b[(r + 36) * LW + j], b[(r + 37) * LW + j], b[(r + 38) * LW + j], b[(r + 39) * LW + j],
            b[(r + 40) * LW + j], b[(r + 41) * LW + j], b[(r + 42) * LW + j], b[(r + 43) * LW + j],
            b[(r + 44) * LW + j], b[(r + 45) * LW + j], b[(r + 46) * LW + j], b[(r + 47) * LW + j],
            b[(r + 48) * LW + j], b[(r + 49) * LW + j], b[(r + 50) * LW + j], b[(r + 51) * LW + j],
            b[(r + 52) * LW + j], b[(r + 53) * LW + j], b[(r + 54) * LW + j], b[(r + 55) * LW + j])


if N_PARAMS != 56:          # _q_of spells out every entry of the packed layout
    raise ImportError(f'lane_step._q_of lists 56 coefficients, layout.N_PARAMS is {N_PARAMS}')


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _g_of(b, j):
    """Lane j's mesh-cycle fault terms (faults.cycle_terms) from block b."""
    r = O_G
    return (b[r * LW + j], b[(r + 1) * LW + j], b[(r + 2) * LW + j], b[(r + 3) * LW + j],
            b[(r + 4) * LW + j], b[(r + 5) * LW + j], b[(r + 6) * LW + j], b[(r + 7) * LW + j])


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def put_g(b, j, g):
    """Slots O_G of lane j = the cycle's fault terms g (faults.cycle_terms)."""
    for i in range(8):
        b[(O_G + i) * LW + j] = g[i]


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _col(b, r, j):
    """Slots r .. r+13 of lane j as a tuple."""
    return (b[r * LW + j], b[(r + 1) * LW + j], b[(r + 2) * LW + j], b[(r + 3) * LW + j],
            b[(r + 4) * LW + j], b[(r + 5) * LW + j], b[(r + 6) * LW + j],
            b[(r + 7) * LW + j], b[(r + 8) * LW + j], b[(r + 9) * LW + j],
            b[(r + 10) * LW + j], b[(r + 11) * LW + j], b[(r + 12) * LW + j],
            b[(r + 13) * LW + j])


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _put_col(b, r, j, t):
    """Slots r .. r+13 of lane j = the 14-tuple t."""
    b[r * LW + j] = t[0]
    b[(r + 1) * LW + j] = t[1]
    b[(r + 2) * LW + j] = t[2]
    b[(r + 3) * LW + j] = t[3]
    b[(r + 4) * LW + j] = t[4]
    b[(r + 5) * LW + j] = t[5]
    b[(r + 6) * LW + j] = t[6]
    b[(r + 7) * LW + j] = t[7]
    b[(r + 8) * LW + j] = t[8]
    b[(r + 9) * LW + j] = t[9]
    b[(r + 10) * LW + j] = t[10]
    b[(r + 11) * LW + j] = t[11]
    b[(r + 12) * LW + j] = t[12]
    b[(r + 13) * LW + j] = t[13]


# The two passes spell out the same step: written as one inline function called from both
# loops, LLVM no longer vectorised the loop (numba 0.68: every operation scalar), so the
# body is repeated; the passes differ only in the arguments of rk4_core and derivative.

@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def vector_step(b, limit):
    """The SIMD pass over the block's lanes, in place; whether any lane is busy.

    Same operations as kernel.integrate's step (rotation of the phase's cos/sin, rk4_core,
    F at the end); a lane is flagged busy when the scalar kernel would do more than that
    (lanes.py finishes it).  The step's start goes to the V_* slots (what a busy lane's
    finish, or a frozen lane, needs), its end to the O_* slots, so no second pass copies the
    end over the start.  A sample due before the step's end (slot O_NS, the scalar kernel's
    needs_finish test) makes a lane busy too.  Most block-steps of a sweep have no busy lane.
    """
    simd_frame()            # aligned spills, the host's widest vectors (codegen.py)
    any_busy = False
    for j in range(LW):
        c0 = b[O_COS * LW + j]
        s0 = b[O_SIN * LW + j]
        c_half = b[O_CH * LW + j]
        s_half = b[O_SH * LW + j]
        h = b[O_H * LW + j]
        cm = c0 * c_half - s0 * s_half
        sm = s0 * c_half + c0 * s_half
        c1 = cm * c_half - sm * s_half
        s1 = sm * c_half + cm * s_half
        q = _q_of(b, j)
        y = _col(b, O_Y, j)
        k = _col(b, O_K, j)
        phi = b[(O_Y + PHI) * LW + j]
        tau = b[O_TAU * LW + j]
        o = kernel.rk4_core(y, k, h, q, cm, sm, c1, s1)
        big = kernel.max_abs(o)
        phi1 = phi + h * q[P_OMEGA_H]
        _put_col(b, V_Y, j, y)
        b[(V_Y + PHI) * LW + j] = phi
        b[(V_Y + MESH) * LW + j] = b[(O_Y + MESH) * LW + j]
        _put_col(b, V_K, j, k)
        b[(V_K + PHI) * LW + j] = b[(O_K + PHI) * LW + j]
        b[(V_K + MESH) * LW + j] = b[(O_K + MESH) * LW + j]
        b[V_COS * LW + j] = c0
        b[V_SIN * LW + j] = s0
        b[V_TAU * LW + j] = tau
        _put_col(b, O_Y, j, o)
        b[(O_Y + PHI) * LW + j] = phi1
        _put_col(b, O_K, j, kernel.derivative(o, q, c1, s1))
        b[(O_K + PHI) * LW + j] = q[P_OMEGA_H]
        b[(O_K + MESH) * LW + j] = 0.0
        b[O_COS * LW + j] = c1
        b[O_SIN * LW + j] = s1
        tau1 = tau + h
        b[O_TAU * LW + j] = tau1
        b[W_BIG * LW + j] = big
        crossed = kernel.any_crossing(y, o, q)
        b[W_CROSSED * LW + j] = 1.0 if crossed else 0.0
        busy = ((not big <= limit) | crossed | (phi1 >= TWO_PI)
                | (b[O_STATUS * LW + j] != OK) | (b[O_NS * LW + j] <= tau1))
        b[W_BUSY * LW + j] = 1.0 if busy else 0.0
        any_busy |= busy
    return any_busy


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _runout_pass(b):
    """Run-out excitation of every lane at its step's half and end phase (slots O_RM, O_R1):
    kernel.integrate's operations, in a loop of their own so that the step's loop has no libm
    call in it (which would keep LLVM from vectorising it)."""
    for j in range(LW):
        if b[(O_Q + P_RUN_ON) * LW + j] != 0.0:
            q = _q_of(b, j)
            m = b[(O_Y + MESH) * LW + j]
            phi = b[(O_Y + PHI) * LW + j]
            h = b[O_H * LW + j]
            w = q[P_OMEGA_H]
            b[O_RM * LW + j] = runout_force(m, phi + 0.5 * h * w, q)
            b[O_R1 * LW + j] = runout_force(m, phi + h * w, q)
        else:
            b[O_RM * LW + j] = 0.0
            b[O_R1 * LW + j] = 0.0


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def vector_step_general(b, limit):
    """:func:`vector_step` with the mesh damping gated by the state where a lane asks, and
    each lane's fault terms (kernel.integrate's operations: run-out at phi + h w / 2 and
    phi + h w from the unwrapped phase, the cycle's terms for the whole step)."""
    simd_frame()
    _runout_pass(b)
    any_busy = False
    for j in range(LW):
        c0 = b[O_COS * LW + j]
        s0 = b[O_SIN * LW + j]
        c_half = b[O_CH * LW + j]
        s_half = b[O_SH * LW + j]
        h = b[O_H * LW + j]
        cm = c0 * c_half - s0 * s_half
        sm = s0 * c_half + c0 * s_half
        c1 = cm * c_half - sm * s_half
        s1 = sm * c_half + cm * s_half
        q = _q_of(b, j)
        y = _col(b, O_Y, j)
        k = _col(b, O_K, j)
        phi = b[(O_Y + PHI) * LW + j]
        tau = b[O_TAU * LW + j]
        g = _g_of(b, j)
        r1 = b[O_R1 * LW + j]
        o = kernel.rk4_core(y, k, h, q, cm, sm, c1, s1, g, b[O_RM * LW + j], r1, gate.STATE)
        big = kernel.max_abs(o)
        phi1 = phi + h * q[P_OMEGA_H]
        _put_col(b, V_Y, j, y)
        b[(V_Y + PHI) * LW + j] = phi
        b[(V_Y + MESH) * LW + j] = b[(O_Y + MESH) * LW + j]
        _put_col(b, V_K, j, k)
        b[(V_K + PHI) * LW + j] = b[(O_K + PHI) * LW + j]
        b[(V_K + MESH) * LW + j] = b[(O_K + MESH) * LW + j]
        b[V_COS * LW + j] = c0
        b[V_SIN * LW + j] = s0
        b[V_TAU * LW + j] = tau
        _put_col(b, O_Y, j, o)
        b[(O_Y + PHI) * LW + j] = phi1
        _put_col(b, O_K, j, kernel.derivative(o, q, c1, s1, g, r1, gate.STATE))
        b[(O_K + PHI) * LW + j] = q[P_OMEGA_H]
        b[(O_K + MESH) * LW + j] = 0.0
        b[O_COS * LW + j] = c1
        b[O_SIN * LW + j] = s1
        tau1 = tau + h
        b[O_TAU * LW + j] = tau1
        b[W_BIG * LW + j] = big
        crossed = kernel.any_crossing(y, o, q)
        b[W_CROSSED * LW + j] = 1.0 if crossed else 0.0
        busy = ((not big <= limit) | crossed | (phi1 >= TWO_PI)
                | (b[O_STATUS * LW + j] != OK) | (b[O_NS * LW + j] <= tau1))
        b[W_BUSY * LW + j] = 1.0 if busy else 0.0
        any_busy |= busy
    return any_busy
