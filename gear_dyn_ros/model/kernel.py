"""Numba kernels: right-hand side of eq. (21), fixed-step RK4, dense output, contact events.

State vector (15 entries, dimensionless):
``[X1, Y1, Z1, X2, Y2, Z2, D, X1', Y1', Z1', X2', Y2', Z2', D', phi]`` with ``D = delta/b_c``
and derivatives with respect to ``tau = omega_n t``.  The mesh phase ``phi`` is a state
(``phi' = omega_h``, kept in ``[0, 2 pi)``) so that omega_h can change between two steps
without a jump in the excitation.

Equations (eq. 21 with the readings documented in the README):

    N_j   = 2 zeta_mj D' + (m_e/m_j) K(phi) f(D)                  mesh force per m_j b_c w_n^2
    X1''  = -2 zeta_x1 X1' - kbar_x1 f(X1) - a1 N_1
    Y1''  = -2 zeta_y1 Y1' - kbar_y1 f(Y1) - s a2 N_1             s = +1 consistent, -1 printed
    Z1''  = -2 zeta_z1 Z1' - kbar_z1 f(Z1) + a3 N_1
    X2''  = -2 zeta_x2 X2' - kbar_x2 f(X2) + a1 N_2
    Y2''  = -2 zeta_y2 Y2' - kbar_y2 f(Y2) + s a2 N_2
    Z2''  = -2 zeta_z2 Z2' - kbar_z2 f(Z2) - a3 N_2
    D''   = a4 X1'' - a5 Y1'' - a6 Z1'' - a4 X2'' + a5 Y2'' + a6 Z2''
            - 2 zeta_m a6 D' - a6 K f(D) + f_m + f_e
    K = 1 - eps cos(phi),  f_e = lambda w_h^2 sin(phi),  f = dead zone (eq. 19)

Output rows (samples and Poincare points) are ``[tau, state(15), accelerations(7)]``;
event rows are ``[tau, kind, channel, velocity, position]``.  Nothing here allocates inside the
step loop, and every function is cached on disk.
"""

import math

import numba as nb
import numpy as np

ROW = 23            # tau + 15 states + 7 accelerations
EVENT_ROW = 5       # tau, kind, channel, velocity, position
N_STATE = 15
TWO_PI = 2.0 * math.pi

# Event kinds.  Mesh (channel 0): crossings of D = +b and D = -b.
DRIVE_CONTACT_LOSS = 0      # D falls through +b: drive-side teeth separate
DRIVE_IMPACT = 1            # D rises through +b: drive-side re-contact (tooth impact)
BACK_IMPACT = 2             # D falls through -b: back-side impact
BACK_RELEASE = 3            # D rises through -b: back-side contact ends
BEARING_CONTACT = 4         # |X| grows through its clearance (channels 1..6 = x1..z2)
BEARING_RELEASE = 5         # |X| shrinks back into its clearance

# No fast-math: with 'contract'/'reassoc' LLVM may fuse or reorder operations differently
# depending on how a function is inlined, and a process that compiled the kernel afresh then
# differed in the last bit from one that loaded it from the cache.  Strict IEEE arithmetic keeps
# every process bit-identical (the node's stream equals a direct Simulator run exactly) for a
# cost of about 6 % in speed.
FASTMATH = False

# Index of the kink-splitting flag in the packed parameter vector (derived.P_SPLIT).
P_SPLIT = 35
MAX_SPLITS = 6              # sub-steps per step at most (crossings beyond are stepped over)
MIN_FRACTION = 1e-7         # a crossing this close to a (sub-)step start counts as at the start

# Kernel status codes.
OK = 0
DIVERGED = 1
BUFFER_FULL = 2

# Order of counters in the ``counts`` array shared with the Python side.
C_SAMPLES, C_POINCARE, C_EVENTS, C_STEPS, C_STATUS, C_NEXT_SAMPLE = range(6)


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def dead_zone(x, b):
    """f(x) of eq. (4) written branch-free: x minus its clip to [-b, b]."""
    return x - min(max(x, -b), b)


@nb.njit(cache=True, inline='always')
def _frozen(p):
    """Coefficients of the right-hand side as a tuple, products formed once per kernel call.

    A tuple keeps them in registers: read through an array, every store into a stage array could
    alias ``p`` and make LLVM reload every coefficient in every evaluation.  Layout = derived.P_*
    except: 0..5 hold 2 zeta_ij, 18/19 2 zeta_mj, 23 s a2, 28 2 zeta_m a6, 31 lambda omega_h^2.
    """
    return (2.0 * p[0], 2.0 * p[1], 2.0 * p[2], 2.0 * p[3], 2.0 * p[4], 2.0 * p[5],
            p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13], p[14], p[15], p[16], p[17],
            2.0 * p[18], 2.0 * p[19], p[20], p[21], p[22], p[34] * p[23], p[24], p[25], p[26],
            p[27], 2.0 * p[28] * p[27], p[29], p[30], p[31] * p[32] * p[32], p[32], p[33],
            p[34], p[35])


@nb.njit(cache=True, fastmath=FASTMATH)
def rhs(y, p, dy):
    """dy = F(y) for the 15-state system; p is the packed vector of derived.pack."""
    rhs_trig(y, _frozen(p), math.cos(y[14]), math.sin(y[14]), dy)


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def rhs_trig(y, q, cos_phi, sin_phi, dy):
    """F(y) given cos/sin of the phase (RK4 stages rotate them) and ``q = _frozen(p)``.

    (The trigonometric calls dominated the cost; the stage phases are phi, phi + h w/2 and
    phi + h w, whose cos/sin follow from one pair by the angle-addition formula.)
    """
    k_t = 1.0 - q[30] * cos_phi
    f_e = q[31] * sin_phi
    fd = k_t * dead_zone(y[6], q[29])
    v_d = y[13]
    n1 = q[18] * v_d + q[20] * fd
    n2 = q[19] * v_d + q[21] * fd
    acc0 = -q[0] * y[7] - q[6] * dead_zone(y[0], q[12]) - q[22] * n1
    acc1 = -q[1] * y[8] - q[7] * dead_zone(y[1], q[13]) - q[23] * n1
    acc2 = -q[2] * y[9] - q[8] * dead_zone(y[2], q[14]) + q[24] * n1
    acc3 = -q[3] * y[10] - q[9] * dead_zone(y[3], q[15]) + q[22] * n2
    acc4 = -q[4] * y[11] - q[10] * dead_zone(y[4], q[16]) + q[23] * n2
    acc5 = -q[5] * y[12] - q[11] * dead_zone(y[5], q[17]) - q[24] * n2
    acc6 = (q[25] * (acc0 - acc3) - q[26] * (acc1 - acc4) - q[27] * (acc2 - acc5)
            - q[28] * v_d - q[27] * fd + q[33] + f_e)
    for i in range(7):
        dy[i] = y[i + 7]
    dy[7] = acc0
    dy[8] = acc1
    dy[9] = acc2
    dy[10] = acc3
    dy[11] = acc4
    dy[12] = acc5
    dy[13] = acc6
    dy[14] = q[32]


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _hermite(y0, d0, y1, d1, h, th):
    """Cubic Hermite value at fraction th of a step of length h."""
    th2 = th * th
    th3 = th2 * th
    return ((2.0 * th3 - 3.0 * th2 + 1.0) * y0 + (th3 - 2.0 * th2 + th) * h * d0
            + (-2.0 * th3 + 3.0 * th2) * y1 + (th3 - th2) * h * d1)


@nb.njit(cache=True, fastmath=FASTMATH)
def _store_row(out, row, tau, th, h, y0, d0, y1, d1, p, tmp, dtmp):
    """Write the dense-output state at fraction th of the step, plus its accelerations."""
    for i in range(N_STATE):
        tmp[i] = _hermite(y0[i], d0[i], y1[i], d1[i], h, th)
    rhs(tmp, p, dtmp)
    out[row, 0] = tau
    for i in range(N_STATE):
        out[row, 1 + i] = tmp[i]
    if tmp[14] >= TWO_PI:
        out[row, 15] = tmp[14] - TWO_PI
    for i in range(7):
        out[row, 16 + i] = dtmp[7 + i]


@nb.njit(cache=True, fastmath=FASTMATH)
def _locate(c, level, y0, d0, y1, d1, h):
    """Fraction of the step where coordinate c crosses level (bisection on the Hermite cubic)."""
    lo = 0.0
    hi = 1.0
    g_lo = y0[c] - level
    for _ in range(52):
        mid = 0.5 * (lo + hi)
        g = _hermite(y0[c], d0[c], y1[c], d1[c], h, mid) - level
        if (g > 0.0) == (g_lo > 0.0):
            lo = mid
            g_lo = g
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


@nb.njit(cache=True, fastmath=FASTMATH)
def _events_in_step(ev, n_ev, tau, h, y0, d0, y1, d1, p):
    """Append every clearance crossing inside the step; returns the new event count."""
    for ch in range(7):
        c = 6 if ch == 0 else ch - 1
        b = p[29] if ch == 0 else p[11 + ch]
        for side in range(2):
            level = b if side == 0 else -b
            g0 = y0[c] - level
            g1 = y1[c] - level
            if (g0 > 0.0) == (g1 > 0.0):
                continue
            th = _locate(c, level, y0, d0, y1, d1, h)
            vel = _hermite(y0[c + 7], d0[c + 7], y1[c + 7], d1[c + 7], h, th)
            rising = g1 > 0.0
            if ch == 0:
                if side == 0:
                    kind = DRIVE_IMPACT if rising else DRIVE_CONTACT_LOSS
                else:
                    kind = BACK_RELEASE if rising else BACK_IMPACT
            else:
                outward = rising if side == 0 else not rising
                kind = BEARING_CONTACT if outward else BEARING_RELEASE
            ev[n_ev, 0] = tau + th * h
            ev[n_ev, 1] = kind
            ev[n_ev, 2] = ch
            ev[n_ev, 3] = vel
            ev[n_ev, 4] = level
            n_ev += 1
    return n_ev


@nb.njit(cache=True, fastmath=FASTMATH, inline='always')
def _rk4(y, k1, h, q, cm, sm, c1, s1, k2, k3, k4, yt, out):
    """One classical RK4 step from (y, k1 = F(y)); stage phases given by their cos/sin.

    Returns max |out| so the caller can test divergence (NaN compares false)."""
    # The phase enters only through (cm, sm, c1, s1): stages skip it, the end adds h omega_h.
    hh = 0.5 * h
    for i in range(14):
        yt[i] = y[i] + hh * k1[i]
    rhs_trig(yt, q, cm, sm, k2)
    for i in range(14):
        yt[i] = y[i] + hh * k2[i]
    rhs_trig(yt, q, cm, sm, k3)
    for i in range(14):
        yt[i] = y[i] + h * k3[i]
    rhs_trig(yt, q, c1, s1, k4)
    h6 = h / 6.0
    big = 0.0
    for i in range(14):
        out[i] = y[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        big = max(big, abs(out[i]))
    out[14] = y[14] + h * q[32]
    return big


@nb.njit(cache=True, fastmath=FASTMATH)
def _first_crossing(y0, d0, y1, d1, h, p):
    """Earliest fraction of the step (> MIN_FRACTION) where a clearance level is crossed, or 2."""
    best = 2.0
    for ch in range(7):
        c = 6 if ch == 0 else ch - 1
        b = p[29] if ch == 0 else p[11 + ch]
        for side in range(2):
            level = b if side == 0 else -b
            if ((y0[c] - level) > 0.0) != ((y1[c] - level) > 0.0):
                th = _locate(c, level, y0, d0, y1, d1, h)
                if MIN_FRACTION < th < best:
                    best = th
    return best


@nb.njit(cache=True, fastmath=FASTMATH)
def _outputs(ta, tb, ya, da, yb, db, p, sample_tau0, sample_dtau, k_next, samples, n_s,
             poincare, n_p, events, n_e, want_events, tmp, dtmp):
    """Samples, section point and events inside one (sub-)interval [ta, tb] of known ends."""
    hh = tb - ta
    if sample_dtau > 0.0:
        while True:
            ts = sample_tau0 + k_next * sample_dtau
            if ts > tb:
                break
            _store_row(samples, n_s, ts, (ts - ta) / hh, hh, ya, da, yb, db, p, tmp, dtmp)
            n_s += 1
            k_next += 1
    if ya[14] < TWO_PI <= yb[14]:
        th = (TWO_PI - ya[14]) / (yb[14] - ya[14])
        _store_row(poincare, n_p, ta + th * hh, th, hh, ya, da, yb, db, p, tmp, dtmp)
        poincare[n_p, 15] = 0.0
        n_p += 1
    if want_events:
        n_e = _events_in_step(events, n_e, ta, hh, ya, da, yb, db, p)
    return k_next, n_s, n_p, n_e


@nb.njit(cache=True, fastmath=FASTMATH)
def integrate(y, dy, trig, tau_arr, p, h, n_steps, sample_tau0, sample_dtau, samples,
              poincare, events, want_events, limit, counts):
    """Advance ``y`` (in place) by up to ``n_steps`` RK4 steps of size ``h`` from ``tau_arr[0]``.

    Samples are taken on the grid ``sample_tau0 + k sample_dtau`` for ``k >= counts[5]``
    (``sample_dtau <= 0`` disables them), Poincare points at every phi = 0 (mod 2 pi) crossing,
    events at clearance crossings.  Stops early when an output buffer could overflow in the next
    step (status BUFFER_FULL) or when the state leaves ``|q| <= limit`` or is not finite
    (status DIVERGED, state left at the last good step).  Counters are written to ``counts``.

    ``trig`` carries ``[cos(phi), sin(phi), dy_valid]`` and ``dy`` the derivative F(y) across
    calls: the phase's cos/sin is advanced by rotation every step and refreshed from phi at each
    section crossing (two libm calls saved per step), and F(y) is reused from the last step.
    Carrying both keeps the results bit-identical however a run is chunked; the caller clears
    ``trig[2]`` whenever ``p`` or ``y`` changes so that F(y) is recomputed.

    With ``p[P_SPLIT] != 0`` a step in which a coordinate crosses a clearance level is split at
    the crossing (located on the step's cubic Hermite) into sub-steps that end on the same grid
    point.  The dead zones make the right-hand side kink there; stepping across a kink drops
    fixed-step RK4 to second order, splitting restores fourth order (see the README).
    """
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    yt = np.empty(N_STATE)
    y1 = np.empty(N_STATE)
    d1 = np.empty(N_STATE)
    ya = np.empty(N_STATE)
    da = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    dtmp = np.empty(N_STATE)
    tau = tau_arr[0]
    q = _frozen(p)
    w = p[32]
    split = p[P_SPLIT] != 0.0
    n_s = 0
    n_p = 0
    n_e = 0
    status = OK
    k_next = counts[C_NEXT_SAMPLE]
    per_step = 2 + (int(h / sample_dtau) if sample_dtau > 0.0 else 0)
    cap_s = samples.shape[0]
    cap_p = poincare.shape[0]
    cap_e = events.shape[0]
    if trig[2] == 0.0:
        rhs_trig(y, q, trig[0], trig[1], dy)
    for i in range(N_STATE):
        k1[i] = dy[i]
    c0 = trig[0]
    s0 = trig[1]
    c_half = math.cos(0.5 * h * w)
    s_half = math.sin(0.5 * h * w)
    done = 0
    for _ in range(n_steps):
        if ((sample_dtau > 0.0 and n_s + per_step > cap_s) or n_p + 1 > cap_p
                or (want_events and n_e + 14 * (MAX_SPLITS + 1) > cap_e)):
            status = BUFFER_FULL
            break
        cm = c0 * c_half - s0 * s_half
        sm = s0 * c_half + c0 * s_half
        c1 = cm * c_half - sm * s_half
        s1 = sm * c_half + cm * s_half
        big = _rk4(y, k1, h, q, cm, sm, c1, s1, k2, k3, k4, yt, y1)
        if not big <= limit:      # also catches NaN
            status = DIVERGED
            break
        rhs_trig(y1, q, c1, s1, d1)
        tau1 = tau + h
        crossed = False
        for ch in range(7):
            c = 6 if ch == 0 else ch - 1
            b = p[29] if ch == 0 else p[11 + ch]
            crossed |= ((y[c] - b) * (y1[c] - b) <= 0.0) | ((y[c] + b) * (y1[c] + b) <= 0.0)
        th = _first_crossing(y, k1, y1, d1, h, p) if (split and crossed) else 2.0
        if th >= 1.0:
            if not (crossed or y1[14] >= TWO_PI
                    or (sample_dtau > 0.0 and sample_tau0 + k_next * sample_dtau <= tau1)):
                pass    # nothing to report inside this step: the common, fast path
            else:
                k_next, n_s, n_p, n_e = _outputs(tau, tau1, y, k1, y1, d1, p, sample_tau0,
                                                 sample_dtau, k_next, samples, n_s, poincare,
                                                 n_p, events, n_e, want_events, tmp, dtmp)
        else:
            # Sub-steps: to the kink, then (re-checked) on to the grid point tau1.
            for i in range(N_STATE):
                ya[i] = y[i]
                da[i] = k1[i]
            ta = tau
            for sub in range(MAX_SPLITS + 1):
                rem = tau1 - ta
                hs = th * rem if th < 1.0 else rem
                phi = ya[14]
                big = _rk4(ya, da, hs, q, math.cos(phi + 0.5 * hs * w),
                           math.sin(phi + 0.5 * hs * w), math.cos(phi + hs * w),
                           math.sin(phi + hs * w), k2, k3, k4, yt, y1)
                if not big <= limit:
                    status = DIVERGED
                    break
                rhs(y1, p, d1)
                tb = tau1 if th >= 1.0 else ta + hs
                k_next, n_s, n_p, n_e = _outputs(ta, tb, ya, da, y1, d1, p, sample_tau0,
                                                 sample_dtau, k_next, samples, n_s, poincare,
                                                 n_p, events, n_e, want_events, tmp, dtmp)
                for i in range(N_STATE):
                    ya[i] = y1[i]
                    da[i] = d1[i]
                ta = tb
                if th >= 1.0:
                    break
                # Trial step over the rest to look for a further crossing.
                rem = tau1 - ta
                phi = ya[14]
                _rk4(ya, da, rem, q, math.cos(phi + 0.5 * rem * w),
                     math.sin(phi + 0.5 * rem * w), math.cos(phi + rem * w),
                     math.sin(phi + rem * w), k2, k3, k4, yt, y1)
                rhs(y1, p, d1)
                th = _first_crossing(ya, da, y1, d1, rem, p) if sub < MAX_SPLITS - 1 else 2.0
            if status == DIVERGED:
                break
            for i in range(N_STATE):
                y1[i] = ya[i]
                d1[i] = da[i]
        if y1[14] >= TWO_PI:
            y1[14] -= TWO_PI
            c1 = math.cos(y1[14])
            s1 = math.sin(y1[14])
        for i in range(N_STATE):
            y[i] = y1[i]
            k1[i] = d1[i]
        c0 = c1
        s0 = s1
        tau = tau1
        done += 1
    tau_arr[0] = tau
    trig[0] = c0
    trig[1] = s0
    trig[2] = 1.0
    for i in range(N_STATE):
        dy[i] = k1[i]
    counts[C_SAMPLES] = n_s
    counts[C_POINCARE] = n_p
    counts[C_EVENTS] = n_e
    counts[C_STEPS] = done
    counts[C_STATUS] = status
    counts[C_NEXT_SAMPLE] = k_next
