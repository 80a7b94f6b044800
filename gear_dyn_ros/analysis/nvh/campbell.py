"""Run-up / coast-down waterfalls: short-time spectra of a signal against a speed variable.

Each segment (Hann window, coherent-gain corrected, so a steady sinusoid reads its amplitude)
is tagged with the mean speed over it; ``speed`` is anything monotone in time that the orders
scale with: omega_h (the paper's dimensionless mesh frequency) or a shaft speed.  An order line
is ``f = slope * speed`` [Hz]; for the mesh orders against omega_h the slope of harmonic k is
``k * omega_n / (2 pi)``.  The PNG (Campbell diagram) draws the amplitude in dB with the order
lines on top.  Pure numpy, matplotlib (Agg) only in :func:`campbell_png`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np


@dataclass(frozen=True)
class Waterfall:
    """Amplitude spectra (rows) of consecutive segments of a run-up."""

    speed: np.ndarray           # (segments,) mean speed over each segment
    time: np.ndarray            # (segments,) centre time of each segment [s]
    freq: np.ndarray            # (bins,) [Hz]
    amplitude: np.ndarray       # (segments, bins) peak amplitude, signal units

    def along(self, slope: float, half_width: int = 1) -> np.ndarray:
        """Amplitude along the order line f = slope * speed (max over +-half_width bins)."""
        df = self.freq[1] - self.freq[0]
        out = np.zeros(self.speed.size)
        for i, s in enumerate(self.speed):
            k = int(round(slope * s / df))
            lo, hi = max(k - half_width, 0), min(k + half_width + 1, self.freq.size)
            out[i] = self.amplitude[i, lo:hi].max() if lo < hi else 0.0
        return out

    def peak_speed(self, slope: float, half_width: int = 1) -> float:
        """Speed at which the response along an order line is largest."""
        return float(self.speed[int(np.argmax(self.along(slope, half_width)))])


def waterfall(x: np.ndarray, fs: float, speed: np.ndarray, segment: int,
              overlap: float = 0.5, t0: float = 0.0) -> Waterfall:
    """Short-time amplitude spectra of ``x`` (sampled at ``fs`` [Hz]) with ``speed`` per sample."""
    x = np.asarray(x, dtype=float)
    speed = np.asarray(speed, dtype=float)
    if x.ndim != 1 or speed.shape != x.shape:
        raise ValueError('x and speed must be 1-D of the same length')
    if not (fs > 0 and math.isfinite(fs)):
        raise ValueError(f'fs must be > 0, got {fs}')
    if not 8 <= segment <= x.size:
        raise ValueError(f'segment must be in 8..{x.size} samples, got {segment}')
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f'overlap must be in [0, 1), got {overlap}')
    hop = max(1, int(round(segment * (1.0 - overlap))))
    starts = np.arange(0, x.size - segment + 1, hop)
    w = 0.5 - 0.5 * np.cos(2.0 * math.pi * np.arange(segment) / segment)
    frames = x[starts[:, None] + np.arange(segment)[None, :]]
    frames = frames - frames.mean(axis=1, keepdims=True)
    amp = 2.0 * np.abs(np.fft.rfft(frames * w[None, :], axis=1)) / np.sum(w)
    amp[:, 0] *= 0.5
    seg_speed = np.array([speed[s:s + segment].mean() for s in starts])
    return Waterfall(speed=seg_speed, time=t0 + (starts + 0.5 * segment) / fs,
                     freq=np.fft.rfftfreq(segment, 1.0 / fs), amplitude=amp)


def campbell_png(path: str, wf: Waterfall, order_lines: Sequence[Tuple[str, float]],
                 speed_label: str = r'$\omega_h$ [-]', signal_label: str = 'amplitude',
                 title: Optional[str] = None, floor_db: float = 80.0) -> str:
    """Write a Campbell diagram (frequency vs speed, colour = amplitude in dB) to ``path``.

    ``order_lines`` are ``(label, slope)`` pairs drawn as ``f = slope * speed``.
    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 5.0), dpi=120)
    ax = fig.add_subplot(1, 1, 1)
    ref = float(wf.amplitude.max()) or 1.0
    db = 20.0 * np.log10(np.maximum(wf.amplitude / ref, 10.0 ** (-floor_db / 20.0)))
    order = np.argsort(wf.speed, kind='stable')
    mesh = ax.pcolormesh(wf.speed[order], wf.freq, db[order].T, shading='nearest',
                         cmap='viridis', vmin=-floor_db, vmax=0.0)
    fig.colorbar(mesh, ax=ax, label=f'{signal_label} [dB re {ref:.3g}]')
    s = np.array([wf.speed.min(), wf.speed.max()])
    for label, slope in order_lines:
        ax.plot(s, slope * s, '--', color='white', linewidth=0.8)
        f_top = min(slope * s[1], 0.97 * wf.freq[-1])       # where the line leaves the plot
        if slope > 0 and f_top / slope >= s[0]:
            ax.annotate(label, (f_top / slope, f_top), color='white', fontsize=8, ha='right',
                        va='bottom')
    ax.set_ylim(0.0, wf.freq[-1])
    ax.set_xlabel(speed_label)
    ax.set_ylabel('frequency [Hz]')
    ax.set_title(title or 'Campbell diagram')
    fig.tight_layout()
    fig.savefig(path)
    return path
