"""Running amplitude spectrum of a few channels (Welch: periodic Hann, 50 % overlap).

Why its own module: the node's ``~/spectrum`` stream (what the Foxglove dashboard draws) needs
an estimator that takes samples chunk by chunk and is read a few times per second, with the
bin count fixed by ``n_fft`` whatever the sample rate, so dashboards can index it.  The
amplitude is single-sided and calibrated for sinusoids: a tone of amplitude A centred on a bin
reads A (RMS average of the blocks completed since the last read).  Pure numpy.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np


def hann_periodic(n: int) -> np.ndarray:
    """The DFT-even Hann window (scipy.signal.get_window('hann', n))."""
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)


class LiveSpectrum:
    """Feed ``(n, channels)`` sample arrays with :meth:`add`; :meth:`take` the average."""

    def __init__(self, n_fft: int = 4096, channels: int = 6) -> None:
        if n_fft < 8 or n_fft % 2:
            raise ValueError(f'n_fft must be even and >= 8, got {n_fft}')
        self.n_fft = n_fft
        self.channels = channels
        self.hop = n_fft // 2
        self._window = hann_periodic(n_fft)[:, None]
        # single-sided amplitude: 2 |X_k| / sum(w), DC and Nyquist without the factor 2
        scale = np.full(n_fft // 2 + 1, 2.0 / self._window.sum())
        scale[0] = scale[-1] = 1.0 / self._window.sum()
        self._scale2 = (scale ** 2)[:, None]
        self._buf = np.zeros((n_fft, channels))
        self.sample_rate = 0.0
        self.reset(1.0)

    @property
    def n_bins(self) -> int:
        return self.n_fft // 2 + 1

    def reset(self, sample_rate: float) -> None:
        """Forget everything (a new sample rate changes the frequency axis)."""
        self.sample_rate = float(sample_rate)
        self._fill = 0
        self._power = np.zeros((self.n_bins, self.channels))
        self._blocks = 0

    def frequencies(self) -> np.ndarray:
        return np.arange(self.n_bins) * (self.sample_rate / self.n_fft)

    def add(self, values: np.ndarray) -> None:
        """Append samples (rows = time); every completed block is transformed at once."""
        values = np.asarray(values, dtype=float)
        if values.ndim != 2 or values.shape[1] != self.channels:
            raise ValueError(f'expected (n, {self.channels}) samples, got {values.shape}')
        i = 0
        n = len(values)
        while i < n:
            take = min(self.n_fft - self._fill, n - i)
            self._buf[self._fill:self._fill + take] = values[i:i + take]
            self._fill += take
            i += take
            if self._fill == self.n_fft:
                spec = np.fft.rfft(self._buf * self._window, axis=0)
                self._power += (spec.real ** 2 + spec.imag ** 2) * self._scale2
                self._blocks += 1
                self._buf[:self.hop] = self._buf[self.hop:]
                self._fill = self.hop

    @property
    def blocks(self) -> int:
        """Blocks averaged since the last :meth:`take`."""
        return self._blocks

    def take(self) -> Optional[Tuple[np.ndarray, np.ndarray, int]]:
        """(frequencies [Hz], amplitude (n_bins, channels), blocks) and start a new average;
        None when no block completed since the last call."""
        if not self._blocks:
            return None
        amp = np.sqrt(self._power / self._blocks)
        out = (self.frequencies(), amp, self._blocks)
        self._power = np.zeros_like(self._power)
        self._blocks = 0
        return out
