"""Amplitude spectra over a whole number of mesh periods, so harmonic lines fall on bins.

The record length is ``N`` mesh periods exactly, so bin ``k`` sits at ``omega/omega_h = k/N``:
the mesh harmonics and every sub-harmonic ``omega_h/n`` with ``n | N`` are bin centres.  A Hann
window (normalised by its coherent gain) keeps the broadband part of chaotic signals from
leaking far; a line on a bin reads its exact amplitude there and half of it on the two
neighbouring bins.  Recorded sample rates need not divide the mesh period, so the transform is
evaluated at the bin frequencies from the actual sample times: a plain rFFT when the grid
divides the record, a chirp-z transform (O(N log N)) on any other time grid, whatever the time
of the record's start; the direct sum only for irregular sample times.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import math
import sys
import time
from typing import List, Optional, Tuple

import numpy as np

from .classify import SPECTRUM_LATTICE_FRACTION

# How many spectra each transform computed in this process ('rfft', 'chirp-z', 'direct'):
# tests check that a recording takes a fast one, benchmarks report them.
TRANSFORMS: Counter = Counter()
# Terms (samples x bins) above which the direct sum announces itself and shows progress.
DIRECT_ANNOUNCE_TERMS = 2e9


@dataclass(frozen=True)
class Spectrum:
    """One-sided amplitude spectrum; ``ratio`` = omega / omega_h of each bin."""

    ratio: np.ndarray           # bin frequencies / mesh frequency
    amplitude: np.ndarray       # peak amplitude of a sinusoid on that bin (signal units)
    n_periods: int              # record length in mesh periods (bin width = 1/n_periods)
    mean: float                 # the removed mean (signal units)
    method: str = 'rfft'        # 'rfft', 'chirp-z' (one time grid) or 'direct' (irregular)

    @property
    def bin_width(self) -> float:
        return 1.0 / self.n_periods


def amplitude_spectrum(t: np.ndarray, x: np.ndarray, period: float, n_periods: int,
                       t_start: Optional[float] = None, max_ratio: float = 6.0) -> Spectrum:
    """Spectrum of x(t) over ``n_periods`` mesh periods of length ``period`` from ``t_start``.

    Samples in ``[t_start, t_start + n_periods * period)`` are used.  Bins go up to
    ``max_ratio`` (and never past the Nyquist frequency).  Samples on one time grid (missing
    samples allowed) take the fast transforms; only irregular sample times take the direct
    O(N K) sum, which says so on stderr and shows its progress when it is long.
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
    grid = None if on_grid else sample_grid(ts, dt, abs(t_start) + abs(float(ts[-1])))
    if on_grid:
        method = 'rfft'
        coef = np.fft.rfft(y)[:k_max + 1]
    elif grid is not None:
        method = 'chirp-z'
        t0, step, index = grid
        full = np.zeros(int(index[-1]) + 1)
        full[index] = y                     # a missing sample is a zero term of the sum
        coef = _bins_on_uniform_grid(full, t0, step, length, k_max)
    else:
        method = 'direct'
        coef = _bins_direct(y, ts, length, k_max)
    TRANSFORMS[method] += 1
    amp = 2.0 * np.abs(coef) / gain
    amp[0] = abs(coef[0]) / gain
    return Spectrum(ratio=np.arange(k_max + 1) / n_periods, amplitude=amp,
                    n_periods=int(n_periods), mean=mean, method=method)


def float_resolution(t_scale: float) -> float:
    """What float64 resolves near ``t_scale`` seconds, with margin (64 ulp) [s]."""
    return 64.0 * float(np.finfo(float).eps) * abs(t_scale)


def grid_tolerance(dt: float, t_scale: float) -> float:
    """How far a sample time may sit off its grid point and still count as on it [s].

    Recorded stamps may be nanosecond-rounded (1 ns); a float64 time near ``t_scale`` seconds
    resolves only ~2.2e-16 t_scale (2e-12 s at 10,000 s, 2e-9 s at 1e7 s): the larger of the
    two, or a millionth of the spacing.  Each sample is held to it on its own: the spacing is
    fitted to the whole record, so no error accumulates over its length.
    """
    return max(1e-9, 1e-6 * dt, float_resolution(t_scale))


def _spacing(ts: np.ndarray, dt: float) -> Optional[float]:
    """The grid spacing, refined from the median difference ``dt`` over ever longer spans
    (16x each time, so a grid index is never off by one: the error of each estimate times
    the next span stays far below half a sample)."""
    step, m, n = dt, 1, ts.size
    while m < n - 1:
        m = min(n - 1, 16 * m)
        k = round((ts[m] - ts[0]) / step)
        if k < 1:
            return None
        step = (ts[m] - ts[0]) / k
    return float(step)


def sample_grid(ts: np.ndarray, dt: float, t_scale: float = 0.0
                ) -> Optional[Tuple[float, float, np.ndarray]]:
    """``(t0, step, index)`` with ``ts[i] = t0 + step * index[i]`` to within
    :func:`grid_tolerance` (``index`` increasing; gaps allowed up to 4x the samples), or None
    for irregular sample times.  ``dt`` is a spacing estimate (the median difference),
    ``t_scale`` the largest absolute time of the record.

    The plain grid ``ts[0] + dt * i`` is kept when it holds to float resolution (so results
    of records that start at t = 0 stay what they were); otherwise spacing and origin are
    fitted by least squares.  Why not the median alone: at sim t = 100 s its error (4e-15 s,
    float64 resolution there) times 325,000 samples exceeds a nanosecond, and a nanosecond is
    2e-4 rad at the highest bins.
    """
    n = ts.size
    if not (n >= 2 and dt > 0.0 and math.isfinite(dt)):
        return None
    t_scale = max(abs(t_scale), float(np.max(np.abs(ts))))
    plain = ts[0] + dt * np.arange(n)
    if float(np.max(np.abs(ts - plain))) <= max(float_resolution(t_scale), 1e-12 * dt):
        return float(ts[0]), dt, np.arange(n)
    step = _spacing(ts, dt)
    if step is None:
        return None
    index = np.rint((ts - ts[0]) / step).astype(np.int64)
    if np.any(np.diff(index) < 1) or index[-1] >= 4 * n:
        return None
    ic = index - index.mean()
    step = float(np.dot(ic, ts - ts.mean()) / np.dot(ic, ic))     # index increases: ic != 0
    t0 = float(ts.mean() - step * index.mean())
    if float(np.max(np.abs(ts - (t0 + step * index)))) > grid_tolerance(step, t_scale):
        return None
    return t0, step, index


def _uniform(ts: np.ndarray, dt: float, t_scale: float = 0.0) -> bool:
    """Sample times on one grid (:func:`sample_grid`), to within :func:`grid_tolerance`."""
    return sample_grid(ts, dt, t_scale) is not None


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
    """The transform at the bin frequencies from arbitrary sample times: O(N K), quadratic in
    the record length (K grows with it), so a long one says so and shows its progress."""
    coef = np.empty(k_max + 1, dtype=complex)
    step = max(1, 2_000_000 // max(1, y.size))
    terms = float(y.size) * (k_max + 1)
    loud = terms > DIRECT_ANNOUNCE_TERMS
    if loud:
        print(f'spectrum: {y.size} irregular sample times x {k_max + 1} bins: direct '
              f'transform, {terms:.2g} terms (quadratic in the record length)',
              file=sys.stderr, flush=True)
    shown = time.monotonic()
    for k0 in range(0, k_max + 1, step):
        ks = np.arange(k0, min(k_max + 1, k0 + step))
        coef[ks] = np.exp(-2j * math.pi * np.outer(ks, ts) / length) @ y
        if loud and time.monotonic() - shown > 5.0:
            shown = time.monotonic()
            print(f'spectrum: {100.0 * (ks[-1] + 1) / (k_max + 1):.0f} % of the bins',
                  file=sys.stderr, flush=True)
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
