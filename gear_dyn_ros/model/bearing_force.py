"""The rolling-element bearings' forces on the bearing coordinates, read by the kernel per stage.

Why a block behind the packed vector rather than more packed entries: the defects' impulse
trains are seeded random sequences (model/bearing_trains.py builds them per chunk, in numpy),
so what the kernel needs is a table whose length changes from chunk to chunk.  The Simulator
appends the block (header + table) to ``derived.pack``'s vector only while a bearing defect or
an unbalance is set; a vector of the plain length (the lanes, the stepper, every healthy run)
has no bearing terms, and the kernel then runs exactly the operations it ran before.

Block layout (indices into the kernel's parameter vector ``p``):

* ``B_ON``: 1 when the block is present and to be used;
* ``B_UNB + j``: unbalance force coefficient of shaft j (0 pinion, 1 gear),
  ``m_u e (omega_h / z_j)^2 / (m_j b_c)`` = ``m_u e Omega_j^2 / (m_j b_c omega_n^2)``;
* ``B_DIR + 3 j + i``: unit vector (pinion x1 y1 z1, gear x2 y2 z2) along which the defect
  impulses push shaft j: against its static bearing load (the races' reaction);
* ``B_DEF + 4 d + (0, 1, 2, 3)``, defect ``d = 4 j + part`` (part 0 outer, 1 inner, 2 element,
  3 cage): offset of its rows in ``p``, row count, pulse width ``w`` in mesh phase [rad], and
  force coefficient ``severity / (m_j b_c omega_n^2)``;
* rows ``(start, gain)``: impulse k starts at unwrapped mesh phase ``start`` (``2 pi m + phi``)
  and lasts ``w``; ``gain`` is its load-zone factor in [0, 1].

The force of one impulse is the half-sine ``coef gain sin(pi (Phi - start) / w)`` for
``0 <= Phi - start < w``.  Forces are per ``m_j b_c omega_n^2``, the unit of the bearing rows
of eq. (21) (model/derived.py), so they add to the accelerations as they are.
"""

import math

import numba as nb

from .faults import GEAR_TEETH, PINION_TEETH, tooth
from .layout import N_PARAMS

TWO_PI = 2.0 * math.pi
N_DEFECTS = 8               # 2 shafts x (outer, inner, element, cage)
B_ON = N_PARAMS
B_UNB = B_ON + 1            # 2 entries
B_DIR = B_UNB + 2           # 6 entries
B_DEF = B_DIR + 6           # 4 per defect
B_ROWS = B_DEF + 4 * N_DEFECTS      # first table row
NO_BEARING = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""bearing_force without any term: six zero forces and the flag (entry 6) off."""


@nb.njit(cache=True, inline='always')
def bearing_on(p):
    """Whether p carries a bearing block that is switched on."""
    return p.shape[0] > B_ON and p[B_ON] != 0.0


@nb.njit(cache=True)
def _pulse(p, d, phi_total):
    """Force (times coef) of defect d's impulse active at phi_total, 0 when none is."""
    head = B_DEF + 4 * d
    n = int(p[head + 1])
    if n == 0 or p[head + 3] == 0.0:
        return 0.0
    off = int(p[head])
    lo = 0
    hi = n
    while lo < hi:                      # rows with start <= phi_total: [0, lo)
        mid = (lo + hi) // 2
        if p[off + 2 * mid] <= phi_total:
            lo = mid + 1
        else:
            hi = mid
    if lo == 0:
        return 0.0
    row = off + 2 * (lo - 1)
    x = phi_total - p[row]
    w = p[head + 2]
    if x >= w:
        return 0.0
    return p[head + 3] * p[row + 1] * math.sin(math.pi * x / w)


@nb.njit(cache=True)
def bearing_force(m, phi, p):
    """(f_x1, f_y1, f_z1, f_x2, f_y2, f_z2, on) at mesh cycle m and phase phi (any stage).

    Unbalance: ``u_j (cos theta_j, sin theta_j)`` in the shaft's radial plane (pinion x1-z1,
    gear y2-z2), theta_j the shaft angle (faults.py's convention); defects: the half-sine
    pulses of the table along B_DIR.  NO_BEARING when p has no block.
    """
    if not bearing_on(p):
        return NO_BEARING
    tp = (TWO_PI * tooth(m, PINION_TEETH) + phi) / PINION_TEETH
    tg = (TWO_PI * tooth(m, GEAR_TEETH) + phi) / GEAR_TEETH
    u1 = p[B_UNB]
    u2 = p[B_UNB + 1]
    phi_total = TWO_PI * m + phi
    f1 = 0.0
    f2 = 0.0
    for d in range(4):
        f1 += _pulse(p, d, phi_total)
        f2 += _pulse(p, d + 4, phi_total)
    return (u1 * math.cos(tp) + f1 * p[B_DIR], f1 * p[B_DIR + 1],
            u1 * math.sin(tp) + f1 * p[B_DIR + 2], f2 * p[B_DIR + 3],
            u2 * math.cos(tg) + f2 * p[B_DIR + 4], u2 * math.sin(tg) + f2 * p[B_DIR + 5], 1.0)
