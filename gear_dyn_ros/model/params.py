"""Physical parameters of the spiral bevel gear pair, in SI units.

Every quantity a user can set lives here, with the values of Table 1 and Section 3.1 of the
paper as defaults.  The dimensionless quantities (``omega_h``, ``f_m``, ``lambda_e``,
``epsilon``, ``zeta``) are the paper's own parameters and keep the paper's names.

Bearing arrays are ordered ``[x1, y1, z1, x2, y2, z2]`` (pinion = 1, gear = 2).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
import math
from typing import Any, Dict, List

BEARING_AXES = ('x1', 'y1', 'z1', 'x2', 'y2', 'z2')
FORCE_SIGNS = ('consistent', 'printed')


def _six(value: float) -> List[float]:
    return [value] * 6


@dataclass(frozen=True)
class GearParams:
    """All model inputs in SI (angles in rad) plus the paper's dimensionless excitation."""

    # Structural (Table 1); read-only once a node runs.
    pinion_mass: float = 1.0                   # m1 [kg]
    gear_mass: float = 5.0                     # m2 [kg]
    pinion_inertia: float = 3000e-6            # I1 [kg m^2] (3000 kg mm^2)
    gear_inertia: float = 11200e-6             # I2 [kg m^2] (11 200 kg mm^2)
    pinion_base_radius: float = 0.030          # r1 [m]
    gear_mesh_radius: float = 0.130            # r_m [m]
    pressure_angle: float = math.radians(21.15)     # alpha_n [rad]
    helix_angle: float = math.radians(35.0)         # beta [rad]
    pinion_cone_angle: float = math.radians(12.75)  # gamma_1 [rad]
    mesh_stiffness: float = 1.19e9             # k_m [N/m] (1.19e6 N/mm)
    bearing_stiffness: List[float] = field(default_factory=lambda: _six(0.35e9))  # k_ij [N/m]
    characteristic_length: float = 10e-6       # b_c [m]
    # Clearances (live).
    half_backlash: float = 40e-6               # b [m]
    bearing_half_clearance: List[float] = field(default_factory=lambda: _six(10e-6))  # [m]
    # Damping (live).
    zeta: float = 0.08                         # mesh damping ratio, eq. (7)
    bearing_damping_ratio: float = 0.05        # zeta_ij for all six bearings (not in paper)
    bearing_damping_ratios: List[float] = field(default_factory=list)  # per-axis override
    # Excitation and load, dimensionless as in the paper (live).
    omega_h: float = 1.0                       # mesh frequency / omega_n
    f_m: float = 0.1                           # static load F_m / (m_e b_c omega_n^2)
    lambda_e: float = 0.3                      # static transmission error amplitude
    epsilon: float = 0.2                       # mesh stiffness fluctuation coefficient
    # Numerics.
    steps_per_period: int = 256                # RK4 steps per mesh period
    force_sign: str = 'consistent'             # 'consistent' (default) or 'printed', see equations
    split_at_clearances: bool = True           # split RK4 steps at dead-zone kinks (4th order)

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)

    def with_changes(self, **changes: Any) -> 'GearParams':
        """Return a validated copy; raises ValueError naming the offending parameter."""
        unknown = set(changes) - set(PARAM_NAMES)
        if unknown:
            raise ValueError(f'unknown parameter(s): {sorted(unknown)}')
        new = replace(self, **changes)
        new.validate()
        return new

    @property
    def bearing_zetas(self) -> List[float]:
        if self.bearing_damping_ratios:
            return list(self.bearing_damping_ratios)
        return _six(self.bearing_damping_ratio)

    def validate(self) -> None:
        """Raise ValueError with a clear reason if the set makes the model meaningless."""
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, list) else [value]
            if f.name == 'force_sign':
                continue
            if f.name == 'split_at_clearances':
                if not isinstance(value, bool):
                    raise ValueError('split_at_clearances: expected a bool')
                continue
            for v in values:
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ValueError(f'{f.name}: expected a number, got {type(v).__name__}')
                if not math.isfinite(v):
                    raise ValueError(f'{f.name}: must be finite, got {v}')
        for name, (lo, hi, lo_open) in BOUNDS.items():
            value = getattr(self, name)
            for v in (value if isinstance(value, list) else [value]):
                if v < lo or v > hi or (lo_open and v == lo):
                    bracket = '(' if lo_open else '['
                    raise ValueError(f'{name}: {v} outside {bracket}{lo}, {hi}]')
        for name in ('bearing_stiffness', 'bearing_half_clearance'):
            if len(getattr(self, name)) != 6:
                raise ValueError(f'{name}: needs 6 values {BEARING_AXES}')
        if len(self.bearing_damping_ratios) not in (0, 6):
            raise ValueError('bearing_damping_ratios: needs 0 (use bearing_damping_ratio) '
                             'or 6 values')
        for v in self.bearing_damping_ratios:
            if not 0.0 <= v <= 10.0:
                raise ValueError(f'bearing_damping_ratios: {v} outside [0, 10]')
        if not isinstance(self.steps_per_period, int) or isinstance(self.steps_per_period, bool):
            raise ValueError('steps_per_period: expected an integer')
        if self.force_sign not in FORCE_SIGNS:
            raise ValueError(f'force_sign: {self.force_sign!r} not one of {FORCE_SIGNS}')
        if self.epsilon >= 1.0:
            raise ValueError('epsilon: must be < 1, else the mesh stiffness 1 - eps cos(phi) '
                             'becomes negative')


# (lower, upper, lower bound excluded).  Physics bounds, generous enough for any study.
BOUNDS = {
    'pinion_mass': (0.0, 1e4, True),
    'gear_mass': (0.0, 1e4, True),
    'pinion_inertia': (0.0, 1e3, True),
    'gear_inertia': (0.0, 1e3, True),
    'pinion_base_radius': (0.0, 10.0, True),
    'gear_mesh_radius': (0.0, 10.0, True),
    'pressure_angle': (0.0, math.pi / 2, True),
    'helix_angle': (0.0, math.pi / 2, False),
    'pinion_cone_angle': (0.0, math.pi / 2, True),
    'mesh_stiffness': (0.0, 1e13, True),
    'bearing_stiffness': (0.0, 1e13, True),
    'characteristic_length': (0.0, 1e-2, True),
    'half_backlash': (0.0, 1e-2, False),
    'bearing_half_clearance': (0.0, 1e-2, False),
    'zeta': (0.0, 10.0, False),
    'bearing_damping_ratio': (0.0, 10.0, False),
    'omega_h': (0.0, 20.0, True),
    'f_m': (-100.0, 100.0, False),
    'lambda_e': (0.0, 100.0, False),
    'epsilon': (0.0, 1.0, False),
    'steps_per_period': (8, 100000, False),
}

PARAM_NAMES = tuple(f.name for f in fields(GearParams))
STRUCTURAL = ('pinion_mass', 'gear_mass', 'pinion_inertia', 'gear_inertia',
              'pinion_base_radius', 'gear_mesh_radius', 'pressure_angle', 'helix_angle',
              'pinion_cone_angle', 'mesh_stiffness', 'bearing_stiffness',
              'characteristic_length', 'force_sign')
LIVE = tuple(n for n in PARAM_NAMES if n not in STRUCTURAL)

UNITS = {
    'pinion_mass': 'kg', 'gear_mass': 'kg', 'pinion_inertia': 'kg m^2',
    'gear_inertia': 'kg m^2', 'pinion_base_radius': 'm', 'gear_mesh_radius': 'm',
    'pressure_angle': 'rad', 'helix_angle': 'rad', 'pinion_cone_angle': 'rad',
    'mesh_stiffness': 'N/m', 'bearing_stiffness': 'N/m', 'characteristic_length': 'm',
    'half_backlash': 'm', 'bearing_half_clearance': 'm', 'zeta': '1',
    'bearing_damping_ratio': '1', 'bearing_damping_ratios': '1', 'omega_h': '1',
    'f_m': '1', 'lambda_e': '1', 'epsilon': '1', 'steps_per_period': '1', 'force_sign': '',
    'split_at_clearances': '',
}

DESCRIPTIONS = {
    'pinion_mass': 'm1, pinion mass',
    'gear_mass': 'm2, gear mass',
    'pinion_inertia': 'I1, pinion polar moment of inertia',
    'gear_inertia': 'I2, gear polar moment of inertia',
    'pinion_base_radius': 'r1, pinion base radius',
    'gear_mesh_radius': 'r_m, distance from gear axis to the mesh force point',
    'pressure_angle': 'alpha_n, normal pressure angle',
    'helix_angle': 'beta, spiral (helix) angle',
    'pinion_cone_angle': 'gamma_1, pinion pitch cone angle',
    'mesh_stiffness': 'k_m, mean mesh stiffness',
    'bearing_stiffness': 'k_ij, bearing support stiffness [x1,y1,z1,x2,y2,z2]',
    'characteristic_length': 'b_c, characteristic length of the nondimensionalisation',
    'half_backlash': 'b, half of the total gear backlash',
    'bearing_half_clearance': 'b_1j,b_2j,b_3j, half bearing clearances [x1,y1,z1,x2,y2,z2]',
    'zeta': 'zeta, mesh damping ratio of eq. (7)',
    'bearing_damping_ratio': 'zeta_ij = c_ij/(2 m_j omega_n) for all six bearings',
    'bearing_damping_ratios': 'per-axis zeta_ij [x1,y1,z1,x2,y2,z2]; empty = use the scalar',
    'omega_h': 'dimensionless mesh frequency Omega_h/omega_n',
    'f_m': 'dimensionless static load F_m/(m_e b_c omega_n^2), F_m = T1/r1',
    'lambda_e': 'lambda, dimensionless static transmission error amplitude',
    'epsilon': 'epsilon, mesh stiffness fluctuation k(t)/k_m = 1 - eps cos(phi)',
    'steps_per_period': 'RK4 steps per mesh period',
    'split_at_clearances': 'split RK4 steps where a clearance is crossed (keeps 4th order); '
                           'false = plain fixed-step RK4 as in the paper',
    'force_sign': "'consistent' (energy-consistent y sign) or 'printed' (eq. 21 as printed)",
}
