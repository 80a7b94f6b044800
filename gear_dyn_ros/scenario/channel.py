"""One scripted parameter as a pure function of time: a base with steps plus additive terms.

Why its own module: the builder makes channels and checks their envelopes, the scenario
evaluates them, and neither needs the other's code to do so.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple

import numpy as np


@dataclass(frozen=True)
class Channel:
    """One scripted parameter: piecewise-linear base (with steps) plus additive terms."""

    name: str                   # the model parameter it drives (load_torque -> f_m)
    kind: str                   # 'float' or 'int'
    knot_t: np.ndarray          # non-decreasing; equal neighbours make a step
    knot_v: np.ndarray
    sines: Tuple[Tuple[float, float, float, float, float], ...] = ()  # t, until, A, f, phase
    randoms: Tuple[Tuple[float, float, float, np.ndarray], ...] = ()  # t, until, dt, knots
    scale: float = 1.0          # scripted unit -> model unit (load_torque: N m -> f_m)
    entries: Tuple[Tuple[float, float, str], ...] = ()   # (from, until, 'line N: what')

    def base(self, t: np.ndarray) -> np.ndarray:
        """Right-continuous piecewise-linear base value at times t."""
        i = np.searchsorted(self.knot_t, t, side='right') - 1
        out = np.empty(t.shape)
        before = i < 0
        out[before] = self.knot_v[0]
        j = np.clip(i, 0, self.knot_t.size - 1)
        nxt = np.minimum(j + 1, self.knot_t.size - 1)
        t0, t1 = self.knot_t[j], self.knot_t[nxt]
        v0, v1 = self.knot_v[j], self.knot_v[nxt]
        span = t1 - t0
        linear = (span > 0) & ~before
        with np.errstate(invalid='ignore', divide='ignore'):
            frac = np.where(linear, (t - t0) / np.where(span > 0, span, 1.0), 0.0)
        val = v0 + frac * (v1 - v0)
        out[~before] = val[~before]
        return out

    def values(self, t: np.ndarray) -> np.ndarray:
        """Scripted value (model units) at times t."""
        v = self.base(t)
        for t0, t1, amp, freq, phase in self.sines:
            on = (t >= t0) & (t < t1)
            v = v + np.where(on, amp * np.sin(2.0 * math.pi * freq * (t - t0) + phase), 0.0)
        for t0, t1, dt, knots in self.randoms:
            on = (t >= t0) & (t < t1)
            x = np.clip((t - t0) / dt, 0.0, knots.size - 1.0)
            v = v + np.where(on, unit_interp(x, knots), 0.0)
        v = v * self.scale
        if self.kind == 'int':
            return np.rint(v).astype(np.int64)
        return v

    def breaks(self) -> np.ndarray:
        """Times where the value may jump (steps, starts and ends of additive terms)."""
        t = [a for a, b in zip(self.knot_t[:-1], self.knot_t[1:]) if a == b]
        t += [s[0] for s in self.sines] + [s[1] for s in self.sines]
        t += [r[0] for r in self.randoms] + [r[1] for r in self.randoms]
        return np.unique(np.array(t, dtype=float))


def unit_interp(x: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """``np.interp(x, arange(knots.size), knots)`` for ``x`` in ``[0, knots.size - 1]``, to
    the last bit, without building the ``arange``: a random term of a million knots would
    allocate 8 MB at every evaluation, and the node evaluates at every boundary.

    numpy's rule at knot ``j <= x < j + 1``: ``x`` on a knot gives the knot, else
    ``(k[j+1] - k[j]) / 1.0 * (x - j) + k[j]``; the last knot is exact too.
    """
    j = np.floor(x).astype(np.intp)
    nxt = np.minimum(j + 1, knots.size - 1)
    frac = x - j
    return np.where(frac == 0.0, knots[j], (knots[nxt] - knots[j]) * frac + knots[j])
