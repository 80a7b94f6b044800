"""Shaft angles and tacho pulses from the mesh phase (the NVH rig), without touching the kernel.

The mesh phase is a state with ``phi' = omega_h`` (in tau), kept in [0, 2 pi).  Unwrapped,
``phi_total = 2 pi n + phi`` is the mesh angle: the pinion has turned ``phi_total / z1`` and
the gear ``phi_total / z2`` (z1 = 8, z2 = 41, Table 1; tooth j of a shaft is in mesh while its
angle mod 2 pi lies in [2 pi j / z, 2 pi (j + 1) / z), see analysis/nvh/orders.py).

Why it is exact: between two parameter changes omega_h is constant, so phi is linear in tau
(RK4 integrates a constant derivative exactly), and the time where a shaft completes
revolution k, ``phi_total = 2 pi k z``, has a closed form.  :class:`PhaseTracker` follows the
unwrapped phase over the pieces a caller integrates at constant omega_h; the integer part is
re-read from the simulator's wrapped phase at the end of every piece, so no rounding
accumulates.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

from ..contract.events import GEAR_TACHO, PINION_TACHO, TACHO_KINDS  # noqa: F401

PINION_TEETH, GEAR_TEETH = 8, 41          # z1, z2 (Table 1)
TEETH = (PINION_TEETH, GEAR_TEETH)
SHAFT_NAMES = ('pinion', 'gear')
TWO_PI = 2.0 * math.pi


def unwrap_to(phi: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """``2 pi n + phi`` with the integer n that puts it nearest to ``predicted``."""
    phi = np.asarray(phi, dtype=np.float64)
    n = np.rint((np.asarray(predicted, dtype=np.float64) - phi) / TWO_PI)
    return TWO_PI * n + phi


@dataclass(frozen=True)
class Tacho:
    """Revolution pulses of one piece: times [s], kind codes, revolution numbers, speeds."""

    t: np.ndarray
    kind: np.ndarray            # PINION_TACHO or GEAR_TACHO
    revolution: np.ndarray      # k: the shaft has turned 2 pi k at t
    speed: np.ndarray           # shaft speed [rad/s]

    def __len__(self) -> int:
        return self.t.shape[0]


def revolutions(phi0: float, phi1: float, tau0: float, omega_h: float, omega_n: float
                ) -> Tacho:
    """Pulses of both shafts while the unwrapped phase goes linearly from phi0 (excluded) to
    phi1 (included), starting at tau0 with slope omega_h: ``tau_k = tau0 + (2 pi k z - phi0) /
    omega_h``."""
    ts, kinds, revs, speeds = [], [], [], []
    if omega_h > 0.0 and phi1 > phi0:
        for kind, z in zip(TACHO_KINDS, TEETH):
            per_rev = TWO_PI * z
            k = np.arange(math.floor(phi0 / per_rev) + 1, math.floor(phi1 / per_rev) + 1,
                          dtype=np.int64)
            if not k.size:
                continue
            tau = tau0 + (k * per_rev - phi0) / omega_h
            ts.append(tau / omega_n)
            kinds.append(np.full(k.size, kind, dtype=np.int64))
            revs.append(k)
            speeds.append(np.full(k.size, omega_h * omega_n / z))
    if not ts:
        z = np.empty(0)
        return Tacho(z, np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), z)
    t = np.concatenate(ts)
    order = np.argsort(t, kind='stable')
    return Tacho(t[order], np.concatenate(kinds)[order], np.concatenate(revs)[order],
                 np.concatenate(speeds)[order])


class PhaseTracker:
    """The unwrapped mesh phase of a running Simulator, piece by piece."""

    def __init__(self, phi: float = 0.0, tau: float = 0.0) -> None:
        self.phi_total = float(phi)     # at tau
        self.tau = float(tau)

    def at(self, tau: np.ndarray, phi: np.ndarray, omega_h: float) -> np.ndarray:
        """Unwrapped phase of samples (tau, wrapped phi) inside the current piece."""
        return unwrap_to(phi, self.phi_total + omega_h * (np.asarray(tau) - self.tau))

    def advance(self, tau1: float, phi1: float, omega_h: float, omega_n: float,
                exact: Optional[float] = None) -> Tuple[float, Tacho]:
        """End the piece at (tau1, wrapped phi1) integrated at ``omega_h``; its pulses.
        ``exact``: the unwrapped phase there from the kernel's mesh counter, if it has one
        (the unwrapping gives the same number while the piece's phase error is below pi)."""
        phi0, tau0 = self.phi_total, self.tau
        end = exact if exact is not None else float(unwrap_to(
            np.array([phi1]), np.array([phi0 + omega_h * (tau1 - tau0)]))[0])
        pulses = revolutions(phi0, end, tau0, omega_h, omega_n)
        self.phi_total, self.tau = end, float(tau1)
        return end, pulses


def shaft_angles(phi_total: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(pinion, gear) angles [rad] of an unwrapped mesh phase."""
    return phi_total / PINION_TEETH, phi_total / GEAR_TEETH


def shaft_speeds(omega_h: float, omega_n: float) -> Tuple[float, float]:
    """(pinion, gear) speeds [rad/s]: d(phi_total)/dt / z = omega_h omega_n / z."""
    return omega_h * omega_n / PINION_TEETH, omega_h * omega_n / GEAR_TEETH
