"""Derived quantities of eqs. (7) and (18)-(20), and the packed vector the kernel reads.

The SI -> dimensionless change of units happens here and nowhere else (inside the package):
``X = x / b_c``, ``tau = omega_n t``, forces per ``m_j b_c omega_n^2``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Dict, List, Optional

import numpy as np

# The packed parameter vector's indices are named in layout.py (P_* re-exported here).
from .errors import ParameterError
from .faults import TEETH
from .layout import (D, N_PARAMS, N_STATE, P_A, P_BACKLASH, P_BBAR, P_EPS,  # noqa: F401
                     P_CRACK_S, P_CRACK_TOOTH, P_F_M, P_KBAR, P_LAMBDA, P_ME_M1, P_ME_M2,
                     P_OMEGA_H, P_PIT_C0, P_PIT_F, P_PIT_INV, P_PIT_TOOTH, P_RUN_F, P_RUN_ON,
                     P_RUN_PHASE, P_SPLIT, P_YSIGN, P_ZETA_B, P_ZETA_M, P_ZETA_M1, P_ZETA_M2)
from .params import GearParams

# Which body (0 pinion, 1 gear) each bearing coordinate belongs to, and the sign/coefficient
# index of the mesh force it receives: X1: -a1 N1, Y1: -s a2 N1, Z1: +a3 N1, X2: +a1 N2, ...
FORCE_SIGN = (-1.0, -1.0, 1.0, 1.0, 1.0, -1.0)
FORCE_COEF = (0, 1, 2, 0, 1, 2)
FORCE_YSIGNED = (False, True, False, False, True, False)


@dataclass(frozen=True)
class Derived:
    """Everything eqs. (7), (18)-(20) derive from a parameter set."""

    m_e: float                 # equivalent mass [kg], eq. (18)
    c_m: float                 # mean mesh damping [N s/m], eq. (7)
    omega_n: float             # natural frequency sqrt(k_m/m_e) [rad/s]
    a: List[float]             # a1..a6
    kbar: List[float]          # kbar_ij
    zeta_b: List[float]        # zeta_ij
    zeta_mj: List[float]       # zeta_m1, zeta_m2
    kbar_mj: List[float]       # kbar_m1, kbar_m2 at k(t) = k_m (mean)
    zeta_m: float              # c_m / (2 m_e omega_n)
    me_mj: List[float]         # m_e/m1, m_e/m2
    backlash_bar: float        # b / b_c
    clearance_bar: List[float]  # b_ij / b_c
    ysign: float               # +1 consistent, -1 printed
    b_c: float
    k_m: float
    mesh_frequency_hz: float   # Omega_h / 2 pi at the current omega_h [Hz]
    force_unit_mesh: float     # m_e b_c omega_n^2 [N]: the unit of f_m
    mesh_period: float         # 2 pi / (omega_h omega_n) [s], one mesh cycle in SI time
    step: float                # RK4 step in tau: 2 pi / (omega_h steps_per_period)


def derive(p: GearParams) -> Derived:
    """Compute every derived quantity from SI parameters."""
    m = (p.pinion_mass, p.gear_mass)
    i1, i2, r1, rm = p.pinion_inertia, p.gear_inertia, p.pinion_base_radius, p.gear_mesh_radius
    m_e = i1 * i2 / (i1 * rm ** 2 + i2 * r1 ** 2)
    c_m = 2.0 * p.zeta * math.sqrt(p.mesh_stiffness / (1.0 / m[0] + 1.0 / m[1]))
    omega_n = math.sqrt(p.mesh_stiffness / m_e)
    an, be, g1 = p.pressure_angle, p.helix_angle, p.pinion_cone_angle
    a = [
        math.sin(an) * math.cos(g1) + math.cos(an) * math.sin(be) * math.sin(g1),
        math.sin(an) * math.sin(g1) - math.cos(an) * math.sin(be) * math.cos(g1),
        math.cos(an) * math.sin(be),
        math.cos(g1) * math.sin(an),
        math.cos(g1) * math.cos(an) * math.sin(be),
        math.cos(an) * math.cos(be),
    ]
    body = (0, 0, 0, 1, 1, 1)
    kbar = [k / (m[j] * omega_n ** 2) for k, j in zip(p.bearing_stiffness, body)]
    b_c = p.characteristic_length
    return Derived(
        m_e=m_e, c_m=c_m, omega_n=omega_n, a=a, kbar=kbar,
        zeta_b=list(p.bearing_zetas),
        zeta_mj=[c_m / (2.0 * mj * omega_n) for mj in m],
        kbar_mj=[p.mesh_stiffness / (mj * omega_n ** 2) for mj in m],
        zeta_m=c_m / (2.0 * m_e * omega_n),
        me_mj=[m_e / mj for mj in m],
        backlash_bar=p.half_backlash / b_c,
        clearance_bar=[c / b_c for c in p.bearing_half_clearance],
        ysign=1.0 if p.force_sign == 'consistent' else -1.0,
        b_c=b_c, k_m=p.mesh_stiffness,
        mesh_frequency_hz=p.omega_h * omega_n / (2.0 * math.pi),
        force_unit_mesh=m_e * b_c * omega_n ** 2,
        mesh_period=2.0 * math.pi / (p.omega_h * omega_n),
        step=2.0 * math.pi / (p.omega_h * p.steps_per_period),
    )


def pinion_torque(p: GearParams) -> float:
    """Mean pinion torque T1 = F_m r1 [N m] that the dimensionless load f_m stands for."""
    d = derive(p)
    return p.f_m * d.force_unit_mesh * p.pinion_base_radius


def f_m_from_torque(p: GearParams, torque: float) -> float:
    """Inverse of :func:`pinion_torque`: the f_m that a pinion torque T1 [N m] gives."""
    d = derive(p)
    return torque / (p.pinion_base_radius * d.force_unit_mesh)


def pack(p: GearParams, d: Optional[Derived] = None) -> np.ndarray:
    """The float64 vector the numba kernel reads (indices P_* above); ``d`` = derive(p)."""
    d = derive(p) if d is None else d
    v = np.zeros(N_PARAMS)
    v[P_ZETA_B:P_ZETA_B + 6] = d.zeta_b
    v[P_KBAR:P_KBAR + 6] = d.kbar
    v[P_BBAR:P_BBAR + 6] = d.clearance_bar
    v[P_ZETA_M1], v[P_ZETA_M2] = d.zeta_mj
    v[P_ME_M1], v[P_ME_M2] = d.me_mj
    v[P_A:P_A + 6] = d.a
    v[P_ZETA_M] = d.zeta_m
    v[P_BACKLASH] = d.backlash_bar
    v[P_EPS] = p.epsilon
    v[P_LAMBDA] = p.lambda_e
    v[P_OMEGA_H] = p.omega_h
    v[P_F_M] = p.f_m
    v[P_YSIGN] = d.ysign
    v[P_SPLIT] = 1.0 if p.split_at_clearances else 0.0
    _pack_faults(p, d, v)
    return v


def _pack_faults(p: GearParams, d: Derived, v: np.ndarray) -> None:
    """The seeded faults' coefficients (model/faults.py) for pinion (j = 0) and gear (j = 1)."""
    w2 = p.omega_h * p.omega_h
    for j, body in enumerate(('pinion', 'gear')):
        v[P_CRACK_TOOTH + j] = float(getattr(p, f'{body}_fault_tooth'))
        v[P_CRACK_S + j] = getattr(p, f'{body}_fault_severity')
        v[P_PIT_TOOTH + j] = float(getattr(p, f'{body}_pitting_tooth'))
        v[P_PIT_F + j] = w2 * getattr(p, f'{body}_pitting_amplitude') / d.b_c
        c0 = -math.cos(math.pi * getattr(p, f'{body}_pitting_width'))
        v[P_PIT_C0 + j] = c0
        v[P_PIT_INV + j] = 1.0 / (1.0 + c0)
        v[P_RUN_F + j] = (p.omega_h / TEETH[j]) ** 2 * getattr(p, f'{body}_runout') / d.b_c
        v[P_RUN_PHASE + j] = getattr(p, f'{body}_runout_phase')
    v[P_RUN_ON] = 1.0 if (p.pinion_runout != 0.0 or p.gear_runout != 0.0) else 0.0


def has_faults(p: GearParams) -> bool:
    """Whether any seeded fault is active (a severity or amplitude above zero)."""
    return any(getattr(p, f'{b}_{k}') != 0.0 for b in ('pinion', 'gear')
               for k in ('fault_severity', 'pitting_amplitude', 'runout', 'unbalance',
                         'bearing_outer_severity', 'bearing_inner_severity',
                         'bearing_element_severity', 'bearing_cage_severity'))


def lane_table(plist: List[GearParams], what: str) -> np.ndarray:
    """(L, N_PARAMS) packed vectors for the lane-batched kernel (model/lanes.py).

    The lanes integrate the healthy model only (their vector step has no per-lane mesh-cycle
    fault terms), so a parameter set with a seeded fault is refused rather than silently run
    without it."""
    faulty = [i for i, p in enumerate(plist) if has_faults(p)]
    if faulty:
        raise ParameterError(f'{what}: seeded faults (fault severity, pitting amplitude, run-out) '
                             'are not supported on the lane-batched kernel (point '
                             f'{faulty[0]}); run faulty gears on the Simulator')
    return np.ascontiguousarray(np.stack([pack(p) for p in plist]))


def _undo_dead_zone(force: float, clearance: float) -> float:
    """The displacement x with f(x) = force for the dead zone of half width ``clearance``."""
    if force > 0.0:
        return force + clearance
    if force < 0.0:
        return force - clearance
    return 0.0


def static_equilibrium(p: GearParams) -> np.ndarray:
    """Closed-form rest state (N_STATE entries, phi = 0, mesh cycle 0) at mean stiffness and no
    excitation.

    With all velocities and accelerations zero, the mesh row gives a6 f(delta) = f_m, and each
    bearing row k_ij f(X) = (mesh force coefficient) * (m_e/m_j) f(delta).
    """
    d = derive(p)
    state = np.zeros(N_STATE)
    f_delta = p.f_m / d.a[5]
    state[D] = _undo_dead_zone(f_delta, d.backlash_bar)
    for i in range(6):
        coef = FORCE_SIGN[i] * d.a[FORCE_COEF[i]] * (d.ysign if FORCE_YSIGNED[i] else 1.0)
        force = coef * d.me_mj[i // 3] * f_delta / d.kbar[i]
        state[i] = _undo_dead_zone(force, d.clearance_bar[i])
    return state


def bearing_frequencies(p: GearParams, d: Optional[Derived] = None) -> Dict[str, float]:
    """Shaft rates and bearing defect frequencies [Hz] at the current omega_h: keys
    ``<shaft>_shaft_hz`` and ``<shaft>_bearing_<ftf|bpfo|bpfi|bsf>_hz`` (bearing_geometry.py)."""
    d = derive(p) if d is None else d
    out: Dict[str, float] = {}
    for shaft, z in zip(('pinion', 'gear'), TEETH):
        f_r = d.mesh_frequency_hz / z
        out[f'{shaft}_shaft_hz'] = f_r
        for name, f in p.bearing(shaft).frequencies(f_r).items():
            out[f'{shaft}_bearing_{name}_hz'] = f
    return out


def describe(p: GearParams) -> str:
    """Human-readable table of the derived quantities, to check against the paper by hand."""
    d = derive(p)
    rows: Dict[str, str] = {
        'm_e [kg] (eq. 18)': f'{d.m_e:.6g}',
        'omega_n [rad/s]': f'{d.omega_n:.6g}',
        'omega_n / 2pi [Hz]': f'{d.omega_n / (2 * math.pi):.6g}',
        'mesh frequency at omega_h [Hz]': f'{d.mesh_frequency_hz:.6g}',
        'c_m [N s/m] (eq. 7)': f'{d.c_m:.6g}',
        'zeta_m = c_m/(2 m_e omega_n)': f'{d.zeta_m:.6g}',
    }
    for i, name in enumerate(('a1', 'a2', 'a3', 'a4', 'a5', 'a6')):
        rows[name] = f'{d.a[i]:.6g}'
    for j, body in enumerate(('pinion', 'gear')):
        rows[f'zeta_m{j + 1} ({body})'] = f'{d.zeta_mj[j]:.6g}'
        rows[f'kbar_m{j + 1} = k_m/(m{j + 1} omega_n^2)'] = f'{d.kbar_mj[j]:.6g}'
        rows[f'm_e/m{j + 1}'] = f'{d.me_mj[j]:.6g}'
    for i, ax in enumerate(('x1', 'y1', 'z1', 'x2', 'y2', 'z2')):
        rows[f'kbar_{ax}'] = f'{d.kbar[i]:.6g}'
        rows[f'zeta_{ax}'] = f'{d.zeta_b[i]:.6g}'
        rows[f'clearance_{ax} / b_c'] = f'{d.clearance_bar[i]:.6g}'
    rows['backlash b / b_c'] = f'{d.backlash_bar:.6g}'
    rows['load unit m_e b_c omega_n^2 [N]'] = f'{d.force_unit_mesh:.6g}'
    rows['pinion torque T1 = f_m F_unit r1 [N m]'] = f'{pinion_torque(p):.6g}'
    rows['force_sign'] = p.force_sign
    for key, f in bearing_frequencies(p, d).items():
        shaft, what = key.split('_', 1)
        label = 'shaft rate' if what == 'shaft_hz' else what.split('_')[1].upper()
        rows[f'{shaft} {label} at omega_h [Hz]'] = f'{f:.6g}'
    width = max(len(k) for k in rows)
    return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows.items())
