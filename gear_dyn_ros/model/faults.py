"""Seeded gear faults (crack, pitting, run-out): which tooth meshes, what a fault adds to eq. 21.

The mesh counter ``m`` (state entry ``layout.MESH``) counts completed mesh cycles, so during
cycle ``m`` pinion tooth ``m mod z1`` and gear tooth ``m mod z2`` are in mesh and the shaft
angles are ``(2 pi (m mod z) + phi) / z`` (``analysis.nvh.orders`` uses the same convention).

* **Crack / chipped tooth** (severity ``s``): the mesh stiffness of the cycle in which that
  tooth meshes is ``K = (1 - eps cos phi) (1 - s W(phi))`` with the window
  ``W = ((1 - cos phi) / 2)^4 = sin^8(phi / 2)``: 1 at the pitch point (phi = pi), zero with
  its first seven derivatives at the cycle ends, so that switching the tooth at the phase wrap
  leaves the right-hand side C7 in time and RK4 keeps its fourth order.  Pinion and gear
  cracks in one cycle combine as ``1 - s_cyc W`` with ``s_cyc = 1 - (1 - s_p)(1 - s_g)``.
* **Pitting / spall** (amplitude ``a`` [m], width ``w`` of a mesh cycle): a transmission-error
  bump ``e = a B(phi)``, ``B = u^8`` with ``u = (c0 - cos phi)_+ / (1 + c0)``,
  ``c0 = -cos(pi w)``: centred on the pitch point (B(pi) = 1), support ``|phi - pi| < pi w``,
  C7 at the support's edges.  It enters like f_e, as ``-e'' = -a omega_h^2 B''(phi)`` with
  ``B'' = 8 u^6 (7 sin^2 phi / (1 + c0)^2 + u cos phi / (1 + c0))`` (positive ``a`` = material
  removed, the same sign convention as the static transmission error ``lambda sin phi``).
* **Run-out / eccentricity** (amplitude ``r`` [m], phase ``psi``) of the shaft with ``z``
  teeth: ``e = r sin(theta + psi)``, theta the shaft angle, entering as
  ``-e'' = r (omega_h / z)^2 sin(theta + psi)``.

Per mesh cycle the kernel holds the tuple of :func:`cycle_terms`; per RK4 stage it adds
:func:`runout_force` when a run-out is set.  A cycle without any fault term (every cycle of a
healthy gear) skips them altogether behind one test of the tuple's flag, so the healthy model
runs the same floating-point operations as before.
Everything here is numba code read by kernel.py, plus the numpy forms Samples uses.
"""

import math

import numba as nb
import numpy as np

from .layout import (P_CRACK_S, P_CRACK_TOOTH, P_PIT_C0, P_PIT_F, P_PIT_INV, P_PIT_TOOTH,
                     P_RUN_F, P_RUN_ON, P_RUN_PHASE)

PINION_TEETH = 8            # z1, Table 1
GEAR_TEETH = 41             # z2
TEETH = (PINION_TEETH, GEAR_TEETH)
TWO_PI = 2.0 * math.pi
HEALTHY = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0)
"""cycle_terms of a cycle without faults: (s_cyc, pinion pit force, c0, 1/(1+c0), gear pit
force, c0, 1/(1+c0), any term on)."""


@nb.njit(cache=True, inline='always')
def tooth(m, z):
    """m mod z for a float64 integer m >= 0, exact (floor(m / z) is exact below 2^47)."""
    return m - z * math.floor(m / z)


@nb.njit(cache=True, inline='always')
def cycle_terms(m, p):
    """(s_cyc, f_pin, c0_pin, inv_pin, f_gear, c0_gear, inv_gear, on) for mesh cycle m.

    s_cyc = crack severity of the cycle, f_* = the pitting force coefficient of the tooth in
    mesh (0 when it is healthy), on = 1 when the cycle has any fault term (run-out included):
    the kernel's one test per stage.  m is a float64 integer.
    """
    jp = tooth(m, PINION_TEETH)
    jg = tooth(m, GEAR_TEETH)
    sp = p[P_CRACK_S] if jp == p[P_CRACK_TOOTH] else 0.0
    sg = p[P_CRACK_S + 1] if jg == p[P_CRACK_TOOTH + 1] else 0.0
    s = 1.0 - (1.0 - sp) * (1.0 - sg) if (sp != 0.0 or sg != 0.0) else 0.0
    fp = p[P_PIT_F] if jp == p[P_PIT_TOOTH] else 0.0
    fg = p[P_PIT_F + 1] if jg == p[P_PIT_TOOTH + 1] else 0.0
    on = 1.0 if (s != 0.0 or fp != 0.0 or fg != 0.0 or p[P_RUN_ON] != 0.0) else 0.0
    return (s, fp, p[P_PIT_C0], p[P_PIT_INV], fg, p[P_PIT_C0 + 1], p[P_PIT_INV + 1], on)


@nb.njit(cache=True, inline='always')
def window(c):
    """Crack window W = ((1 - cos phi) / 2)^4 from c = cos phi."""
    u = 0.5 * (1.0 - c)
    u2 = u * u
    return u2 * u2


@nb.njit(cache=True, inline='always')
def bump_dd(c, s, c0, inv):
    """B''(phi) of the pitting bump B = ((c0 - cos phi)_+ / (1 + c0))^8, from cos and sin."""
    u = max(c0 - c, 0.0) * inv
    u2 = u * u
    u6 = u2 * u2 * u2
    return 8.0 * u6 * (7.0 * s * s * inv * inv + u * c * inv)


@nb.njit(cache=True, inline='always')
def mesh_terms(k_t, f_e, g, c, s):
    """Stiffness factor and excitation with the cycle's faults (g = cycle_terms)."""
    if g[0] != 0.0:
        k_t = k_t * (1.0 - g[0] * window(c))
    if g[1] != 0.0:
        f_e = f_e - g[1] * bump_dd(c, s, g[2], g[3])
    if g[4] != 0.0:
        f_e = f_e - g[4] * bump_dd(c, s, g[5], g[6])
    return k_t, f_e


@nb.njit(cache=True, inline='always')
def runout_force(m, phi, p):
    """Run-out excitation r (omega_h / z)^2 sin(theta + psi) of both shafts at (m, phi)."""
    if p[P_RUN_ON] == 0.0:
        return 0.0
    tp = (TWO_PI * tooth(m, PINION_TEETH) + phi) / PINION_TEETH
    tg = (TWO_PI * tooth(m, GEAR_TEETH) + phi) / GEAR_TEETH
    return (p[P_RUN_F] * math.sin(tp + p[P_RUN_PHASE])
            + p[P_RUN_F + 1] * math.sin(tg + p[P_RUN_PHASE + 1]))


# -- numpy forms (Samples) ----------------------------------------------------------------------

def stiffness_factor(m: np.ndarray, phi: np.ndarray, p: np.ndarray) -> np.ndarray:
    """1 - s_cyc W(phi) per row (exactly 1.0 where no cracked tooth meshes), p = derived.pack."""
    m = np.asarray(m, dtype=float)
    if p[P_CRACK_S] == 0.0 and p[P_CRACK_S + 1] == 0.0:
        return np.ones(m.shape)             # no crack: what the expression below gives
    sp = np.where(np.fmod(m, PINION_TEETH) == p[P_CRACK_TOOTH], p[P_CRACK_S], 0.0)
    sg = np.where(np.fmod(m, GEAR_TEETH) == p[P_CRACK_TOOTH + 1], p[P_CRACK_S + 1], 0.0)
    s = np.where((sp != 0.0) | (sg != 0.0), 1.0 - (1.0 - sp) * (1.0 - sg), 0.0)
    w = (0.5 * (1.0 - np.cos(phi))) ** 4
    return np.where(s != 0.0, 1.0 - s * w, 1.0)
