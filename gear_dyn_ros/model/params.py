"""Physical parameters of the spiral bevel gear pair, in SI units: the one specification.

Every quantity a user can set lives here, with the values of Table 1 and Section 3.1 of the
paper as defaults, and with its unit, bounds, read-only flag and description in the field's
:class:`~gear_dyn_ros.model.spec.Spec` (see spec.py for why).  The dimensionless quantities
(``omega_h``, ``f_m``, ``lambda_e``, ``epsilon``, ``zeta``) are the paper's own parameters and
keep the paper's names.

Bearing arrays are ordered ``[x1, y1, z1, x2, y2, z2]`` (pinion = 1, gear = 2).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Any, Dict, List

from . import spec as _spec
from .bearing_geometry import BearingGeometry, DEFAULT_BEARING
from .faults import GEAR_TEETH, PINION_TEETH
from .spec import param

BEARING_AXES = ('x1', 'y1', 'z1', 'x2', 'y2', 'z2')
FORCE_SIGNS = ('consistent', 'printed')
_AXES = 'x1, y1, z1, x2, y2, z2'


def _six(value: float) -> List[float]:
    return [value] * 6


# Why the pitting amplitude stops at 0.1 mm (10 b_c at the paper's b_c): the bump forces the
# mesh coordinate to follow it, at a velocity of about 0.8 (a / b_c) omega_h / width (in
# b_c omega_n).  At the narrowest width, 0.05, a 1 mm bump reached 1630 there, past the default
# divergence_limit of 1000: the node reset to rest inside the bump, where the first step
# diverged again, and stalled.  At 0.1 mm with every other fault at its range end as well the
# state stays within 170 b_c (measured), six times inside the limit.
PITTING_NOTE = ('at most 0.1 mm: the bump moves the mesh coordinate at about '
                '0.8 (a/b_c) omega_h/width b_c omega_n; 1 mm at width 0.05 passed the default '
                'divergence_limit (1000 b_c) and stalled the node; at a high omega_h keep that '
                'velocity inside divergence_limit')


_GEOMETRY = {
    'elements': (DEFAULT_BEARING.n_elements, '1', 'number of rolling elements', 3, 100),
    'element_diameter': (DEFAULT_BEARING.element_diameter, 'm', 'rolling-element diameter d',
                         1e-4, 0.5),
    'pitch_diameter': (DEFAULT_BEARING.pitch_diameter, 'm', 'pitch diameter D (> d)', 1e-3,
                       2.0),
    'contact_angle': (DEFAULT_BEARING.contact_angle, 'rad', 'contact angle alpha', 0.0, 1.5),
}
SIZE_NOTE = ('the pulse lasts size / (rolling surface speed); at most 2 mm, so that a pulse '
             'stays shorter than a fifth of the inter-impulse period of the default bearing; '
             'at least 0.05 mm, so that it spans about two RK4 steps of the pinion bearing at '
             '256 steps per mesh period (the kernel sees the force at its stages only)')
UNBALANCE_NOTE = ('at most 1e-4 kg m: the force grows with Omega^2 (1e-5 kg m on the pinion '
                  'at omega_h 1 is about 340 N); 1e-4 at omega_h 20 still deflects the pinion '
                  'by less than 400 b_c, inside the default divergence_limit')


def _bearing(what: str) -> Any:
    """A read-only geometry field of one shaft's bearing (default DEFAULT_BEARING)."""
    default, unit, text, lo, hi = _GEOMETRY[what]
    return param(default, unit, f'{text} of the shaft\'s rolling-element bearing '
                 f'(default {DEFAULT_BEARING.name})', lo=lo, hi=hi, read_only=True)


def _severity(part: str, rate: str) -> float:
    return param(0.0, 'N', f'{part} defect: peak force of its impulses (one per {rate}), on '
                 'the shaft\'s bearing coordinates along the load line; 0 = healthy', lo=0.0,
                 hi=1e4)


def _size() -> float:
    return param(0.178e-3, 'm', 'width of that defect along the race (sets the pulse '
                 'duration with the rolling speed; default 0.007 in, the smallest CWRU '
                 'defect)', lo=5e-5, hi=2e-3, note=SIZE_NOTE)


@dataclass(frozen=True)
class GearParams:
    """All model inputs in SI (angles in rad) plus the paper's dimensionless excitation."""

    # Structural (Table 1); read-only once a node runs.
    pinion_mass: float = param(1.0, 'kg', 'm1, pinion mass', lo=1e-3, hi=1e4, read_only=True)
    gear_mass: float = param(5.0, 'kg', 'm2, gear mass', lo=1e-3, hi=1e4, read_only=True)
    pinion_inertia: float = param(3000e-6, 'kg m^2', 'I1, pinion polar moment of inertia',
                                  lo=1e-9, hi=1e3, read_only=True)
    gear_inertia: float = param(11200e-6, 'kg m^2', 'I2, gear polar moment of inertia',
                                lo=1e-9, hi=1e3, read_only=True)
    pinion_base_radius: float = param(0.030, 'm', 'r1, pinion base radius', lo=1e-4, hi=10.0,
                                      read_only=True)
    gear_mesh_radius: float = param(0.130, 'm', 'r_m, distance from gear axis to the mesh '
                                    'force point', lo=1e-4, hi=10.0, read_only=True)
    pressure_angle: float = param(math.radians(21.15), 'rad', 'alpha_n, normal pressure angle',
                                  lo=0.01, hi=1.5, read_only=True)
    helix_angle: float = param(math.radians(35.0), 'rad', 'beta, spiral (helix) angle',
                               lo=0.0, hi=1.5, read_only=True)
    pinion_cone_angle: float = param(math.radians(12.75), 'rad',
                                     'gamma_1, pinion pitch cone angle', lo=0.01,
                                     hi=1.56, read_only=True)
    mesh_stiffness: float = param(1.19e9, 'N/m', 'k_m, mean mesh stiffness', lo=1e5, hi=1e13,
                                  read_only=True)
    bearing_stiffness: List[float] = param(
        _six(0.35e9), 'N/m', f'k_ij, bearing support stiffness [{_AXES}]', lo=1e3, hi=1e13,
        read_only=True, lengths=(6,))
    characteristic_length: float = param(
        10e-6, 'm', 'b_c, characteristic length of the nondimensionalisation', lo=1e-9, hi=1e-2,
        read_only=True)
    # Clearances (live).
    half_backlash: float = param(40e-6, 'm', 'b, half of the total gear backlash', lo=0.0,
                                 hi=1e-2)
    bearing_half_clearance: List[float] = param(
        _six(10e-6), 'm', f'b_1j,b_2j,b_3j, half bearing clearances [{_AXES}]', lo=0.0,
        hi=1e-2, lengths=(6,))
    # Damping (live).
    zeta: float = param(0.08, '1', 'zeta, mesh damping ratio of eq. (7)', lo=0.0, hi=10.0)
    bearing_damping_ratio: float = param(
        0.05, '1', 'zeta_ij = c_ij/(2 m_j omega_n) for all six bearings (not in the paper)',
        lo=0.0, hi=10.0)
    bearing_damping_ratios: List[float] = param(
        [], '1', f'per-axis zeta_ij [{_AXES}]; empty = use bearing_damping_ratio', lo=0.0,
        hi=10.0, lengths=(0, 6))
    # Excitation and load, dimensionless as in the paper (live).
    omega_h: float = param(1.0, '1', 'dimensionless mesh frequency Omega_h/omega_n', lo=0.01,
                           hi=20.0)
    f_m: float = param(0.1, '1', 'dimensionless static load F_m/(m_e b_c omega_n^2), '
                       'F_m = T1/r1', lo=-100.0, hi=100.0)
    lambda_e: float = param(0.3, '1', 'lambda, dimensionless static transmission error '
                            'amplitude', lo=0.0, hi=100.0)
    epsilon: float = param(0.2, '1', 'epsilon, mesh stiffness fluctuation k(t)/k_m = '
                           '1 - eps cos(phi)', lo=0.0, hi=0.99,
                           note='must be < 1, else the mesh stiffness 1 - eps cos(phi) becomes '
                                'negative')
    # Seeded faults (live; model/faults.py).  Zero severity/amplitude = healthy (the default).
    pinion_fault_tooth: int = param(0, '1', 'pinion tooth (0..7) with a crack or chipped tooth',
                                    lo=0, hi=PINION_TEETH - 1)
    pinion_fault_severity: float = param(
        0.0, '1', 'stiffness loss of that tooth in mesh: K (1 - s W(phi)), W = sin^8(phi/2)',
        lo=0.0, hi=1.0, hi_open=True)
    gear_fault_tooth: int = param(0, '1', 'gear tooth (0..40) with a crack or chipped tooth',
                                  lo=0, hi=GEAR_TEETH - 1)
    gear_fault_severity: float = param(
        0.0, '1', 'stiffness loss of that tooth in mesh: K (1 - s W(phi)), W = sin^8(phi/2)',
        lo=0.0, hi=1.0, hi_open=True)
    pinion_pitting_tooth: int = param(0, '1', 'pinion tooth (0..7) with pitting or a spall',
                                      lo=0, hi=PINION_TEETH - 1)
    pinion_pitting_amplitude: float = param(
        0.0, 'm', 'peak of its transmission-error bump (material removed)', lo=0.0, hi=1e-4,
        note=PITTING_NOTE)
    pinion_pitting_width: float = param(
        0.25, '1', 'support of the bump as a fraction of the mesh cycle, centred on the pitch '
        'point', lo=0.05, hi=1.0, note='>= 0.05 so that the bump spans several RK4 steps')
    gear_pitting_tooth: int = param(0, '1', 'gear tooth (0..40) with pitting or a spall',
                                    lo=0, hi=GEAR_TEETH - 1)
    gear_pitting_amplitude: float = param(
        0.0, 'm', 'peak of its transmission-error bump (material removed)', lo=0.0, hi=1e-4,
        note=PITTING_NOTE)
    gear_pitting_width: float = param(
        0.25, '1', 'support of the bump as a fraction of the mesh cycle, centred on the pitch '
        'point', lo=0.05, hi=1.0, note='>= 0.05 so that the bump spans several RK4 steps')
    pinion_runout: float = param(0.0, 'm', 'pinion run-out: transmission error r sin(theta_1 + '
                                 'psi) at the pinion shaft frequency', lo=0.0, hi=1e-3)
    pinion_runout_phase: float = param(0.0, 'rad', 'psi of the pinion run-out',
                                       lo=-2 * math.pi, hi=2 * math.pi)
    gear_runout: float = param(0.0, 'm', 'gear run-out: transmission error r sin(theta_2 + '
                               'psi) at the gear shaft frequency', lo=0.0, hi=1e-3)
    gear_runout_phase: float = param(0.0, 'rad', 'psi of the gear run-out',
                                     lo=-2 * math.pi, hi=2 * math.pi)
    # Rolling-element bearings (model/bearing_trains.py, docs/explanation/bearings.md): the
    # geometry of each shaft's bearing (read-only; default the SKF 6205-2RS JEM of the CWRU
    # data), localized defects (live; zero severity = healthy) and shaft unbalance (live).
    pinion_bearing_elements: int = _bearing('elements')
    pinion_bearing_element_diameter: float = _bearing('element_diameter')
    pinion_bearing_pitch_diameter: float = _bearing('pitch_diameter')
    pinion_bearing_contact_angle: float = _bearing('contact_angle')
    gear_bearing_elements: int = _bearing('elements')
    gear_bearing_element_diameter: float = _bearing('element_diameter')
    gear_bearing_pitch_diameter: float = _bearing('pitch_diameter')
    gear_bearing_contact_angle: float = _bearing('contact_angle')
    pinion_bearing_outer_severity: float = _severity('outer race', 'BPFO')
    pinion_bearing_outer_size: float = _size()
    pinion_bearing_inner_severity: float = _severity('inner race', 'BPFI')
    pinion_bearing_inner_size: float = _size()
    pinion_bearing_element_severity: float = _severity('rolling element', '2 BSF')
    pinion_bearing_element_size: float = _size()
    pinion_bearing_cage_severity: float = _severity('cage', 'FTF')
    pinion_bearing_cage_size: float = _size()
    gear_bearing_outer_severity: float = _severity('outer race', 'BPFO')
    gear_bearing_outer_size: float = _size()
    gear_bearing_inner_severity: float = _severity('inner race', 'BPFI')
    gear_bearing_inner_size: float = _size()
    gear_bearing_element_severity: float = _severity('rolling element', '2 BSF')
    gear_bearing_element_size: float = _size()
    gear_bearing_cage_severity: float = _severity('cage', 'FTF')
    gear_bearing_cage_size: float = _size()
    bearing_slip: float = param(
        0.015, '1', 'random slip of the bearing defects\' inter-impulse periods (standard '
        'deviation as a fraction of the period; seeded by the noise seed)', lo=0.0, hi=0.05)
    pinion_unbalance: float = param(
        0.0, 'kg m', 'pinion shaft unbalance m_u e: force m_u e Omega^2 rotating with the '
        'shaft angle in the x1-z1 plane', lo=0.0, hi=1e-4, note=UNBALANCE_NOTE)
    gear_unbalance: float = param(
        0.0, 'kg m', 'gear shaft unbalance m_u e: force m_u e Omega^2 rotating with the shaft '
        'angle in the y2-z2 plane', lo=0.0, hi=1e-4, note=UNBALANCE_NOTE)
    # Numerics.
    steps_per_period: int = param(256, '1', 'RK4 steps per mesh period', lo=8, hi=100000)
    force_sign: str = param('consistent', '', "'consistent' (energy-consistent y sign) or "
                            "'printed' (eq. 21 as printed)", read_only=True, choices=FORCE_SIGNS)
    split_at_clearances: bool = param(True, '', 'split RK4 steps where a clearance is crossed '
                                      '(keeps 4th order); false = plain fixed-step RK4 as in '
                                      'the paper')

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)

    def with_changes(self, **changes: Any) -> 'GearParams':
        """Return a validated copy; raises ValueError naming the offending parameter."""
        return _spec.changed(self, changes)

    @property
    def bearing_zetas(self) -> List[float]:
        if self.bearing_damping_ratios:
            return list(self.bearing_damping_ratios)
        return _six(self.bearing_damping_ratio)

    def validate(self) -> None:
        """Raise ValueError with a clear reason if the set makes the model meaningless."""
        _spec.validate_fields(self)
        for shaft in ('pinion', 'gear'):
            self.bearing(shaft)

    def bearing(self, shaft: str) -> BearingGeometry:
        """The rolling-element bearing of ``shaft`` ('pinion' or 'gear'), checked."""
        g = f'{shaft}_bearing_'
        return BearingGeometry(getattr(self, g + 'elements'),
                               getattr(self, g + 'element_diameter'),
                               getattr(self, g + 'pitch_diameter'),
                               getattr(self, g + 'contact_angle'), name=f'{shaft} bearing')


SPECS = _spec.specs(GearParams)
PARAM_NAMES = tuple(SPECS)
STRUCTURAL = tuple(n for n, s in SPECS.items() if s.read_only)
LIVE = tuple(n for n in PARAM_NAMES if n not in STRUCTURAL)
FAULTS = tuple(n for n in PARAM_NAMES
               if n.startswith(('pinion_fault', 'gear_fault', 'pinion_pitting', 'gear_pitting',
                                'pinion_runout', 'gear_runout')))
BEARING_FAULTS = tuple(n for n in PARAM_NAMES
                       if n.startswith(('pinion_bearing_', 'gear_bearing_'))
                       and n.endswith(('_severity', '_size'))) + (
    'bearing_slip', 'pinion_unbalance', 'gear_unbalance')
UNITS = {n: s.unit for n, s in SPECS.items()}
DESCRIPTIONS = {n: s.description for n, s in SPECS.items()}
