"""The fast kurtogram: the frequency band in which a signal is most impulsive.

Antoni, "Fast computation of the kurtogram for the detection of transient faults", MSSP 21
(2007) 108-124.  The kurtogram maps the spectral kurtosis of the complex envelope over
(centre frequency, bandwidth); the fast version visits only the dyadic grid of a 1/3-binary
tree: at level k the band [0, fs/2] is cut into 2^k equal bands, and between levels k and
k + 1 into 3 x 2^(k-1) (the "1/3" levels), down to a finest level ``n_levels``.

What this module does differently, and why: Antoni's tree filters with a pair of quasi-
analytic FIR half-band filters and decimates at each node.  Here every band of the same grid
is cut out of one FFT of the whole signal with an ideal (rectangular) mask, and the complex
envelope of the band is the inverse FFT of just those bins (critically decimated, as the tree
does).  The band grid, the decimation and the statistic are the paper's; the filters are
ideal, so a band leaks nothing into its neighbours, at the price of a longer (block) time
response, irrelevant for a recording analysed as one block.  Cost: one FFT plus, per band, one
inverse FFT of N / 2^k points: O(n_levels N log N) for the whole map.

The statistic is the kurtosis of the complex envelope c, K = <|c|^4> / <|c|^2>^2 - 2, which
is 0 for stationary Gaussian noise (Antoni's normalisation for complex signals).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Tuple

import numpy as np

DEFAULT_LEVELS = 7
MIN_BAND_BINS = 16          # a band shorter than this gives no meaningful kurtosis


@dataclass(frozen=True)
class Kurtogram:
    """The map: one row per level, the best band and its kurtosis."""

    levels: Tuple[float, ...]               # 0, 1, 1.6, 2, 2.6, ... (1.6 = the 1/3 level)
    rows: Tuple[np.ndarray, ...]            # kurtosis of each band of the level, low to high
    fs: float
    best_level: float
    best_band: Tuple[float, float]          # [Hz]
    best_kurtosis: float


def _grid(n_levels: int) -> List[Tuple[float, int]]:
    """(level label, number of bands) of the 1/3-binary tree."""
    out: List[Tuple[float, int]] = [(0.0, 1)]
    for k in range(1, n_levels + 1):
        if k >= 2:
            out.append((k - 0.4, 3 * 2 ** (k - 2)))
        out.append((float(k), 2 ** k))
    return out


def band_envelope(spec: np.ndarray, n: int, lo_bin: int, hi_bin: int) -> np.ndarray:
    """Complex envelope of rfft bins [lo_bin, hi_bin) of an n-point real signal, critically
    decimated (its power is the band's share of the mean square)."""
    band = spec[lo_bin:hi_bin]
    return np.fft.ifft(band) * (2.0 * band.size / n)


def envelope_kurtosis(c: np.ndarray) -> float:
    p = np.abs(c) ** 2
    m2 = float(np.mean(p))
    if m2 <= 0.0:
        return 0.0
    return float(np.mean(p * p) / (m2 * m2) - 2.0)


def fast_kurtogram(x: np.ndarray, fs: float, n_levels: int = DEFAULT_LEVELS,
                   f_min: float = 0.0, min_bandwidth: float = 0.0,
                   f_max: float = math.inf) -> Kurtogram:
    """The kurtogram of x (mean removed) sampled at fs [Hz]; bands starting below ``f_min``
    (the shaft and mesh region a user may exclude) or narrower than ``min_bandwidth`` (too
    narrow for the envelope to carry the fault rate and its harmonics: the squared envelope
    of a band B wide holds frequencies below B) or ending above ``f_max`` (a DAQ's
    anti-alias transition band, where the noise floor alone is left) are not candidates."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean()
    n = x.size
    spec = np.fft.rfft(x)
    n_bins = spec.size - 1                  # bins 0 .. n/2 - 1 cover [0, fs/2)
    levels, rows = [], []
    best = (-np.inf, 0.0, (0.0, fs / 2))
    for label, n_bands in _grid(n_levels):
        width = n_bins / n_bands
        if width < MIN_BAND_BINS:
            break
        ks = np.zeros(n_bands)
        for i in range(n_bands):
            lo, hi = int(round(i * width)), int(round((i + 1) * width))
            ks[i] = envelope_kurtosis(band_envelope(spec, n, max(lo, 1), hi))
            f_lo, f_hi = lo * fs / n, hi * fs / n
            ok = f_lo >= f_min and f_hi <= f_max and f_hi - f_lo >= min_bandwidth
            if ok and ks[i] > best[0]:
                best = (ks[i], label, (f_lo, f_hi))
        levels.append(label)
        rows.append(ks)
    if not np.isfinite(best[0]):        # no band qualifies: the widest one allowed
        best = (np.nan, np.nan, (f_min, min(f_max, fs / 2)))
    return Kurtogram(levels=tuple(levels), rows=tuple(rows), fs=fs, best_level=best[1],
                     best_band=best[2], best_kurtosis=float(best[0]))
