"""Order tracking: signals resampled on a shaft angle, order spectra and time-synchronous averages.

A gear signal is periodic in the shaft angle, not in time: while the speed changes, a mesh
harmonic sweeps across frequency bins but stays on one order.  So the signal is resampled
(computed order tracking) onto a uniform grid of the shaft's unwrapped angle, the way the node
publishes it (``sensor_msgs/JointState`` position [rad]).  The grid starts on a whole
revolution and spans whole revolutions, so that

* sample ``i`` of every revolution sits at the shaft angle ``2 pi i / samples_per_rev`` (a
  tooth's angular sector is the same index range in every revolution and in the TSA);
* order ``k`` (``k`` events per revolution) falls exactly on bin ``k * revolutions``.

Shaft angles of the gear pair: ``pinion = phi_total / z1`` and ``gear = phi_total / z2``, with
``phi_total`` the unwrapped mesh phase (integer mesh counter times 2 pi plus phi).

Pure numpy.  Interpolation in time is band-limited by default: a Kaiser-windowed sinc of
32 taps (``interpolation='sinc'``), flat to 0.1 % up to 0.4 of the sample rate, because the
node's 51.2 kHz accelerometer carries the second mesh harmonic at 0.29 of it.  Keys' cubic
convolution (``'cubic'``, a = -1/2, 4 taps) is the cheap alternative for signals sampled far
above their content.  Either way the signal must already be free of aliases (the usual
anti-aliasing condition of order tracking).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math
from typing import Optional, Tuple

import numpy as np

TWO_PI = 2.0 * math.pi
PINION_TEETH = 8        # z1, Table 1 of the paper
GEAR_TEETH = 41         # z2


@dataclass(frozen=True)
class AngularSignal:
    """A signal on a uniform grid of shaft angle covering whole revolutions."""

    values: np.ndarray          # (revolutions * samples_per_rev,) signal units
    samples_per_rev: int
    first_revolution: int       # the grid starts at angle 2 pi * first_revolution [rad]
    index: np.ndarray           # fractional index into the time samples of each grid point

    @property
    def revolutions(self) -> int:
        return self.values.size // self.samples_per_rev

    @property
    def angle(self) -> np.ndarray:
        """Unwrapped shaft angle of each grid point [rad]."""
        k = np.arange(self.values.size) + self.first_revolution * self.samples_per_rev
        return k * (TWO_PI / self.samples_per_rev)

    def times(self, t0: float, fs: float) -> np.ndarray:
        """Time of each grid point [s] for time samples at ``t0 + n / fs``."""
        return t0 + self.index / fs


@dataclass(frozen=True)
class OrderSpectrum:
    """One-sided amplitude spectrum over shaft orders (events per revolution)."""

    order: np.ndarray           # bin orders, spacing 1 / revolutions
    amplitude: np.ndarray       # peak amplitude of a sinusoid on that bin (signal units)
    revolutions: int

    def at(self, order: float) -> float:
        """Amplitude on the bin nearest ``order``."""
        return float(self.amplitude[int(round(order * self.revolutions))])


@dataclass(frozen=True)
class SynchronousAverage:
    """Time-synchronous average of one shaft: one revolution, angle 0 at index 0."""

    values: np.ndarray          # (samples_per_rev,)
    revolutions: int            # revolutions averaged

    @property
    def samples_per_rev(self) -> int:
        return self.values.size

    @property
    def angle(self) -> np.ndarray:
        return np.arange(self.values.size) * (TWO_PI / self.values.size)


def shaft_angles(phi_total: np.ndarray, z1: int = PINION_TEETH,
                 z2: int = GEAR_TEETH) -> Tuple[np.ndarray, np.ndarray]:
    """Pinion and gear angles [rad] from the unwrapped mesh phase phi_total [rad]."""
    phi_total = np.asarray(phi_total, dtype=float)
    return phi_total / z1, phi_total / z2


def tooth_in_mesh(angle: np.ndarray, teeth: int) -> np.ndarray:
    """Index of the tooth in mesh: tooth j spans shaft angles [2 pi j, 2 pi (j+1)) / teeth."""
    a = np.mod(np.asarray(angle, dtype=float), TWO_PI)
    return np.minimum((a * (teeth / TWO_PI)).astype(np.int64), teeth - 1)


def tooth_sector(tooth: int, teeth: int, samples_per_rev: int) -> slice:
    """Index range of a tooth's angular sector in a TSA or a revolution of an AngularSignal."""
    if not 0 <= tooth < teeth:
        raise ValueError(f'tooth {tooth} outside 0..{teeth - 1}')
    lo = int(math.ceil(tooth * samples_per_rev / teeth - 1e-9))
    hi = int(math.ceil((tooth + 1) * samples_per_rev / teeth - 1e-9))
    return slice(lo, hi)


def angle_at(t: np.ndarray, angle_times: np.ndarray, angle: np.ndarray,
             velocity: Optional[np.ndarray] = None) -> np.ndarray:
    """Shaft angle at times ``t`` from samples of it (e.g. JointState at a lower rate).

    With ``velocity`` [rad/s] (JointState.velocity) the interpolation is cubic Hermite
    (fourth-order accurate); without it, linear.  Times outside the samples raise.
    """
    t = np.asarray(t, dtype=float)
    ta = np.asarray(angle_times, dtype=float)
    a = np.asarray(angle, dtype=float)
    if ta.ndim != 1 or ta.shape != a.shape or ta.size < 2:
        raise ValueError('angle_times and angle must be 1-D of the same length >= 2')
    if not np.all(np.diff(ta) > 0):
        raise ValueError('angle_times must increase strictly')
    if t.size and (t.min() < ta[0] or t.max() > ta[-1]):
        raise ValueError(f'times [{t.min()}, {t.max()}] s outside the angle samples '
                         f'[{ta[0]}, {ta[-1]}] s')
    if velocity is None:
        return np.interp(t, ta, a)
    v = np.asarray(velocity, dtype=float)
    if v.shape != a.shape:
        raise ValueError('velocity must have the shape of angle')
    i = np.clip(np.searchsorted(ta, t, side='right') - 1, 0, ta.size - 2)
    h = ta[i + 1] - ta[i]
    s = (t - ta[i]) / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s * s * (3 - 2 * s)
    h11 = s * s * (s - 1)
    return h00 * a[i] + h10 * h * v[i] + h01 * a[i + 1] + h11 * h * v[i + 1]


def cubic_at(x: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Keys cubic convolution of uniformly sampled ``x`` at fractional indices (edges clamped)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    i = np.floor(index).astype(np.int64)
    s = index - i
    taps = [np.clip(i + k, 0, n - 1) for k in (-1, 0, 1, 2)]
    w_m1 = ((-0.5 * s + 1.0) * s - 0.5) * s
    w_0 = (1.5 * s - 2.5) * s * s + 1.0
    w_1 = ((-1.5 * s + 2.0) * s + 0.5) * s
    w_2 = (0.5 * s - 0.5) * s * s
    return w_m1 * x[taps[0]] + w_0 * x[taps[1]] + w_1 * x[taps[2]] + w_2 * x[taps[3]]


SINC_HALF_TAPS = 16
SINC_BETA = 8.0
SINC_TABLE = 1024           # fractional offsets tabulated per sample (linear in between)
BLOCK = 1 << 15             # points interpolated per vectorised block (bounded memory)


@lru_cache(maxsize=4)
def _sinc_table(half_taps: int, beta: float, rows: int) -> np.ndarray:
    """Weights (rows + 1, 2 half_taps) of taps i-half_taps+1 .. i+half_taps at offsets s."""
    s = np.arange(rows + 1)[:, None] / rows
    k = np.arange(-half_taps + 1, half_taps + 1)[None, :]
    d = s - k
    u = d / half_taps
    w = np.sinc(d) * np.i0(beta * np.sqrt(np.clip(1.0 - u * u, 0.0, 1.0))) / np.i0(beta)
    return w / w.sum(axis=1, keepdims=True)


def sinc_at(x: np.ndarray, index: np.ndarray, half_taps: int = SINC_HALF_TAPS,
            beta: float = SINC_BETA) -> np.ndarray:
    """Kaiser-windowed sinc interpolation of uniformly sampled ``x`` at fractional indices.

    The kernel is tabulated at 1/1024 of a sample and interpolated linearly between rows (an
    error below 1e-6 of the signal), so each point costs one gather of 2 half_taps samples.
    """
    x = np.asarray(x, dtype=float)
    index = np.asarray(index, dtype=float)
    table = _sinc_table(half_taps, float(beta), SINC_TABLE)
    taps = np.arange(-half_taps + 1, half_taps + 1)
    out = np.empty(index.shape)
    flat_in, flat_out = index.reshape(-1), out.reshape(-1)
    for lo in range(0, flat_in.size, BLOCK):
        idx = flat_in[lo:lo + BLOCK]
        i = np.floor(idx).astype(np.int64)
        q = (idx - i) * SINC_TABLE
        r = np.minimum(q.astype(np.int64), SINC_TABLE - 1)
        fr = (q - r)[:, None]
        w = table[r] * (1.0 - fr) + table[r + 1] * fr
        samples = x[np.clip(i[:, None] + taps[None, :], 0, x.size - 1)]
        flat_out[lo:lo + BLOCK] = np.einsum('ij,ij->i', w, samples)
    return out


def resample_to_angle(x: np.ndarray, angle: np.ndarray, samples_per_rev: int,
                      interpolation: str = 'sinc') -> AngularSignal:
    """Resample ``x`` (uniform in time) onto ``samples_per_rev`` points per revolution.

    ``angle`` is the unwrapped shaft angle [rad] at each sample of ``x`` (see
    :func:`angle_at`); it must increase strictly (a forward-turning shaft).  Only the whole
    revolutions inside the record are kept.
    """
    x = np.asarray(x, dtype=float)
    a = np.asarray(angle, dtype=float)
    if x.ndim != 1 or a.shape != x.shape:
        raise ValueError('x and angle must be 1-D of the same length')
    if samples_per_rev < 4:
        raise ValueError(f'samples_per_rev must be >= 4, got {samples_per_rev}')
    if interpolation not in ('sinc', 'cubic'):
        raise ValueError(f"interpolation must be 'sinc' or 'cubic', got {interpolation!r}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(a))):
        raise ValueError('x and angle must be finite')
    if not np.all(np.diff(a) > 0):
        raise ValueError('the shaft angle must increase strictly (forward rotation)')
    first = int(math.ceil(a[0] / TWO_PI - 1e-12))
    last = int(math.floor(a[-1] / TWO_PI + 1e-12))
    revolutions = last - first
    if revolutions < 1:
        raise ValueError(f'the record spans {(a[-1] - a[0]) / TWO_PI:.3g} revolutions: '
                         'at least one whole revolution is needed')
    k = np.arange(revolutions * samples_per_rev) + first * samples_per_rev
    grid = k * (TWO_PI / samples_per_rev)
    index = np.interp(grid, a, np.arange(a.size, dtype=float))
    values = sinc_at(x, index) if interpolation == 'sinc' else cubic_at(x, index)
    return AngularSignal(values=values, samples_per_rev=int(samples_per_rev),
                         first_revolution=first, index=index)


def order_spectrum(signal: AngularSignal, window: str = 'hann') -> OrderSpectrum:
    """Amplitude spectrum over orders; 'hann' (coherent gain corrected) or 'rect'."""
    v = signal.values - np.mean(signal.values)
    n = v.size
    if window == 'hann':
        w = 0.5 - 0.5 * np.cos(TWO_PI * np.arange(n) / n)      # periodic Hann over the record
    elif window == 'rect':
        w = np.ones(n)
    else:
        raise ValueError(f"window must be 'hann' or 'rect', got {window!r}")
    amp = 2.0 * np.abs(np.fft.rfft(v * w)) / np.sum(w)
    amp[0] *= 0.5
    revs = signal.revolutions
    return OrderSpectrum(order=np.arange(amp.size) / revs, amplitude=amp, revolutions=revs)


def synchronous_average(signal: AngularSignal,
                        revolutions: Optional[int] = None) -> SynchronousAverage:
    """Time-synchronous average: the mean of the revolutions (the last ``revolutions``)."""
    r = signal.revolutions if revolutions is None else int(revolutions)
    if not 1 <= r <= signal.revolutions:
        raise ValueError(f'revolutions must be in 1..{signal.revolutions}, got {r}')
    spr = signal.samples_per_rev
    block = signal.values[(signal.revolutions - r) * spr:].reshape(r, spr)
    return SynchronousAverage(values=block.mean(axis=0), revolutions=r)


def tsa(x: np.ndarray, angle: np.ndarray, samples_per_rev: int,
        interpolation: str = 'sinc') -> SynchronousAverage:
    """Time-synchronous average of ``x`` over the whole revolutions of ``angle`` [rad]."""
    return synchronous_average(resample_to_angle(x, angle, samples_per_rev, interpolation))
