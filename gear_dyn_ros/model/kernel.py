"""Numba kernels: right-hand side of eq. (21), fixed-step RK4, dense output, contact events.

State vector (16 entries, dimensionless):
``[X1, Y1, Z1, X2, Y2, Z2, D, X1', Y1', Z1', X2', Y2', Z2', D', phi, m]`` with
``D = delta/b_c`` and derivatives with respect to ``tau = omega_n t``.  The mesh phase ``phi``
is a state (``phi' = omega_h``, kept in ``[0, 2 pi)``) so that omega_h can change between two
steps without a jump in the excitation; ``m`` counts the wraps of phi (mesh cycles, a float64
integer with m' = 0), so the unwrapped phase is ``2 pi m + phi`` and the teeth in mesh are
``m mod z`` (the seeded faults of faults.py).

Equations (eq. 21 with the readings documented in docs/model.md):

    N_j   = 2 zeta_mj D' + (m_e/m_j) K(phi) f(D)                  mesh force per m_j b_c w_n^2
    X1''  = -2 zeta_x1 X1' - kbar_x1 f(X1) - a1 N_1
    Y1''  = -2 zeta_y1 Y1' - kbar_y1 f(Y1) - s a2 N_1             s = +1 consistent, -1 printed
    Z1''  = -2 zeta_z1 Z1' - kbar_z1 f(Z1) + a3 N_1
    X2''  = -2 zeta_x2 X2' - kbar_x2 f(X2) + a1 N_2
    Y2''  = -2 zeta_y2 Y2' - kbar_y2 f(Y2) + s a2 N_2
    Z2''  = -2 zeta_z2 Z2' - kbar_z2 f(Z2) - a3 N_2
    D''   = a4 X1'' - a5 Y1'' - a6 Z1'' - a4 X2'' + a5 Y2'' + a6 Z2''
            - c zeta_m a6 D' - a6 K f(D) + g f_m + f_e
    K = 1 - eps cos(phi),  f_e = lambda w_h^2 sin(phi),  f = dead zone (eq. 19)
    c = 2 (mesh_damping_factor 4: 4), g = 1 (load_term a6_f_m: a6); with mesh_damping
    in_contact every D' above is 0 while |D| <= b (the teeth apart)
    (with seeded faults K and f_e gain the terms of faults.py; bearing defects and unbalance
    add bearing_force.py's forces to the six bearing rows)

Output rows (samples and Poincare points) are ``[tau, state(16), accelerations(7)]``;
event rows are ``[tau, kind, channel, velocity, position]`` (positions named in layout.py).
Nothing here allocates inside the step loop, and every function is cached on disk.

One engine: the RK4 step is written once, on tuples (:func:`rk4_core`), and both this scalar
kernel and the lane-batched kernel of lanes.py run it; whatever a step needs besides the plain
RK4 update (kink splitting, section points, samples, events, phase wrap) is
:func:`finish_step`, which both kernels call on one trajectory.  Strict IEEE arithmetic makes
the two bit-identical per trajectory.
"""

from collections import namedtuple
import math

import numba as nb
import numpy as np

from ..contract.events import (BACK_IMPACT, BACK_RELEASE, BEARING_CONTACT,  # noqa: F401
                               BEARING_RELEASE, DRIVE_CONTACT_LOSS, DRIVE_IMPACT)
from . import gate
from .bearing_force import bearing_force, bearing_on, NO_BEARING
from .faults import cycle_terms, HEALTHY, mesh_terms, runout_force
from .layout import (C_EVENTS, C_NEXT_SAMPLE, C_POINCARE, C_SAMPLES, C_STATUS, C_STEPS, D,
                     E_CHANNEL, E_KIND, E_POSITION, E_TAU, E_VELOCITY, EVENT_ROW, MESH, N_CHANNELS,
                     N_STATE, P_A, P_BACKLASH, P_BBAR, P_DAMP_FACTOR, P_DAMP_GATE, P_EPS,
                     P_F_M, P_KBAR, P_LAMBDA, P_LOAD_GAIN, P_ME_M1, P_ME_M2, P_OMEGA_H, P_RUN_ON,
                     P_SPLIT, P_YSIGN, P_ZETA_M, P_ZETA_M1, P_ZETA_M2, PHI, Q_2ZETA_B,
                     Q_2ZETA_M1, Q_2ZETA_M2, Q_2ZETA_M_A6, Q_FE, Q_LOAD, Q_SA2, R_ACC, R_STATE,
                     R_TAU, ROW, T_COS, T_SIN, T_VALID, VEL)

__all__ = ['EVENT_ROW', 'N_STATE', 'ROW', 'Carry', 'Outputs', 'Run', 'integrate', 'rhs']

TWO_PI = 2.0 * math.pi

N_KINDS = 6

# No fast-math: with 'contract'/'reassoc' LLVM may fuse or reorder operations differently
# depending on how a function is inlined, and a process that compiled the kernel afresh then
# differed in the last bit from one that loaded it from the cache.  Strict IEEE arithmetic keeps
# every process bit-identical (the node's stream equals a direct Simulator run exactly) for a
# cost of about 6 % in speed.  It is also what makes a lane of lanes.py equal this kernel.
FASTMATH = False

MAX_SPLITS = 6              # sub-steps per step at most (crossings beyond are stepped over)
MIN_FRACTION = 1e-7         # a crossing this close to a (sub-)step start counts as at the start
EVENT_ROOM = 2 * N_CHANNELS * (MAX_SPLITS + 1)   # events one step can produce at most

# Kernel status codes.
OK = 0
DIVERGED = 1
BUFFER_FULL = 2

# What integrate carries between calls, what it writes, and how far it goes (numba-compatible
# named tuples: the callers keep their arrays, the kernel keeps a short signature).
Carry = namedtuple('Carry', ['y', 'dy', 'trig', 'tau'])
"""y (16) state, dy (16) F(y), trig (3) [cos phi, sin phi, F(y) valid], tau (1)."""
Outputs = namedtuple('Outputs', ['samples', 'poincare', 'events', 'counts'])
"""(n, ROW) sample rows, (n, ROW) section rows, (n, EVENT_ROW) event rows, (6) int64 counters."""
Run = namedtuple('Run', ['h', 'n_steps', 'sample_tau0', 'sample_dtau', 'want_events', 'limit'])
"""Step [tau], steps, sample grid tau0 + k dtau (dtau <= 0: none), events wanted, |q| bound."""


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def dead_zone(x, b):
    """f(x) of eq. (4) written branch-free: x minus its clip to [-b, b]."""
    return x - min(max(x, -b), b)


@nb.njit(cache=True, inline='always')
def frozen(p):
    """Coefficients of the right-hand side as a tuple, products formed once per kernel call.

    A tuple keeps them in registers: read through an array, every store into a stage array could
    alias ``p`` and make LLVM reload every coefficient in every evaluation.  Layout = the packed
    vector's (layout.P_*) with the products named layout.Q_*.  The readings' products are
    exact in the default reading (factor 2.0 * zeta_m as ever, load f_m * 1.0 = f_m), so it
    computes the same bits as before the readings were selectable.
    """
    return (2.0 * p[0], 2.0 * p[1], 2.0 * p[2], 2.0 * p[3], 2.0 * p[4], 2.0 * p[5],
            p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13], p[14], p[15], p[16], p[17],
            2.0 * p[P_ZETA_M1], 2.0 * p[P_ZETA_M2], p[P_ME_M1], p[P_ME_M2], p[P_A],
            p[P_YSIGN] * p[P_A + 1], p[P_A + 2], p[P_A + 3], p[P_A + 4], p[P_A + 5],
            p[P_DAMP_FACTOR] * p[P_ZETA_M] * p[P_A + 5], p[P_BACKLASH], p[P_EPS],
            p[P_LAMBDA] * p[P_OMEGA_H] * p[P_OMEGA_H], p[P_OMEGA_H], p[P_F_M] * p[P_LOAD_GAIN],
            p[P_YSIGN], p[P_SPLIT], p[36], p[37], p[38], p[39], p[40], p[41], p[42], p[43],
            p[44], p[45], p[46], p[47], p[48], p[49], p[50], p[51], p[52], p[P_DAMP_FACTOR],
            p[P_LOAD_GAIN], p[P_DAMP_GATE])


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def accelerations(y, q, cos_phi, sin_phi, g=HEALTHY, r=0.0, side=gate.NONE, bf=NO_BEARING):
    """The seven accelerations of eq. (21) at state y (array or tuple), ``q = frozen(p)``.

    The phase enters through its cos/sin only: the trigonometric calls dominated the cost, and
    the RK4 stage phases phi, phi + h w/2 and phi + h w follow from one pair by rotation.
    ``g`` = faults.cycle_terms of the mesh cycle and ``r`` the run-out excitation at this
    stage; a cycle without faults (flag g[7] = 0, the defaults) computes the paper's model with
    exactly its operations.  ``side`` (gate.py): NONE, a compile-time constant in the hot
    loops of ungated readings, has no gate code; STATE gates the mesh damping by the state
    where ``mesh_damping`` is ``in_contact``; DRIVE, APART, BACK fix one region's law.
    ``bf`` = bearing_force.bearing_force at this stage (bearing defects and unbalance on the
    bearing rows; flag b[6] = 0: none).
    """
    k_t = 1.0 - q[P_EPS] * cos_phi
    f_e = q[Q_FE] * sin_phi
    if g[7] != 0.0:
        k_t, f_e = mesh_terms(k_t, f_e, g, cos_phi, sin_phi)
        f_e = f_e + r
    dz = dead_zone(y[D], q[P_BACKLASH])
    if side > gate.STATE:
        dz = gate.region_dead_zone(y[D], q[P_BACKLASH], side)
    fd = k_t * dz
    v_d = y[VEL + D]
    if side == gate.APART or (side == gate.STATE and q[P_DAMP_GATE] != 0.0 and dz == 0.0):
        v_d = 0.0           # mesh_damping 'in_contact': no damping inside the backlash
    n1 = q[Q_2ZETA_M1] * v_d + q[P_ME_M1] * fd
    n2 = q[Q_2ZETA_M2] * v_d + q[P_ME_M2] * fd
    b = Q_2ZETA_B
    k = P_KBAR
    c = P_BBAR
    acc0 = -q[b + 0] * y[7] - q[k + 0] * dead_zone(y[0], q[c + 0]) - q[P_A] * n1
    acc1 = -q[b + 1] * y[8] - q[k + 1] * dead_zone(y[1], q[c + 1]) - q[Q_SA2] * n1
    acc2 = -q[b + 2] * y[9] - q[k + 2] * dead_zone(y[2], q[c + 2]) + q[P_A + 2] * n1
    acc3 = -q[b + 3] * y[10] - q[k + 3] * dead_zone(y[3], q[c + 3]) + q[P_A] * n2
    acc4 = -q[b + 4] * y[11] - q[k + 4] * dead_zone(y[4], q[c + 4]) + q[Q_SA2] * n2
    acc5 = -q[b + 5] * y[12] - q[k + 5] * dead_zone(y[5], q[c + 5]) - q[P_A + 2] * n2
    if bf[6] != 0.0:
        acc0, acc1, acc2 = acc0 + bf[0], acc1 + bf[1], acc2 + bf[2]
        acc3, acc4, acc5 = acc3 + bf[3], acc4 + bf[4], acc5 + bf[5]
    acc6 = (q[P_A + 3] * (acc0 - acc3) - q[P_A + 4] * (acc1 - acc4)
            - q[P_A + 5] * (acc2 - acc5) - q[Q_2ZETA_M_A6] * v_d - q[P_A + 5] * fd
            + q[Q_LOAD] + f_e)
    return acc0, acc1, acc2, acc3, acc4, acc5, acc6


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def derivative(y, q, cos_phi, sin_phi, g=HEALTHY, r=0.0, side=gate.NONE, bf=NO_BEARING):
    """F(y) over the 14 dynamic entries as a tuple: velocities, then accelerations."""
    a = accelerations(y, q, cos_phi, sin_phi, g, r, side, bf)
    return (y[7], y[8], y[9], y[10], y[11], y[12], y[13],
            a[0], a[1], a[2], a[3], a[4], a[5], a[6])


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _axpy(y, a, k):
    """y + a k over the 14 dynamic entries."""
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3],
            y[4] + a * k[4], y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7],
            y[8] + a * k[8], y[9] + a * k[9], y[10] + a * k[10], y[11] + a * k[11],
            y[12] + a * k[12], y[13] + a * k[13])


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _combine1(y, h6, k1, k2, k3, k4, i):
    return y[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _combine(y, h6, k1, k2, k3, k4):
    """The RK4 weighted sum y + h/6 (k1 + 2 (k2 + k3) + k4) over the 14 dynamic entries."""
    return (_combine1(y, h6, k1, k2, k3, k4, 0), _combine1(y, h6, k1, k2, k3, k4, 1),
            _combine1(y, h6, k1, k2, k3, k4, 2), _combine1(y, h6, k1, k2, k3, k4, 3),
            _combine1(y, h6, k1, k2, k3, k4, 4), _combine1(y, h6, k1, k2, k3, k4, 5),
            _combine1(y, h6, k1, k2, k3, k4, 6), _combine1(y, h6, k1, k2, k3, k4, 7),
            _combine1(y, h6, k1, k2, k3, k4, 8), _combine1(y, h6, k1, k2, k3, k4, 9),
            _combine1(y, h6, k1, k2, k3, k4, 10), _combine1(y, h6, k1, k2, k3, k4, 11),
            _combine1(y, h6, k1, k2, k3, k4, 12), _combine1(y, h6, k1, k2, k3, k4, 13))


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def max_abs(o):
    """max |o_i| in index order from 0 (the divergence test; NaN handling as it always was)."""
    big = max(0.0, abs(o[0]))
    big = max(big, abs(o[1]))
    big = max(big, abs(o[2]))
    big = max(big, abs(o[3]))
    big = max(big, abs(o[4]))
    big = max(big, abs(o[5]))
    big = max(big, abs(o[6]))
    big = max(big, abs(o[7]))
    big = max(big, abs(o[8]))
    big = max(big, abs(o[9]))
    big = max(big, abs(o[10]))
    big = max(big, abs(o[11]))
    big = max(big, abs(o[12]))
    return max(big, abs(o[13]))


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def rk4_core(y, k1, h, q, cm, sm, c1, s1, g=HEALTHY, rm=0.0, r1=0.0, side=gate.NONE,
             bm=NO_BEARING, b1=NO_BEARING):
    """One classical RK4 step of the 14 dynamic entries from (y, k1 = F(y)); the one RK4 code.

    Stage phases are given by their cos/sin (cm, sm at the half step, c1, s1 at the end), so the
    phase itself is not a stage variable.  y and k1 are arrays or tuples; returns the new
    entries as a tuple.  ``g`` holds the mesh cycle's faults (faults.cycle_terms) for the
    whole step, rm and r1 the run-out excitation at the half step and the end; ``side`` a
    region of the gated mesh damping (accelerations); bm and b1 the bearing forces at the half
    step and the end.
    """
    hh = 0.5 * h
    k2 = derivative(_axpy(y, hh, k1), q, cm, sm, g, rm, side, bm)
    k3 = derivative(_axpy(y, hh, k2), q, cm, sm, g, rm, side, bm)
    k4 = derivative(_axpy(y, h, k3), q, c1, s1, g, r1, side, b1)
    return _combine(y, h / 6.0, k1, k2, k3, k4)


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def put(dst, src):
    """dst[:14] = src (a 14-tuple)."""
    dst[0] = src[0]
    dst[1] = src[1]
    dst[2] = src[2]
    dst[3] = src[3]
    dst[4] = src[4]
    dst[5] = src[5]
    dst[6] = src[6]
    dst[7] = src[7]
    dst[8] = src[8]
    dst[9] = src[9]
    dst[10] = src[10]
    dst[11] = src[11]
    dst[12] = src[12]
    dst[13] = src[13]


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def rhs_trig(y, q, cos_phi, sin_phi, dy, g=HEALTHY, r=0.0, side=gate.NONE, bf=NO_BEARING):
    """dy = F(y) given cos/sin of the phase and ``q = frozen(p)`` (faults: see derivative)."""
    put(dy, derivative(y, q, cos_phi, sin_phi, g, r, side, bf))
    dy[PHI] = q[P_OMEGA_H]
    dy[MESH] = 0.0


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def rhs(y, p, dy):
    """dy = F(y) for the full state (faults of y's mesh cycle); p = derived.pack's vector."""
    rhs_side(y, p, frozen(p), dy, gate.STATE)


# rhs_side and _rk4_free are called, not inlined: split_step takes them seven times, and numba's
# IR-level inlining re-types the caller after each copy (every copy expands derivative,
# mesh_terms, the gate and the bearing forces), which made the first compilation of integrate
# take about 8 minutes.  As calls they compile once; split_step is the rare path, and without
# fast-math a call computes the same bits as an inlined copy.  The every-step path (_rk4,
# rhs_trig in integrate) stays inlined: as a call it ran about 30 % slower.
@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def rhs_side(y, p, q, dy, side):
    """:func:`rhs` with the coefficients given (q = frozen(p)) and a region's law (gate.py)."""
    rhs_trig(y, q, math.cos(y[PHI]), math.sin(y[PHI]), dy, cycle_terms(y[MESH], p),
             runout_force(y[MESH], y[PHI], p), side, bearing_force(y[MESH], y[PHI], p))


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _rk4(y, k1, h, q, cm, sm, c1, s1, g, rm, r1, out, side=gate.NONE, bm=NO_BEARING,
         b1=NO_BEARING):
    """rk4_core on arrays: out = the step's end state (phase advanced by h omega_h).

    Returns max |out| so the caller can test divergence (NaN compares false)."""
    o = rk4_core(y, k1, h, q, cm, sm, c1, s1, g, rm, r1, side, bm, b1)
    put(out, o)
    out[PHI] = y[PHI] + h * q[P_OMEGA_H]
    out[MESH] = y[MESH]
    return max_abs(o)


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _hermite(y0, d0, y1, d1, h, th):
    """Cubic Hermite value at fraction th of a step of length h."""
    th2 = th * th
    th3 = th2 * th
    return ((2.0 * th3 - 3.0 * th2 + 1.0) * y0 + (th3 - 2.0 * th2 + th) * h * d0
            + (-2.0 * th3 + 3.0 * th2) * y1 + (th3 - th2) * h * d1)


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _store_row(out, row, tau, th, h, y0, d0, y1, d1, p, tmp, dtmp):
    """Write the dense-output state at fraction th of the step, plus its accelerations.

    The mesh counter is the step's (y0's), plus one in the row when the phase passed 2 pi."""
    for i in range(N_STATE):
        tmp[i] = _hermite(y0[i], d0[i], y1[i], d1[i], h, th)
    tmp[MESH] = y0[MESH]
    rhs(tmp, p, dtmp)
    out[row, R_TAU] = tau
    for i in range(N_STATE):
        out[row, R_STATE + i] = tmp[i]
    if tmp[PHI] >= TWO_PI:
        out[row, R_STATE + PHI] = tmp[PHI] - TWO_PI
        out[row, R_STATE + MESH] = tmp[MESH] + 1.0
    for i in range(7):
        out[row, R_ACC + i] = dtmp[VEL + i]


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _hermite_slope(y0, d0, y1, d1, h, th):
    """d/dth of :func:`_hermite` (per unit fraction of the step)."""
    th2 = th * th
    return ((6.0 * th2 - 6.0 * th) * (y0 - y1) + (3.0 * th2 - 4.0 * th + 1.0) * h * d0
            + (3.0 * th2 - 2.0 * th) * h * d1)


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _root(c, level, y0, d0, y1, d1, h):
    """Fraction of the step where coordinate c crosses level: a root of the Hermite cubic.

    Safeguarded Newton (Numerical Recipes' rtsafe): the bracket [lo, hi] keeps the sign change
    of the step's ends, a Newton step that would leave it (or stall) is replaced by a
    bisection, and the iteration stops when a step is below 1e-15 of the step length.  Newton
    converges quadratically from the secant start, so a crossing costs about five cubic
    evaluations where a bisection to the same resolution took fifty (the bisection was most
    of the cost of a clearance crossing).  Where the cubic has three roots in the step, the
    one found is inside the bracket, as it was with bisection.
    """
    a = y0[c]
    da = d0[c]
    b = y1[c]
    db = d1[c]
    g_lo = a - level
    g_hi = b - level
    if g_lo == 0.0:
        return 0.0
    if g_hi == 0.0:
        return 1.0
    up = g_hi > 0.0                    # g rises through the bracket
    lo = 0.0
    hi = 1.0
    x = g_lo / (g_lo - g_hi)           # secant start (in (0, 1): the ends differ in sign)
    dx_old = 1.0
    for _ in range(64):
        g = _hermite(a, da, b, db, h, x) - level
        if g == 0.0:
            return x
        if (g > 0.0) == up:
            hi = x
        else:
            lo = x
        slope = _hermite_slope(a, da, b, db, h, x)
        newton = x - g / slope if slope != 0.0 else -1.0
        if lo < newton < hi and abs(newton - x) < 0.5 * dx_old:
            dx = abs(newton - x)
            x = newton
        else:
            dx = 0.5 * (hi - lo)
            x = lo + dx
        dx_old = dx
        if dx < 1e-15 or hi - lo < 1e-15:
            break
    return x


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def channel(ch, p):
    """(state index, clearance) of channel ch: 0 the mesh (D, b), 1..6 the bearings."""
    if ch == 0:
        return D, p[P_BACKLASH]
    return ch - 1, p[P_BBAR + ch - 1]


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _events_in_step(ev, n_ev, tau, h, y0, d0, y1, d1, p):
    """Append every clearance crossing inside the step; returns the new event count."""
    for ch in range(N_CHANNELS):
        c, b = channel(ch, p)
        for side in range(2):
            level = b if side == 0 else -b
            g0 = y0[c] - level
            g1 = y1[c] - level
            if (g0 > 0.0) == (g1 > 0.0):
                continue
            th = _root(c, level, y0, d0, y1, d1, h)
            vel = _hermite(y0[c + VEL], d0[c + VEL], y1[c + VEL], d1[c + VEL], h, th)
            rising = g1 > 0.0
            if ch == 0:
                if side == 0:
                    kind = DRIVE_IMPACT if rising else DRIVE_CONTACT_LOSS
                else:
                    kind = BACK_RELEASE if rising else BACK_IMPACT
            else:
                outward = rising if side == 0 else not rising
                kind = BEARING_CONTACT if outward else BEARING_RELEASE
            ev[n_ev, E_TAU] = tau + th * h
            ev[n_ev, E_KIND] = kind
            ev[n_ev, E_CHANNEL] = ch
            ev[n_ev, E_VELOCITY] = vel
            ev[n_ev, E_POSITION] = level
            n_ev += 1
    return n_ev


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _first_crossing(y0, d0, y1, d1, h, p):
    """(fraction, channel): the earliest fraction of the step (> MIN_FRACTION) where a clearance
    level is crossed and its channel (0 the mesh), or (2, -1)."""
    best = 2.0
    best_ch = -1
    for ch in range(N_CHANNELS):
        c, b = channel(ch, p)
        for side in range(2):
            level = b if side == 0 else -b
            if ((y0[c] - level) > 0.0) != ((y1[c] - level) > 0.0):
                th = _root(c, level, y0, d0, y1, d1, h)
                if MIN_FRACTION < th < best:
                    best = th
                    best_ch = ch
    return best, best_ch


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def any_crossing(y, y1, q):
    """Whether some clearance level may lie between y and y1 (cheap, inclusive test)."""
    crossed = False
    for ch in range(N_CHANNELS):
        c, b = channel(ch, q)
        crossed |= ((y[c] - b) * (y1[c] - b) <= 0.0) | ((y[c] + b) * (y1[c] + b) <= 0.0)
    return crossed


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def sample_rows(ta, tb, ya, da, yb, db, p, tau0, dtau, rows, k_next, n_s, tmp, dtmp):
    """The samples of the grid tau0 + k dtau (k >= k_next) inside [ta, tb], as rows from
    n_s on; returns the new (k_next, n_s).  (Also the lane kernel's, for a lane whose step
    needs nothing but samples.)"""
    hh = tb - ta
    while True:
        ts = tau0 + k_next * dtau
        if ts > tb:
            break
        _store_row(rows, n_s, ts, (ts - ta) / hh, hh, ya, da, yb, db, p, tmp, dtmp)
        n_s += 1
        k_next += 1
    return k_next, n_s


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _outputs(ta, tb, ya, da, yb, db, p, run, out, pos, tmp, dtmp):
    """Samples, section point and events inside one (sub-)interval [ta, tb] of known ends.

    ``pos`` = (next sample index, samples, section points, events) written so far."""
    k_next, n_s, n_p, n_e = pos
    hh = tb - ta
    if run.sample_dtau > 0.0:
        k_next, n_s = sample_rows(ta, tb, ya, da, yb, db, p, run.sample_tau0, run.sample_dtau,
                                  out.samples, k_next, n_s, tmp, dtmp)
    if ya[PHI] < TWO_PI <= yb[PHI]:
        th = (TWO_PI - ya[PHI]) / (yb[PHI] - ya[PHI])
        _store_row(out.poincare, n_p, ta + th * hh, th, hh, ya, da, yb, db, p, tmp, dtmp)
        out.poincare[n_p, R_STATE + PHI] = 0.0
        out.poincare[n_p, R_STATE + MESH] = ya[MESH] + 1.0
        n_p += 1
    if run.want_events:
        n_e = _events_in_step(out.events, n_e, ta, hh, ya, da, yb, db, p)
    return k_next, n_s, n_p, n_e


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def _rk4_free(ya, da, hs, p, q, w, k_out, side):
    """RK4 over a sub-step of any length from ya: stage phases from libm (not rotation)."""
    phi = ya[PHI]
    m = ya[MESH]
    return _rk4(ya, da, hs, q, math.cos(phi + 0.5 * hs * w), math.sin(phi + 0.5 * hs * w),
                math.cos(phi + hs * w), math.sin(phi + hs * w), cycle_terms(m, p),
                runout_force(m, phi + 0.5 * hs * w, p), runout_force(m, phi + hs * w, p), k_out,
                side, bearing_force(m, phi + 0.5 * hs * w, p), bearing_force(m, phi + hs * w, p))


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def split_step(tau, tau1, th, ch, y, k1, y1, d1, p, q, run, out, pos, scratch):
    """The kink-splitting branch: sub-steps to each crossing, then on to the grid point tau1.

    The step from (tau, y, k1) crosses a clearance level (channel ch) at fraction th; its
    sub-steps end on the same grid point tau1 as the plain step would, re-checking the rest
    for a further crossing (at most MAX_SPLITS).  On return y1, d1 hold the end state and F of
    it.  With the mesh damping gated (mesh_damping in_contact) the crossings are located on a
    step with the law of the region it starts in, each sub-step keeps one region's law, and F
    at a mesh crossing is taken again with the law of the region entered (gate.py): every
    sub-step then integrates a smooth right-hand side.  Returns (status, pos).
    """
    ya, da, tmp, dtmp = scratch
    w = p[P_OMEGA_H]
    for i in range(N_STATE):
        ya[i] = y[i]
        da[i] = k1[i]
    gated = q[P_DAMP_GATE] != 0.0
    side = gate.side_of(y, q) if gated else gate.STATE      # (STATE: no gate, ungated)
    ta = tau
    big = 0.0
    stepped = False         # y1, d1 already hold the step over the rest (the trial step)
    if gated:
        # The plain step mixed both laws in its stages, so its crossing is only roughly where
        # the motion crosses: the step again with the law of the region it starts in.
        big = _rk4_free(ya, da, tau1 - ta, p, q, w, y1, side)
        rhs_side(y1, p, q, d1, side)
        th, ch = _first_crossing(ya, da, y1, d1, tau1 - ta, p)
        stepped = th >= 1.0
    for sub in range(MAX_SPLITS + 1):
        rem = tau1 - ta
        hs = th * rem if th < 1.0 else rem
        if not stepped:
            big = _rk4_free(ya, da, hs, p, q, w, y1, side)
        if not big <= run.limit:
            return DIVERGED, pos
        if not stepped:
            rhs_side(y1, p, q, d1, side)
        tb = tau1 if th >= 1.0 else ta + hs
        pos = _outputs(ta, tb, ya, da, y1, d1, p, run, out, pos, tmp, dtmp)
        for i in range(N_STATE):
            ya[i] = y1[i]
            da[i] = d1[i]
        ta = tb
        if th >= 1.0:
            break
        if gated and ch == 0:           # the teeth met or parted: the region entered
            side = gate.entered(ya, q)
            rhs_side(ya, p, q, da, side)
        # Trial step over the rest to look for a further crossing; without one, it is the
        # last sub-step itself (the same operations on the same values).
        rem = tau1 - ta
        big = _rk4_free(ya, da, rem, p, q, w, y1, side)
        rhs_side(y1, p, q, d1, side)
        th, ch = _first_crossing(ya, da, y1, d1, rem, p) if sub < MAX_SPLITS - 1 else (2.0, -1)
        stepped = th >= 1.0
    for i in range(N_STATE):
        y1[i] = ya[i]
        d1[i] = da[i]
    return OK, pos


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def needs_finish(y, y1, q, run, k_next, tau1):
    """(crossed, anything to do after the plain RK4 update): the test of the common fast path.

    Nothing is to be done when no clearance level may have been crossed, the phase did not
    pass 2 pi and no sample is due before tau1.
    """
    crossed = any_crossing(y, y1, q)
    return crossed, (crossed or y1[PHI] >= TWO_PI
                     or (run.sample_dtau > 0.0 and run.sample_tau0 + k_next * run.sample_dtau
                         <= tau1))


@nb.njit(cache=True, fastmath=FASTMATH, _nrt=False)
def finish_step(tau, h, crossed, y, k1, y1, d1, c1, s1, p, q, run, out, pos, scratch):
    """Everything a step needs after the plain RK4 update y -> (y1, d1 = F(y1)).

    Called only when :func:`needs_finish` says so.  Splits the step at a clearance crossing
    (when asked), writes the samples, section point and events that fall inside it, and wraps
    the phase into [0, 2 pi) (refreshing its cos/sin).  Returns (status, c1, s1, pos); y1, d1
    then hold the step's end.
    """
    tau1 = tau + h
    split = p[P_SPLIT] != 0.0
    th, ch = _first_crossing(y, k1, y1, d1, h, p) if (split and crossed) else (2.0, -1)
    if th >= 1.0:
        if (crossed or y1[PHI] >= TWO_PI
                or (run.sample_dtau > 0.0
                    and run.sample_tau0 + pos[0] * run.sample_dtau <= tau1)):
            pos = _outputs(tau, tau1, y, k1, y1, d1, p, run, out, pos, scratch[2], scratch[3])
    else:
        status, pos = split_step(tau, tau1, th, ch, y, k1, y1, d1, p, q, run, out, pos,
                                 scratch)
        if status == DIVERGED:
            return DIVERGED, c1, s1, pos
    if y1[PHI] >= TWO_PI:
        y1[PHI] -= TWO_PI
        y1[MESH] += 1.0
        c1 = math.cos(y1[PHI])
        s1 = math.sin(y1[PHI])
    return OK, c1, s1, pos


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def room(run, out):
    """(samples, section points, events) that may still be written before the buffers fill:
    a step writes at most ``per_step`` samples, one section point and EVENT_ROOM events."""
    per_step = 2 + (int(run.h / run.sample_dtau) if run.sample_dtau > 0.0 else 0)
    cap_s = out.samples.shape[0] - per_step if run.sample_dtau > 0.0 else 1 << 62
    cap_e = out.events.shape[0] - EVENT_ROOM if run.want_events else 1 << 62
    return cap_s, out.poincare.shape[0] - 1, cap_e


@nb.njit(cache=True, fastmath=FASTMATH)
def new_scratch():
    """Work arrays of split_step/finish_step: (ya, da, tmp, dtmp)."""
    return (np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE))


@nb.njit(cache=True, fastmath=FASTMATH)
def integrate(carry, p, run, out):
    """Advance ``carry.y`` (in place) by up to ``run.n_steps`` RK4 steps of size ``run.h``.

    Samples are taken on the grid ``sample_tau0 + k sample_dtau`` for ``k >= counts[5]``
    (``sample_dtau <= 0`` disables them), Poincare points at every phi = 0 (mod 2 pi) crossing,
    events at clearance crossings.  Stops early when an output buffer could overflow in the next
    step (status BUFFER_FULL) or when the state leaves ``|q| <= limit`` or is not finite
    (status DIVERGED, state left at the last good step).  Counters are written to
    ``out.counts`` (layout.C_*).

    ``carry.trig`` = ``[cos(phi), sin(phi), dy_valid]`` and ``carry.dy`` = F(y) are carried
    across calls: the phase's cos/sin is advanced by rotation every step and refreshed from phi
    at each section crossing (two libm calls saved per step), and F(y) is reused from the last
    step.  Carrying both keeps the results bit-identical however a run is chunked; the caller
    clears ``trig[2]`` whenever ``p`` or ``y`` changes so that F(y) is recomputed.

    With ``p[P_SPLIT] != 0`` a step in which a coordinate crosses a clearance level is split at
    the crossing (:func:`split_step`).  The dead zones make the right-hand side kink there;
    stepping across a kink drops fixed-step RK4 to second order, splitting restores fourth
    order (see the documentation of the model).
    """
    y, dy, trig, tau_arr = carry
    h = run.h
    k1 = np.empty(N_STATE)
    y1 = np.empty(N_STATE)
    d1 = np.empty(N_STATE)
    scratch = new_scratch()
    tau = tau_arr[0]
    q = frozen(p)
    w = p[P_OMEGA_H]
    status = OK
    pos = (out.counts[C_NEXT_SAMPLE], 0, 0, 0)
    cap_s, cap_p, cap_e = room(run, out)
    g = cycle_terms(y[MESH], p)
    run_on = p[P_RUN_ON] != 0.0
    gated = p[P_DAMP_GATE] != 0.0
    brg_on = bearing_on(p)
    if trig[T_VALID] == 0.0:
        rhs_trig(y, q, trig[T_COS], trig[T_SIN], dy, g, runout_force(y[MESH], y[PHI], p),
                 gate.STATE, bearing_force(y[MESH], y[PHI], p))
    for i in range(N_STATE):
        k1[i] = dy[i]
    c0 = trig[T_COS]
    s0 = trig[T_SIN]
    c_half = math.cos(0.5 * h * w)
    s_half = math.sin(0.5 * h * w)
    done = 0
    for _ in range(run.n_steps):
        if pos[1] > cap_s or pos[2] > cap_p or pos[3] > cap_e:
            status = BUFFER_FULL
            break
        cm = c0 * c_half - s0 * s_half
        sm = s0 * c_half + c0 * s_half
        c1 = cm * c_half - sm * s_half
        s1 = sm * c_half + cm * s_half
        rm = runout_force(y[MESH], y[PHI] + 0.5 * h * w, p) if run_on else 0.0
        r1 = runout_force(y[MESH], y[PHI] + h * w, p) if run_on else 0.0
        bm = bearing_force(y[MESH], y[PHI] + 0.5 * h * w, p) if brg_on else NO_BEARING
        b1 = bearing_force(y[MESH], y[PHI] + h * w, p) if brg_on else NO_BEARING
        # The gate's code only in the gated reading's copy of the step (gate.py).
        if gated:
            big = _rk4(y, k1, h, q, cm, sm, c1, s1, g, rm, r1, y1, gate.STATE, bm, b1)
        else:
            big = _rk4(y, k1, h, q, cm, sm, c1, s1, g, rm, r1, y1, bm=bm, b1=b1)
        if not big <= run.limit:      # also catches NaN
            status = DIVERGED
            break
        if gated:
            rhs_trig(y1, q, c1, s1, d1, g, r1, gate.STATE, b1)
        else:
            rhs_trig(y1, q, c1, s1, d1, g, r1, bf=b1)
        crossed, busy = needs_finish(y, y1, q, run, pos[0], tau + h)
        if busy:
            status, c1, s1, pos = finish_step(tau, h, crossed, y, k1, y1, d1, c1, s1, p, q,
                                              run, out, pos, scratch)
            if status == DIVERGED:
                break
            if y1[MESH] != y[MESH]:
                g = cycle_terms(y1[MESH], p)
        for i in range(N_STATE):
            y[i] = y1[i]
            k1[i] = d1[i]
        c0 = c1
        s0 = s1
        tau = tau + h
        done += 1
    tau_arr[0] = tau
    trig[T_COS] = c0
    trig[T_SIN] = s0
    trig[T_VALID] = 1.0
    for i in range(N_STATE):
        dy[i] = k1[i]
    out.counts[C_NEXT_SAMPLE] = pos[0]
    out.counts[C_SAMPLES] = pos[1]
    out.counts[C_POINCARE] = pos[2]
    out.counts[C_EVENTS] = pos[3]
    out.counts[C_STEPS] = done
    out.counts[C_STATUS] = status
