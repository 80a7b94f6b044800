"""The housing transfer path: bearing reaction forces -> housing velocity at each sensor.

Why: the model's bearing coordinates are the gear bodies on their supports; an accelerometer
sits on the housing, behind the support, and sees the force the support transmits filtered by
the housing's structural modes.  Those resonances (kHz) are what a bearing impact rings and
what envelope analysis demodulates (docs/explanation/housing.md has the model and defaults).

Per sensor (bearing axis j of pinion x, y, z, gear x, y, z):

- the reaction force on the housing ``F_j = k_j f(x_j) + c_j x_j'`` [N], the support stiffness
  times the model's own dead zone (``model.kernel.dead_zone``) plus the support damping
  ``c_j = 2 zeta_j m_body omega_n``, from the states on the fine grid;
- a sum of second-order modes, each with natural frequency f_m, damping ratio zeta_m and gain
  g_m [(m/s^2)/N] (the reciprocal modal mass: the accelerance's mass line): housing velocity
  ``V(s) = sum_m g_m s / (s^2 + 2 zeta_m w_m s + w_m^2) F(s)``, accelerance ``s V(s)``;
- discretised exactly for a force linear between fine samples (first-order hold, the
  triangle-hold equivalent): per mode ``x[n+1] = Phi x[n] + G0 F[n] + G1 (F[n+1] - F[n])``,
  with Phi = e^{A T} and G0, G1 from one matrix exponential of the augmented system.  Why this
  hold: the fine grid samples a smooth dense output, which a straight line follows to second
  order, and the first-order hold adds no half-sample delay (zero-order hold) and no aliasing
  of the impulse response's spectrum (impulse invariance), so the path stays aligned with the
  other channels and its response matches the continuous one to (w T)^2 / 12 or better.

The output is the housing *velocity*: the DAQ's accelerometer channels take velocities
(``integrated_input``) and form the box-car average of the acceleration from them, so the
housing accelerations get the same anti-alias treatment the body accelerations had.
The recursion is numba (cache=True), allocation-free, and carries its state across chunks.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

import numba
import numpy as np

from ..model.kernel import dead_zone

# Defaults (docs/explanation/housing.md says why these): three housing modes in the kHz range.
DEFAULT_FREQUENCIES_HZ = (2800.0, 9600.0, 16500.0)
DEFAULT_DAMPING = (0.03, 0.02, 0.02)
DEFAULT_GAINS = (0.05, 0.1, 0.08)        # (m/s^2)/N: modal masses 20, 10 and 12.5 kg


@dataclass(frozen=True)
class HousingModes:
    """The modal set every sensor sees (frequencies [Hz], damping ratios, gains [(m/s^2)/N])."""

    frequencies_hz: Tuple[float, ...] = DEFAULT_FREQUENCIES_HZ
    damping: Tuple[float, ...] = DEFAULT_DAMPING
    gains: Tuple[float, ...] = DEFAULT_GAINS

    def validate(self, fine_rate: float) -> None:
        n = len(self.frequencies_hz)
        if n == 0 or len(self.damping) != n or len(self.gains) != n:
            raise ValueError(f'housing modes: frequencies, damping and gains need the same '
                             f'non-zero length, got {n}, {len(self.damping)}, {len(self.gains)}')
        for f in self.frequencies_hz:
            if not (math.isfinite(f) and 0.0 < f < 0.5 * fine_rate):
                raise ValueError(f'housing mode frequency {f!r} Hz must lie in (0, '
                                 f'{0.5 * fine_rate:g}) Hz (half the fine grid rate)')
        for z in self.damping:
            if not (math.isfinite(z) and 0.0 < z < 1.0):
                raise ValueError(f'housing mode damping {z!r} must lie in (0, 1)')
        for g in self.gains:
            if not math.isfinite(g):
                raise ValueError(f'housing mode gain {g!r} must be finite')

    def accelerance(self, f_hz: np.ndarray) -> np.ndarray:
        """The continuous FRF housing acceleration / reaction force [(m/s^2)/N] at f_hz."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        out = np.zeros(s.shape, dtype=complex)
        for f, z, g in zip(self.frequencies_hz, self.damping, self.gains):
            w = 2.0 * math.pi * f
            out += g * s * s / (s * s + 2.0 * z * w * s + w * w)
        return out


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (numpy only: the
    package has no scipy at run time; norms here are below ~1, 24 terms reach round-off)."""
    norm = float(np.max(np.sum(np.abs(m), axis=1)))
    k = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    a = m / (2.0 ** k)
    term = np.eye(m.shape[0])
    out = term.copy()
    for i in range(1, 25):
        term = term @ a / i
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def mode_coefficients(modes: HousingModes, fine_rate: float) -> np.ndarray:
    """(n_modes, 8) rows [Phi00, Phi01, Phi10, Phi11, G0_0, G0_1, G1_0, G1_1] of the exact
    first-order-hold recursion of q'' + 2 zeta w q' + w^2 q = F, state (q, q')."""
    dt = 1.0 / fine_rate
    rows = []
    for f, z in zip(modes.frequencies_hz, modes.damping):
        w = 2.0 * math.pi * f
        aug = np.zeros((4, 4))
        aug[0, 1] = 1.0
        aug[1, 0], aug[1, 1] = -w * w, -2.0 * z * w
        aug[1, 2] = 1.0         # B: the force drives q''
        aug[2, 3] = 1.0         # the force's slope, held constant over the step
        e = _expm(aug * dt)
        # x(T) = Phi x0 + e[:2, 2] F0 + e[:2, 3] (F1 - F0) / T
        rows.append([e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2],
                     e[0, 3] / dt, e[1, 3] / dt])
    return np.array(rows, dtype=np.float64)


@numba.njit(cache=True)
def _housing(disp, vel, k, c, b, coef, gains, omega2, state, last, started, out):
    """Reaction forces and the modal recursion over one chunk (see the module docstring).

    ``state`` (6, M, 2) holds each mode's (q, q') and ``last`` (6) the previous force, across
    calls; ``started`` (1) is 0 before the first sample, which settles every mode at its
    static deflection q = F / w^2 (the static load would otherwise ring at start).
    """
    n = disp.shape[0]
    n_modes = coef.shape[0]
    for r in range(n):
        for j in range(6):
            f1 = k[j] * dead_zone(disp[r, j], b[j]) + c[j] * vel[r, j]
            acc = 0.0
            if started[0] == 0.0:
                for m in range(n_modes):
                    state[j, m, 0] = f1 / omega2[m]
                    state[j, m, 1] = 0.0
            else:
                f0 = last[j]
                df = f1 - f0
                for m in range(n_modes):
                    q0, v0 = state[j, m, 0], state[j, m, 1]
                    q1 = coef[m, 0] * q0 + coef[m, 1] * v0 + coef[m, 4] * f0 + coef[m, 6] * df
                    v1 = coef[m, 2] * q0 + coef[m, 3] * v0 + coef[m, 5] * f0 + coef[m, 7] * df
                    state[j, m, 0] = q1
                    state[j, m, 1] = v1
                    acc += gains[m] * v1
            last[j] = f1
            out[r, j] = acc
        started[0] = 1.0


class HousingPath:
    """Streaming transfer path: ``push(disp, vel, ...)`` -> (n, 6) housing velocities [m/s]."""

    def __init__(self, modes: HousingModes, fine_rate: float) -> None:
        modes.validate(fine_rate)
        self.modes = modes
        self.fine_rate = float(fine_rate)
        self._coef = mode_coefficients(modes, fine_rate)
        self._gains = np.array(modes.gains, dtype=np.float64)
        self._omega2 = np.array([(2.0 * math.pi * f) ** 2 for f in modes.frequencies_hz])
        self._state = np.zeros((6, len(modes.gains), 2))
        self._last = np.zeros(6)
        self._started = np.zeros(1)

    def push(self, disp: np.ndarray, vel: np.ndarray, stiffness: Sequence[float],
             damping: Sequence[float], clearance: Sequence[float]) -> np.ndarray:
        """Fine samples of the six bearing displacements and velocities (SI, (n, 6)), and the
        supports' stiffness [N/m], damping [N s/m] and half clearance [m] per axis."""
        disp = np.ascontiguousarray(disp, dtype=np.float64)
        vel = np.ascontiguousarray(vel, dtype=np.float64)
        out = np.empty(disp.shape)
        _housing(disp, vel, np.asarray(stiffness, dtype=np.float64),
                 np.asarray(damping, dtype=np.float64), np.asarray(clearance, dtype=np.float64),
                 self._coef, self._gains, self._omega2, self._state, self._last, self._started,
                 out)
        return out


def support_coefficients(params, derived) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stiffness [N/m], damping c_ij = 2 zeta_ij m_j omega_n [N s/m], half clearance [m])
    of the six supports from a GearParams and its Derived."""
    mass = (params.pinion_mass,) * 3 + (params.gear_mass,) * 3
    c = [2.0 * z * m * derived.omega_n for z, m in zip(params.bearing_zetas, mass)]
    return (np.asarray(params.bearing_stiffness, dtype=np.float64), np.asarray(c, float),
            np.asarray(params.bearing_half_clearance, dtype=np.float64))
