"""Rolling-element bearing geometry and its kinematic (defect) frequencies.

Why a module of its own: the node's ground truth and ``/diagnostics``, ``describe``, the
bearing-defect forces of the model and the envelope analysis all need the same four
frequencies, and each must get them from one formula.

The textbook kinematics (stationary outer ring, rotating inner ring, rolling without slip;
e.g. Randall & Antoni, "Rolling element bearing diagnostics — a tutorial", MSSP 25 (2011),
eq. 1-4), with n rolling elements of diameter d on pitch diameter D at contact angle alpha,
as multiples of the shaft rotation frequency f_r:

- FTF  (cage)          = 1/2 (1 - d/D cos alpha)
- BPFO (outer race)    = n/2 (1 - d/D cos alpha)
- BPFI (inner race)    = n/2 (1 + d/D cos alpha)
- BSF  (element spin)  = D/(2 d) (1 - (d/D cos alpha)^2)

A rolling-element defect strikes both races once per spin revolution, so its impulse train
runs at 2 BSF; catalogues (and the CWRU tables) list that figure as the "rolling element"
frequency.

The default is the drive-end bearing of the Case Western Reserve University bearing data,
SKF 6205-2RS JEM deep-groove ball bearing: 9 balls of 0.3126 in (7.940 mm) on a 1.537 in
(39.040 mm) pitch diameter, contact angle 0 (CWRU Bearing Data Center, "Bearing
specifications"; its listed factors are BPFI 5.4152, BPFO 3.5848, FTF 0.39828 and rolling
element 4.7135, which these formulas reproduce to the table's rounding).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Dict

from .errors import ParameterError

INCH = 0.0254   # m


@dataclass(frozen=True)
class BearingGeometry:
    """Geometry of one rolling-element bearing, SI units (m, rad)."""

    n_elements: int = 9
    element_diameter: float = 0.3126 * INCH
    pitch_diameter: float = 1.537 * INCH
    contact_angle: float = 0.0
    name: str = 'SKF 6205-2RS JEM'

    def __post_init__(self) -> None:
        if int(self.n_elements) != self.n_elements or self.n_elements < 3:
            raise ParameterError(f'bearing {self.name}: n_elements must be an integer >= 3, '
                                 f'got {self.n_elements!r}')
        if not (0.0 < self.element_diameter < self.pitch_diameter):
            raise ParameterError(f'bearing {self.name}: needs 0 < element_diameter < '
                                 f'pitch_diameter, got {self.element_diameter!r} and '
                                 f'{self.pitch_diameter!r}')
        if not (0.0 <= self.contact_angle < 0.5 * math.pi):
            raise ParameterError(f'bearing {self.name}: contact_angle must lie in [0, pi/2) '
                                 f'rad, got {self.contact_angle!r}')

    @property
    def ratio(self) -> float:
        """d/D cos(alpha): the one number the kinematics depend on besides n."""
        return self.element_diameter / self.pitch_diameter * math.cos(self.contact_angle)

    def factors(self) -> Dict[str, float]:
        """FTF, BPFO, BPFI and BSF as multiples of the shaft rotation frequency."""
        r, n = self.ratio, self.n_elements
        return {
            'ftf': 0.5 * (1.0 - r),
            'bpfo': 0.5 * n * (1.0 - r),
            'bpfi': 0.5 * n * (1.0 + r),
            'bsf': self.pitch_diameter / (2.0 * self.element_diameter) * (1.0 - r * r),
        }

    def frequencies(self, shaft_hz: float) -> Dict[str, float]:
        """FTF, BPFO, BPFI and BSF in Hz at a shaft rotation frequency ``shaft_hz`` [Hz]."""
        return {k: v * shaft_hz for k, v in self.factors().items()}


DEFAULT_BEARING = BearingGeometry()
