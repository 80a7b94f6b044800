"""Bearing-defect impulse trains and unbalance: the kernel's bearing block, chunk by chunk.

Why the trains are laid out in the mesh phase and not in time: a defect strikes once per
kinematic period, a fixed fraction of a shaft revolution (FTF, BPFO, BPFI, 2 BSF as orders of
the shaft, model/bearing_geometry.py).  Written in the unwrapped mesh phase
``Phi = 2 pi m + phi`` (shaft angle ``theta_j = Phi / z_j``), the train follows every live
change of omega_h without a jump, and a pulse of width ``size`` on the race lasts a fixed
shaft angle: its duration ``size / v`` scales with the rolling speed ``v``, which is itself
proportional to the shaft speed.

Each defect's train is ``Phi_{k+1} = Phi_k + P (1 + slip eps_k)``, ``P = 2 pi z_j / order``,
with ``eps_k`` uniform of unit variance from a Generator of its own (seeded from the noise
seed, the shaft and the part), so ``bearing_slip`` is the standard deviation of the period
(1-2 % in the simulators of Randall, Antoni & Chobsaard 2001 and D'Elia, Cocconcelli et al.).
The spacing after impulse k uses the slip in force when k is generated, which happens in the
chunk that reaches ``Phi_k`` minus two RK4 steps; parameters change only between chunks, so a
run is the same however it is chunked.  The first impulse falls a seeded fraction of a period
after the phase at which the defect was first set.
"""

from __future__ import annotations

import math
from typing import List, Optional

import numpy as np

from .bearing_force import B_DEF, B_DIR, B_ON, B_ROWS, B_UNB
from .derived import Derived, FORCE_COEF, FORCE_SIGN, FORCE_YSIGNED
from .params import GearParams

SHAFTS = ('pinion', 'gear')
PARTS = ('outer', 'inner', 'element', 'cage')
TEETH = (8, 41)
TWO_PI = 2.0 * math.pi
BLOCK = 256                 # slip draws per refill (fixed: the stream never depends on chunks)
LOAD_ZONE_EPS = 0.5         # Stribeck load-distribution factor: a 180 degree load zone
LOAD_EXPONENT = 1.5         # ball bearing (10/9 for rollers)
MAX_WIDTH = 0.5             # a pulse lasts at most half the nominal period


def load_zone(psi: np.ndarray, eps: float = LOAD_ZONE_EPS,
              exponent: float = LOAD_EXPONENT) -> np.ndarray:
    """Stribeck load distribution q(psi)/q_max = (1 - (1 - cos psi) / (2 eps))^n, 0 outside."""
    base = 1.0 - (1.0 - np.cos(psi)) / (2.0 * eps)
    return np.where(base > 0.0, np.maximum(base, 0.0) ** exponent, 0.0)


def orders(p: GearParams, shaft: str) -> List[float]:
    """Impulse rate of each part as a multiple of the shaft speed: BPFO, BPFI, 2 BSF, FTF."""
    f = p.bearing(shaft).factors()
    return [f['bpfo'], f['bpfi'], 2.0 * f['bsf'], f['ftf']]


def rolling_radius(p: GearParams, shaft: str) -> List[float]:
    """v / Omega_shaft [m/rad]: speed of the rolling contact over each part per shaft speed.

    Outer race: the elements pass at the cage speed FTF at radius (D + d cos a)/2; inner race:
    at (1 - FTF) relative to it at (D - d cos a)/2; element: its spin BSF at radius d/2; cage:
    the cage at the pitch radius D/2.
    """
    g = p.bearing(shaft)
    f = g.factors()
    dc = g.element_diameter * math.cos(g.contact_angle)
    return [f['ftf'] * 0.5 * (g.pitch_diameter + dc),
            (1.0 - f['ftf']) * 0.5 * (g.pitch_diameter - dc),
            f['bsf'] * 0.5 * g.element_diameter,
            f['ftf'] * 0.5 * g.pitch_diameter]


def load_direction(p: GearParams, d: Derived, j: int) -> np.ndarray:
    """Unit vector on shaft j's three bearing coordinates along which the defects push it:
    opposite to the static mesh load the bearing carries (the races' reaction)."""
    c = np.array([FORCE_SIGN[i] * d.a[FORCE_COEF[i]] * (d.ysign if FORCE_YSIGNED[i] else 1.0)
                  for i in range(3 * j, 3 * j + 3)])
    load = c * (1.0 if p.f_m >= 0.0 else -1.0)
    return -load / np.linalg.norm(load)


def active(p: GearParams) -> bool:
    """Whether a bearing defect or an unbalance is set."""
    return any(getattr(p, f'{s}_bearing_{part}_severity') != 0.0 for s in SHAFTS
               for part in PARTS) or p.pinion_unbalance != 0.0 or p.gear_unbalance != 0.0


def header(p: GearParams, d: Derived) -> np.ndarray:
    """The block's fixed part (B_ON .. B_ROWS) for parameters p: row counts still zero."""
    h = np.zeros(B_ROWS - B_ON)
    h[0] = 1.0
    w2 = p.omega_h * p.omega_h
    for j, shaft in enumerate(SHAFTS):
        mass = p.pinion_mass if j == 0 else p.gear_mass
        h[B_UNB - B_ON + j] = getattr(p, f'{shaft}_unbalance') * w2 / (
            TEETH[j] ** 2 * mass * d.b_c)
        h[B_DIR - B_ON + 3 * j:B_DIR - B_ON + 3 * j + 3] = load_direction(p, d, j)
        unit = mass * d.b_c * d.omega_n ** 2
        period = [TWO_PI * TEETH[j] / o for o in orders(p, shaft)]
        for k, (part, radius) in enumerate(zip(PARTS, rolling_radius(p, shaft))):
            at = B_DEF - B_ON + 4 * (4 * j + k)
            width = TEETH[j] * getattr(p, f'{shaft}_bearing_{part}_size') / radius
            h[at + 2] = min(width, MAX_WIDTH * period[k])
            h[at + 3] = getattr(p, f'{shaft}_bearing_{part}_severity') / unit
    return h


class Train:
    """One defect's impulse train: the rows not yet passed and its seeded slip stream."""

    def __init__(self, seed: int, j: int, k: int) -> None:
        self.rng = np.random.Generator(np.random.PCG64([int(seed), j, k]))
        self.j, self.k = j, k
        self.buf = np.empty(0)
        self.starts = np.empty(0)
        self.started = False

    def _draws(self, n: int) -> np.ndarray:
        while self.buf.size < n:
            fresh = math.sqrt(3.0) * (2.0 * self.rng.random(BLOCK) - 1.0)
            self.buf = np.concatenate([self.buf, fresh])
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def extend(self, phi0: float, hi: float, period: float, slip: float) -> np.ndarray:
        """The rows that matter from phi0 on: the last start <= phi0 and every later one,
        generated one period at a time (vectorised) until a start lies beyond hi."""
        if not self.started:
            self.started = True
            u = 0.5 + 0.5 * self._draws(1)[0] / math.sqrt(3.0)     # uniform in [0, 1]
            self.starts = np.array([phi0 + u * period])
        while self.starts[-1] <= hi:
            n = int((hi - self.starts[-1]) / (period * (1.0 - 2.0 * slip))) + 1
            draws = self._draws(n)
            # left to right from the last start (add.accumulate is sequential), so that the
            # starts are the same floats however the generation is cut into chunks
            new = np.cumsum(np.concatenate([self.starts[-1:], period * (1.0 + slip * draws)]))[1:]
            cut = min(n, int(np.searchsorted(new, hi, side='right')) + 1)
            self.buf = np.concatenate([draws[cut:], self.buf])     # unused: drawn again later
            self.starts = np.concatenate([self.starts, new[:cut]])
        keep = max(0, int(np.searchsorted(self.starts, phi0, side='right')) - 1)
        self.starts = self.starts[keep:]
        return self.starts


def gains(p: GearParams, j: int, k: int, starts: np.ndarray) -> np.ndarray:
    """Load-zone factor of each impulse: 1 on the fixed outer race (defect at the load zone's
    centre) and the cage; q(theta_j) for the inner race, which turns with the shaft, and
    q(FTF theta_j) for an element, which the cage carries round."""
    if k == 0 or k == 3:
        return np.ones_like(starts)
    theta = starts / TEETH[j]
    if k == 2:
        theta = theta * p.bearing(SHAFTS[j]).factors()['ftf']
    return load_zone(np.mod(theta, TWO_PI))


class BearingTrains:
    """All eight trains of a run, and the block they make for one chunk."""

    STEPS_AHEAD = 2             # rows generated this many RK4 steps past the chunk's end

    def __init__(self, seed: int = 0) -> None:
        self.seed = int(seed)
        self.trains = [Train(self.seed, j, k) for j in range(2) for k in range(4)]

    def block(self, p: GearParams, d: Derived, head: np.ndarray, phi0: float,
              phi1: float) -> Optional[np.ndarray]:
        """The block (header ``head`` plus rows) for a chunk from phase phi0 to about phi1."""
        hi = phi1 + self.STEPS_AHEAD * TWO_PI / p.steps_per_period
        h = head.copy()
        rows = []
        offset = B_ROWS
        for i, tr in enumerate(self.trains):
            j, k = tr.j, tr.k
            at = B_DEF - B_ON + 4 * i
            if not tr.started and h[at + 3] == 0.0:
                continue
            period = TWO_PI * TEETH[j] / orders(p, SHAFTS[j])[k]
            starts = tr.extend(phi0, hi, period, p.bearing_slip)
            pairs = np.empty(2 * starts.size)
            pairs[0::2] = starts
            pairs[1::2] = gains(p, j, k, starts)
            h[at] = offset
            h[at + 1] = starts.size
            offset += pairs.size
            rows.append(pairs)
        return np.concatenate([h] + rows)
