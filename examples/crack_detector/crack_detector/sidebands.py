"""Mesh-order sidebands of a housing acceleration, window by window (numpy only).

A crack on one pinion tooth stiffens and softens the mesh once per pinion revolution, which
modulates the mesh tone: lines appear at ``f_mesh +- n f_pinion`` (``f_mesh = z1 f_pinion``).
The tracker cuts the signal into windows of a whole number of pinion revolutions, so that the
mesh tone, its harmonics and the sidebands all fall on FFT bins and a Hann window keeps the
healthy leakage far below any real sideband, and reports the strongest sideband relative to
the mesh line, in dB.

Why a steadiness condition: the run starts from rest and the first window rings with the
start-up transient.  The tracker arms once a window's mesh line and shaft speed agree with the
previous window's (within ``steady_tolerance``) and judges every window from then on while the
speed stays steady; a speed change disarms it until the mesh line settles again.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional

import numpy as np


@dataclass(frozen=True)
class Window:
    """The verdict on one window of samples."""

    start_s: float          # time of its first sample
    end_s: float            # time of its last sample
    pinion_hz: float
    mesh_hz: float
    mesh_level: float       # amplitude of the mesh line [signal unit]
    sideband_db: float      # strongest of f_mesh +- n f_pinion (n = 1..orders) vs the mesh line
    steady: bool
    alarm: bool


class SidebandTracker:
    """Feed samples and shaft speeds; get one :class:`Window` per completed window."""

    def __init__(self, pinion_teeth: int = 8, revolutions: int = 32, orders: int = 3,
                 threshold_db: float = -90.0, steady_tolerance: float = 0.01) -> None:
        self.teeth = int(pinion_teeth)
        self.revolutions = int(revolutions)
        self.orders = int(orders)
        self.threshold_db = float(threshold_db)
        self.steady_tolerance = float(steady_tolerance)
        self._t = np.empty(0)
        self._x = np.empty(0)
        self._speed_t: List[float] = []
        self._speed_hz: List[float] = []
        self._previous: Optional[Window] = None
        self._armed = False
        self.samples = 0
        self.gaps = 0

    def add_speed(self, t: float, pinion_rad_s: float) -> None:
        self._speed_t.append(float(t))
        self._speed_hz.append(float(pinion_rad_s) / (2.0 * math.pi))

    def add_samples(self, t: np.ndarray, x: np.ndarray) -> List[Window]:
        """Append a block; the windows it completes (in order)."""
        if len(t) == 0:
            return []
        if len(self._t) >= 2:
            period = self._t[1] - self._t[0]
            if abs(t[0] - self._t[-1] - period) > 0.25 * period:
                self.gaps += 1
        self.samples += len(t)
        self._t = np.concatenate((self._t, t))
        self._x = np.concatenate((self._x, x.astype(np.float64)))
        out = []
        while True:
            window = self._next_window()
            if window is None:
                return out
            out.append(window)

    def _pinion_hz(self, t0: float, t1: float) -> Optional[float]:
        if not self._speed_hz:
            return None
        st = np.asarray(self._speed_t)
        inside = (st >= t0) & (st <= t1)
        values = np.asarray(self._speed_hz)[inside] if inside.any() else self._speed_hz[-1:]
        return float(np.mean(values))

    def _next_window(self) -> Optional[Window]:
        if len(self._t) < 2:
            return None
        fs = 1.0 / float(np.median(np.diff(self._t[:256])))
        f_p = self._pinion_hz(self._t[0], self._t[-1])
        if not f_p or f_p <= 0.0:
            return None
        n = int(round(self.revolutions * fs / f_p))
        if len(self._t) < n or n < 16:
            return None
        t, x = self._t[:n], self._x[:n]
        self._t, self._x = self._t[n:], self._x[n:]
        return self._judge(t, x, fs, self._pinion_hz(t[0], t[-1]) or f_p)

    def _line(self, spectrum: np.ndarray, freq: float, df: float) -> float:
        b = int(round(freq / df))
        if b < 1 or b + 1 >= len(spectrum):
            return 0.0
        return float(spectrum[b - 1:b + 2].max())

    def _judge(self, t: np.ndarray, x: np.ndarray, fs: float, f_p: float) -> Window:
        hann = np.hanning(len(x))
        spectrum = np.abs(np.fft.rfft((x - x.mean()) * hann)) * 2.0 / hann.sum()
        df = fs / len(x)
        f_mesh = self.teeth * f_p
        mesh = self._line(spectrum, f_mesh, df)
        sidebands = [self._line(spectrum, f_mesh + s * k * f_p, df)
                     for k in range(1, self.orders + 1) for s in (-1, 1)]
        level_db = (20.0 * math.log10(max(sidebands) / mesh)
                    if mesh > 0 and max(sidebands) > 0 else -math.inf)
        prev = self._previous
        tol = self.steady_tolerance
        speed_steady = prev is not None and abs(f_p - prev.pinion_hz) <= tol * f_p
        mesh_steady = prev is not None and mesh > 0 and abs(mesh - prev.mesh_level) <= tol * mesh
        self._armed = speed_steady and (self._armed or mesh_steady)
        steady = self._armed
        window = Window(start_s=float(t[0]), end_s=float(t[-1]), pinion_hz=f_p, mesh_hz=f_mesh,
                        mesh_level=mesh, sideband_db=level_db, steady=steady,
                        alarm=steady and level_db > self.threshold_db)
        self._previous = window
        return window
