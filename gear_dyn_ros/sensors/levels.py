"""Vibration levels per sensor and per window: what a condition-monitoring dashboard plots.

The 400 Hz live streams are low-passed for plotting and hold almost none of the vibration (the
mesh frequency is kHz); a monitoring system instead shows overall levels of its accelerometer
channels, updated once per window.  This module turns the ~/daq accelerometer samples into
six levels per sensor and window (docs/reference/vibration-levels.md has the definitions):

- ``accel_rms`` [m/s^2]: RMS of the acceleration (its window mean removed);
- ``velocity_rms`` [m/s]: RMS velocity in 10-1000 Hz, the ISO 20816-style overall level,
  integrated in the frequency domain (one FFT of the window, each bin divided by 2 pi f;
  Parseval gives the RMS);
- ``peak`` [m/s^2]: largest |acceleration - mean|;
- ``crest_factor`` [1]: peak / accel_rms;
- ``kurtosis`` [1]: m4 / m2^2 (3 for a Gaussian signal; impacts raise it);
- ``envelope_rms`` [m/s^2]: RMS of the fluctuation of the envelope (analytic-signal
  magnitude) of the ENVELOPE_BAND band, the demodulated level a bearing-fault detector watches.

Windows are aligned to the DAQ sample index (window w holds samples w N .. w N + N - 1), so a
recording's ~/daq cloud gives each level's input exactly.  The samples are collected in a
preallocated buffer (no per-chunk concatenation); the arithmetic is a handful of numpy
vector operations per window.
"""

from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np

LEVELS = ('accel_rms', 'velocity_rms', 'peak', 'crest_factor', 'kurtosis', 'envelope_rms')
VELOCITY_BAND = (10.0, 1000.0)          # [Hz] ISO 20816-1 overall velocity (10-1000 Hz)
ENVELOPE_BAND = (2000.0, 20000.0)       # [Hz], its top capped at 0.45 x the DAQ rate


def level_names(sensors: Sequence[str]) -> Tuple[str, ...]:
    """The JointState names: '<sensor>/<level>', sensor-major."""
    return tuple(f'{s}/{lv}' for s in sensors for lv in LEVELS)


def window_levels(x: np.ndarray, rate: float) -> np.ndarray:
    """(C, 6) levels of one window x (N, C) sampled at ``rate`` [Hz], in LEVELS order."""
    n = x.shape[0]
    x = x - x.mean(axis=0)
    ms = np.mean(x * x, axis=0)
    rms = np.sqrt(ms)
    peak = np.max(np.abs(x), axis=0)
    with np.errstate(invalid='ignore', divide='ignore'):
        crest = np.where(ms > 0, peak / rms, 0.0)
        kurt = np.where(ms > 0, np.mean(x ** 4, axis=0) / (ms * ms), 0.0)
    spec = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(n, 1.0 / rate)
    lo, hi = VELOCITY_BAND
    band = (f >= lo) & (f <= hi) & (f < rate / 2)
    w = 2.0 * math.pi * f[band]
    vel_ms = 2.0 * np.sum(np.abs(spec[band]) ** 2 / (w * w)[:, None], axis=0) / (n * n)
    env_rms = _envelope_rms(spec, f, n, rate)
    return np.column_stack((rms, np.sqrt(vel_ms), peak, crest, kurt, env_rms))


def _envelope_rms(spec: np.ndarray, f: np.ndarray, n: int, rate: float) -> np.ndarray:
    """RMS of |analytic signal| - its mean, of the ENVELOPE_BAND part of the window."""
    lo, hi = ENVELOPE_BAND[0], min(ENVELOPE_BAND[1], 0.45 * rate)
    if hi <= lo:
        return np.zeros(spec.shape[1])
    full = np.zeros((n, spec.shape[1]), dtype=complex)
    sel = np.flatnonzero((f >= lo) & (f <= hi) & (f < rate / 2))
    full[sel] = 2.0 * spec[sel]
    env = np.abs(np.fft.ifft(full, axis=0))
    env = env - env.mean(axis=0)
    return np.sqrt(np.mean(env * env, axis=0))


class VibrationLevels:
    """Streaming windows over DAQ blocks: ``push(index0, values)`` -> completed windows."""

    def __init__(self, rate: float, window_s: float, n_sensors: int) -> None:
        self.rate = float(rate)
        self.n = max(2, int(round(window_s * rate)))
        self._buf = np.empty((self.n, n_sensors))
        self._fill = 0
        self._next = -1         # DAQ index the buffer expects next (-1: none yet)

    def push(self, index0: int, values: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """DAQ samples index0 .. index0 + len - 1 (n, C) -> (last sample index of each window
        completed (m,), levels (m, C, 6)).  A gap (a DAQ restart) starts over at the next
        window boundary."""
        ends, out = [], []
        k = len(values)
        if k == 0:
            return np.empty(0, dtype=np.int64), np.empty((0,) + self._buf.shape[1:] + (6,))
        if index0 != self._next:
            self._fill = 0
            skip = (-index0) % self.n       # to the next boundary w N
            values = values[skip:]
            index0 += skip
        self._next = index0 + len(values)
        pos = 0
        while pos < len(values):
            take = min(self.n - self._fill, len(values) - pos)
            self._buf[self._fill:self._fill + take] = values[pos:pos + take]
            self._fill += take
            pos += take
            if self._fill == self.n:
                ends.append(index0 + pos - 1)
                out.append(window_levels(self._buf, self.rate))
                self._fill = 0
        if not out:
            return np.empty(0, dtype=np.int64), np.empty((0,) + self._buf.shape[1:] + (6,))
        return np.asarray(ends, dtype=np.int64), np.stack(out)
