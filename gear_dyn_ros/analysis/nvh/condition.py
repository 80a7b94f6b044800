"""Gear condition indicators from the time-synchronous average (TSA) of one shaft.

The TSA of one revolution holds only integer shaft orders, so its FFT bin ``k`` *is* shaft
order ``k`` and filtering means zeroing bins.  For a shaft with ``teeth`` teeth:

* mesh harmonics: orders ``m * teeth`` (m = 1, 2, ... up to Nyquist);
* regular signal: shaft orders ``1..shaft_orders``, the mesh harmonics and their first-order
  sidebands ``m * teeth +- 1`` (Stewart 1977; Lebold et al. 2000);
* residual signal = TSA minus the shaft orders and the mesh harmonics (sidebands kept);
* difference signal = TSA minus the regular signal (minus the mean as well).

The indicators (definitions with their sources in docs/reference/nvh.md):

* RMS, crest factor (peak / RMS), kurtosis (normalised fourth moment, 3 for a Gaussian);
* FM0 = peak-to-peak of the TSA / sum of the mesh-harmonic amplitudes (Stewart 1977);
* FM4 = kurtosis of the difference signal (Stewart 1977);
* M6A = normalised sixth moment of the difference signal (Martin 1989);
* NA4 = fourth moment of the residual over the squared mean variance of the residuals of the
  run so far (Zakrajsek, Townsend and Decker 1993);
* sideband level factor = (first-order sidebands of the mesh fundamental) / std of the TSA,
  and the sideband amplitudes ``teeth +- n`` themselves.

A ratio whose denominator vanishes (a constant signal, no mesh tone) is undefined and returned
as NaN, never as a number a threshold could mistake for healthy.  Pure numpy.
"""

from __future__ import annotations

import math
from typing import Dict, Iterable, List, Sequence

import numpy as np

DEFAULT_SHAFT_ORDERS = 3        # shaft orders 1..3 count as "shaft frequency and harmonics"


def _as_tsa(values) -> np.ndarray:
    v = np.asarray(getattr(values, 'values', values), dtype=float)
    if v.ndim != 1 or v.size < 8:
        raise ValueError('a TSA must be 1-D with at least 8 samples')
    if not np.all(np.isfinite(v)):
        raise ValueError('the TSA must be finite')
    return v


def _check_teeth(teeth: int, n: int) -> None:
    if not (isinstance(teeth, (int, np.integer)) and teeth >= 2):
        raise ValueError(f'teeth must be an integer >= 2, got {teeth!r}')
    if teeth + 1 > n // 2 - 1:
        raise ValueError(f'{n} samples per revolution cannot hold order {teeth + 1} '
                         f'(need more than {2 * (teeth + 2)})')


def order_amplitudes(tsa) -> np.ndarray:
    """Amplitude of each integer shaft order 0..N/2 of a TSA (peak amplitude; [0] = mean)."""
    v = _as_tsa(tsa)
    amp = 2.0 * np.abs(np.fft.rfft(v)) / v.size
    amp[0] *= 0.5
    if v.size % 2 == 0:
        amp[-1] *= 0.5
    return amp


def mesh_orders(teeth: int, n: int) -> np.ndarray:
    """Mesh harmonic orders m * teeth up to the Nyquist order of an n-sample TSA."""
    return np.arange(teeth, n // 2 + 1, teeth)


def regular_orders(teeth: int, n: int, shaft_orders: int = DEFAULT_SHAFT_ORDERS,
                   sidebands: int = 1) -> np.ndarray:
    """Orders of the regular signal: shaft orders, mesh harmonics and their sidebands."""
    mesh = mesh_orders(teeth, n)
    orders = set(range(1, shaft_orders + 1)) | set(mesh.tolist())
    for m in mesh:
        for s in range(1, sidebands + 1):
            orders.update((int(m) - s, int(m) + s))
    return np.array(sorted(o for o in orders if 0 < o <= n // 2), dtype=np.int64)


def remove_orders(tsa, orders: Iterable[int], remove_mean: bool = True) -> np.ndarray:
    """The TSA with the given integer shaft orders (and the mean) filtered out."""
    v = _as_tsa(tsa)
    spec = np.fft.rfft(v)
    idx = np.asarray(list(orders), dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= spec.size):
        raise ValueError(f'orders must lie in 0..{spec.size - 1}')
    spec[idx] = 0.0
    if remove_mean:
        spec[0] = 0.0
    return np.fft.irfft(spec, n=v.size)


def residual_signal(tsa, teeth: int, shaft_orders: int = DEFAULT_SHAFT_ORDERS) -> np.ndarray:
    """TSA minus its mean, shaft orders 1..shaft_orders and the mesh harmonics."""
    v = _as_tsa(tsa)
    _check_teeth(teeth, v.size)
    orders = np.concatenate([np.arange(1, shaft_orders + 1), mesh_orders(teeth, v.size)])
    return remove_orders(v, orders)


def difference_signal(tsa, teeth: int, shaft_orders: int = DEFAULT_SHAFT_ORDERS,
                      sidebands: int = 1) -> np.ndarray:
    """TSA minus the regular signal (shaft orders, mesh harmonics, first-order sidebands)."""
    v = _as_tsa(tsa)
    _check_teeth(teeth, v.size)
    return remove_orders(v, regular_orders(teeth, v.size, shaft_orders, sidebands))


def regular_signal(tsa, teeth: int, shaft_orders: int = DEFAULT_SHAFT_ORDERS,
                   sidebands: int = 1) -> np.ndarray:
    """Only the regular orders of the TSA (mean removed): TSA - mean - difference signal."""
    v = _as_tsa(tsa)
    return v - v.mean() - difference_signal(v, teeth, shaft_orders, sidebands)


def _moment(x: np.ndarray, p: int) -> float:
    d = np.asarray(x, dtype=float) - np.mean(x)
    return float(np.mean(d ** p))


def rms(x) -> float:
    """Root mean square (mean included, as an accelerometer's RMS)."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def crest_factor(x) -> float:
    """Peak absolute value over RMS."""
    x = np.asarray(x, dtype=float)
    r = rms(x)
    return float(np.max(np.abs(x)) / r) if r > 0 else math.nan


def kurtosis(x) -> float:
    """Normalised fourth central moment m4 / m2^2 (3 for a Gaussian, 1.5 for a sinusoid)."""
    m2 = _moment(x, 2)
    return _moment(x, 4) / (m2 * m2) if m2 > 0 else math.nan


def fm0(tsa, teeth: int) -> float:
    """Peak-to-peak of the TSA over the sum of the mesh-harmonic amplitudes (Stewart 1977)."""
    v = _as_tsa(tsa)
    _check_teeth(teeth, v.size)
    amp = order_amplitudes(v)
    total = float(np.sum(amp[mesh_orders(teeth, v.size)]))
    # No mesh tone above rounding (relative to the largest order): FM0 is undefined.
    return float(np.ptp(v)) / total if total > 1e-12 * float(amp[1:].max()) else math.nan


def fm4(difference) -> float:
    """Kurtosis of the difference signal (Stewart 1977): 3 when healthy, larger with a defect."""
    return kurtosis(difference)


def m6a(difference) -> float:
    """Normalised sixth moment of the difference signal m6 / m2^3 (Martin 1989)."""
    m2 = _moment(difference, 2)
    return _moment(difference, 6) / m2 ** 3 if m2 > 0 else math.nan


def na4(residual, history: Sequence[np.ndarray] = ()) -> float:
    """NA4 (Zakrajsek et al. 1993): m4 of this residual / (mean variance of the run)^2.

    ``history`` holds the residual signals of the earlier records of the same run; the current
    record is part of the average.  With no history NA4 is the kurtosis of the residual.
    """
    records: List[np.ndarray] = [np.asarray(r, dtype=float) for r in history]
    records.append(np.asarray(residual, dtype=float))
    mean_var = float(np.mean([_moment(r, 2) for r in records]))
    return _moment(residual, 4) / (mean_var * mean_var) if mean_var > 0 else math.nan


def sideband_amplitudes(tsa, teeth: int, n: int = 3, harmonic: int = 1) -> Dict[int, float]:
    """Amplitudes of orders harmonic * teeth + k for k = -n..n (k = 0 is the mesh harmonic)."""
    v = _as_tsa(tsa)
    _check_teeth(teeth, v.size)
    amp = order_amplitudes(v)
    centre = harmonic * teeth
    if centre + n >= amp.size or centre - n < 1:
        raise ValueError(f'orders {centre - n}..{centre + n} do not fit in the TSA')
    return {k: float(amp[centre + k]) for k in range(-n, n + 1)}


def sideband_level_factor(tsa, teeth: int) -> float:
    """(A(teeth - 1) + A(teeth + 1)) / std(TSA): first-order sidebands of the mesh fundamental."""
    v = _as_tsa(tsa)
    sb = sideband_amplitudes(v, teeth, 1)
    sd = float(np.std(v))
    return (sb[-1] + sb[1]) / sd if sd > 0 else math.nan


def spectrum_sidebands(freq: np.ndarray, amplitude: np.ndarray, f_mesh: float, f_shaft: float,
                       n: int = 3, tolerance: float = 0.0) -> Dict[int, float]:
    """Largest amplitude within ``tolerance`` [Hz] of f_mesh + k f_shaft, k = -n..n, in a
    frequency spectrum (nearest bin when tolerance is 0)."""
    freq = np.asarray(freq, dtype=float)
    amplitude = np.asarray(amplitude, dtype=float)
    out = {}
    for k in range(-n, n + 1):
        f = f_mesh + k * f_shaft
        if not freq[0] <= f <= freq[-1]:
            raise ValueError(f'{f} Hz outside the spectrum [{freq[0]}, {freq[-1]}] Hz')
        sel = np.abs(freq - f) <= tolerance
        out[k] = float(amplitude[sel].max()) if sel.any() else \
            float(amplitude[int(np.argmin(np.abs(freq - f)))])
    return out


def indicators(tsa, teeth: int, shaft_orders: int = DEFAULT_SHAFT_ORDERS,
               residual_history: Sequence[np.ndarray] = ()) -> Dict[str, float]:
    """All indicators of one shaft's TSA, as a flat dict (names as in docs/reference/nvh.md)."""
    v = _as_tsa(tsa)
    diff = difference_signal(v, teeth, shaft_orders)
    res = residual_signal(v, teeth, shaft_orders)
    sb = sideband_amplitudes(v, teeth, 1)
    return {
        'rms': rms(v), 'crest_factor': crest_factor(v), 'kurtosis': kurtosis(v),
        'fm0': fm0(v, teeth), 'fm4': fm4(diff), 'm6a': m6a(diff),
        'na4': na4(res, residual_history),
        'sideband_level_factor': sideband_level_factor(v, teeth),
        'sideband_lower': sb[-1], 'sideband_upper': sb[1], 'mesh_amplitude': sb[0],
        # How much the moments of d stand on: FM4/M6A of a difference signal at rounding level
        # (a noiseless healthy simulation) are shape statistics of numerical residue.
        'difference_rms_ratio': _ratio(rms(diff), rms(v - v.mean())),
    }


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan
