"""Amplitude spectra over a whole number of mesh periods, so harmonic lines fall on bins.

The record length is ``N`` mesh periods exactly, so bin ``k`` sits at ``omega/omega_h = k/N``:
the mesh harmonics and every sub-harmonic ``omega_h/n`` with ``n | N`` are bin centres.  A Hann
window (normalised by its coherent gain) keeps the broadband part of chaotic signals from
leaking far; a line on a bin reads its exact amplitude there and half of it on the two
neighbouring bins.  Recorded sample rates need not divide the mesh period, so the transform is
evaluated directly at the bin frequencies from the actual sample times (a plain rFFT when the
grid divides it).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional

import numpy as np

from .classify import SPECTRUM_LATTICE_FRACTION


@dataclass(frozen=True)
class Spectrum:
    """One-sided amplitude spectrum; ``ratio`` = omega / omega_h of each bin."""

    ratio: np.ndarray           # bin frequencies / mesh frequency
    amplitude: np.ndarray       # peak amplitude of a sinusoid on that bin (signal units)
    n_periods: int              # record length in mesh periods (bin width = 1/n_periods)
    mean: float                 # the removed mean (signal units)

    @property
    def bin_width(self) -> float:
        return 1.0 / self.n_periods


def amplitude_spectrum(t: np.ndarray, x: np.ndarray, period: float, n_periods: int,
                       t_start: Optional[float] = None, max_ratio: float = 6.0) -> Spectrum:
    """Spectrum of x(t) over ``n_periods`` mesh periods of length ``period`` from ``t_start``.

    ``t`` must be uniformly spaced; samples in ``[t_start, t_start + n_periods * period)`` are
    used.  Bins go up to ``max_ratio`` (and never past the Nyquist frequency).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t_start is None:
        t_start = float(t[0])
    length = n_periods * period
    sel = (t >= t_start - 1e-12 * length) & (t < t_start + length * (1.0 - 1e-12))
    ts = t[sel] - t_start
    xs = x[sel]
    if xs.size < 4:
        raise ValueError('spectrum: fewer than 4 samples in the window')
    dt = float(np.median(np.diff(ts)))
    mean = float(np.mean(xs))
    w = 0.5 - 0.5 * np.cos(2.0 * math.pi * ts / length)         # Hann over exactly N periods
    gain = float(np.sum(w))
    nyquist_ratio = 0.5 / dt * period
    k_max = int(math.floor(min(max_ratio, nyquist_ratio * (1.0 - 1e-9)) * n_periods))
    per_sample = period / dt
    on_grid = abs(per_sample * n_periods - xs.size) < 1e-6 and abs(ts[0]) < 1e-9 * dt
    y = (xs - mean) * w
    if on_grid:
        coef = np.fft.rfft(y)[:k_max + 1]
    elif _uniform(ts, dt):
        coef = _bins_on_uniform_grid(y, ts[0], dt, length, k_max)
    else:
        coef = _bins_direct(y, ts, length, k_max)
    amp = 2.0 * np.abs(coef) / gain
    amp[0] = abs(coef[0]) / gain
    return Spectrum(ratio=np.arange(k_max + 1) / n_periods, amplitude=amp,
                    n_periods=int(n_periods), mean=mean)


def _uniform(ts: np.ndarray, dt: float) -> bool:
    """Sample times on one grid to within a nanosecond (recorded stamps are ns-rounded)."""
    grid = ts[0] + dt * np.arange(ts.size)
    return bool(np.max(np.abs(ts - grid)) <= max(1e-9, 1e-6 * dt))


def _bins_on_uniform_grid(y: np.ndarray, t0: float, dt: float, length: float,
                          k_max: int) -> np.ndarray:
    """sum_n y_n exp(-2 pi i k (t0 + n dt) / length), k = 0..k_max, by Bluestein's chirp-z
    transform: O((N + K) log(N + K)) instead of the direct O(N K), which took minutes on a
    second of 51.2 kHz samples.  Same bins as :func:`_bins_direct` to ~1e-12 relative."""
    n = y.size
    alpha = dt / length                         # bin k, sample n: phase 2 pi alpha k n
    m = 1 << int(math.ceil(math.log2(n + k_max + 1)))
    kk = np.arange(max(n, k_max + 1), dtype=np.float64)
    # chirp(j) = exp(-i pi alpha j^2); the phase stays below ~pi N, exact to ~1e-11 rad
    chirp = np.exp(-1j * math.pi * alpha * kk * kk)
    a = np.zeros(m, dtype=complex)
    a[:n] = y * chirp[:n]
    b = np.zeros(m, dtype=complex)
    b[:k_max + 1] = np.conj(chirp[:k_max + 1])
    b[m - n + 1:] = np.conj(chirp[1:n][::-1])
    conv = np.fft.ifft(np.fft.fft(a) * np.fft.fft(b))[:k_max + 1]
    shift = np.exp(-2j * math.pi * np.arange(k_max + 1) * t0 / length)
    return conv * chirp[:k_max + 1] * shift


def _bins_direct(y: np.ndarray, ts: np.ndarray, length: float, k_max: int) -> np.ndarray:
    """The transform at the bin frequencies from arbitrary sample times (the slow fallback)."""
    coef = np.empty(k_max + 1, dtype=complex)
    step = max(1, 2_000_000 // max(1, y.size))
    for k0 in range(0, k_max + 1, step):
        ks = np.arange(k0, min(k_max + 1, k0 + step))
        coef[ks] = np.exp(-2j * math.pi * np.outer(ks, ts) / length) @ y
    return coef


def find_lines(spec: Spectrum, rel_threshold: float = 1e-3, max_lines: int = 20) -> List[dict]:
    """Local maxima above ``rel_threshold`` x the largest line (DC excluded), largest first."""
    a = spec.amplitude
    if a.size < 3:
        return []
    top = float(np.max(a[1:])) if a.size > 1 else 0.0
    if top <= 0.0:
        return []
    idx = [k for k in range(1, a.size)
           if a[k] >= rel_threshold * top and a[k] >= a[k - 1]
           and (k + 1 >= a.size or a[k] > a[k + 1])]
    idx.sort(key=lambda k: -a[k])
    return [{'ratio': float(spec.ratio[k]), 'amplitude': float(a[k]), 'bin': int(k)}
            for k in idx[:max_lines]]


def lattice_fraction(spec: Spectrum, n: int) -> float:
    """Share of the (non-DC) spectral power within one bin of a multiple of omega_h / n.

    Needs ``n | n_periods`` so that the lattice lies on bins; a periodic nT response puts all
    of its power there (the Hann window spreads each line over its two neighbours).
    """
    if spec.n_periods % n:
        raise ValueError(f'n = {n} does not divide the record length {spec.n_periods}')
    a2 = spec.amplitude[1:] ** 2
    k = np.arange(1, spec.amplitude.size)
    spacing = spec.n_periods // n
    r = k % spacing
    near = (r <= 1) | (r >= spacing - 1) if spacing > 2 else np.ones_like(k, dtype=bool)
    total = float(np.sum(a2))
    return float(np.sum(a2[near]) / total) if total > 0 else 1.0


def subharmonic_lines(spec: Spectrum, n: int, rel_threshold: float = 1e-4) -> List[dict]:
    """Lines at j omega_h / n that are not mesh harmonics (j not a multiple of n)."""
    if n <= 1:
        return []
    spacing = spec.n_periods // n
    a = spec.amplitude
    top = float(np.max(a[1:])) if a.size > 1 else 0.0
    out = []
    for k in range(spacing, a.size, spacing):
        if (k // spacing) % n == 0:
            continue
        if a[k] > rel_threshold * top:
            out.append({'ratio': float(spec.ratio[k]), 'amplitude': float(a[k]),
                        'j_over_n': f'{k // spacing}/{n}'})
    return out


def spectral_period_check(spec: Spectrum, n: int,
                          min_fraction: float = SPECTRUM_LATTICE_FRACTION,
                          rel_threshold: float = 1e-4) -> dict:
    """Does the spectrum agree with nT-periodic motion?

    Yes when nearly all power sits on the omega_h/n lattice and, for n > 1, there is a line at
    some j omega_h/n that is not a mesh harmonic (a 2T orbit must show omega_h/2).
    """
    frac = lattice_fraction(spec, n)
    subs = subharmonic_lines(spec, n, rel_threshold)
    # The lines j/n present must not all sit on a coarser lattice omega_h/m, m | n, m < n:
    # the gcd of their j with n is 1 exactly when n is the minimal period.
    g = n
    for line in subs:
        g = math.gcd(g, int(line['j_over_n'].split('/')[0]))
    has_primitive = g == 1
    return {'n': n, 'lattice_power_fraction': frac, 'subharmonic_lines': subs[:8],
            'primitive_subharmonic': bool(has_primitive),
            'agrees': bool(frac >= min_fraction and has_primitive)}
