"""Virtual DAQ channels: housing accelerometers and the mesh force, as a DAQ delivers.

The accelerometers are fed with the housing velocities of the transfer path (housing.py), or,
with it off, with the gear bodies' own velocities on their bearings (``channel_inputs``).

The simulator's dense output on a fine uniform grid (``Simulator(sample_rate=M * rate)``) plays
the analogue signal.  Per channel, in this order (all streaming, chunk-independent):

0. for a channel with ``integrated_input`` (the accelerometers, fed with velocities): the
   difference quotient (v[i+1] - v[i-1]) / (2 / fs) is the exact average of the acceleration
   over +-1 fine sample, a box-car pre-filter that removes much of what point-sampling the
   dense output would fold (about 20 dB at M 4 and 8); its passband droop sinc(2 f / fs) is
   undone by a short zero-phase equalizer after the decimation.  Every channel is delayed
   by one fine sample so all stay aligned;
1. sensor response on the fine grid: ideal (``bandwidth_hz = 0``) or a second-order low-pass,
   the mounted resonance of a piezo sensor, natural frequency ``bandwidth_hz`` and damping
   ratio ``damping`` (default 1/sqrt(2): Butterworth, -3 dB at ``bandwidth_hz``; a real mounted
   accelerometer is closer to 0.05, a resonance peak), bilinear transform pre-warped at
   ``bandwidth_hz`` (the same discretisation as ``scipy.signal.butter``);
2. sensitivity: physical unit -> volts, then clipping at +-``full_scale_v`` if set (a
   saturating IEPE amplifier);
3. anti-alias low-pass and decimation to ``rate`` (fir.Decimator: flat to ``passband * rate``,
   ``attenuation_db`` above ``rate / 2``, zero phase: output k is the instant t0 + k / rate);
4. a white noise floor at the output rate, input-referred density ``noise_density``
   [unit/sqrt(Hz)] (rms per sample ``noise_density * sqrt(rate / 2)``), from a seeded
   generator, off by default so runs stay deterministic;
5. engineering units again (volts / sensitivity): what a monitoring stack reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional, Sequence, Tuple

import numba
import numpy as np

from .fir import (Decimator, DEFAULT_ATTENUATION_DB, DEFAULT_PASSBAND, Equalizer,
                  identity_taps, inverse_boxcar_taps)

EQUALIZER_TAPS = 21
MAX_EQUALIZER_ERROR_DB = 0.01
NEGLIGIBLE_DROOP_DB = 0.001     # below this at the band edge (M >= ~50), no equalizer

BUTTERWORTH_DAMPING = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class ChannelSpec:
    """One DAQ channel: what it measures and how the sensor responds."""

    name: str
    unit: str                           # physical unit of the measured quantity (SI)
    sensitivity: float                  # [V / unit]
    noise_density: float = 0.0          # input-referred white noise [unit / sqrt(Hz)]; 0 off
    bandwidth_hz: float = 0.0           # sensor natural frequency [Hz]; 0 = ideal (flat)
    damping: float = BUTTERWORTH_DAMPING  # sensor damping ratio (second-order response)
    full_scale_v: float = 0.0           # clip at +- this [V]; 0 = never clips
    integrated_input: bool = False      # the input is the time integral (velocity for m/s^2)

    def validate(self) -> None:
        if not (math.isfinite(self.sensitivity) and self.sensitivity > 0.0):
            raise ValueError(f'{self.name}: sensitivity must be > 0 V/{self.unit}, '
                             f'got {self.sensitivity}')
        for key in ('noise_density', 'bandwidth_hz', 'full_scale_v'):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{self.name}: {key} must be >= 0 and finite, got {v}')
        if not (math.isfinite(self.damping) and self.damping > 0.0):
            raise ValueError(f'{self.name}: damping must be > 0, got {self.damping}')


# 100 mV/g IEPE accelerometers (10.2 mV/(m/s^2)); the mesh force as a 1 mV/N force channel.
ACCEL_SENSITIVITY = 0.1 / 9.80665
FORCE_SENSITIVITY = 1e-3


def default_channels() -> Tuple[ChannelSpec, ...]:
    """Pinion and gear bearing housings (x, y, z each) and the mesh force F_n."""
    acc = tuple(ChannelSpec(f'{body}_accel_{ax}', 'm/s^2', ACCEL_SENSITIVITY,
                            integrated_input=True)
                for body in ('pinion', 'gear') for ax in ('x', 'y', 'z'))
    return acc + (ChannelSpec('mesh_force', 'N', FORCE_SENSITIVITY),)


@dataclass(frozen=True)
class DaqConfig:
    """Acquisition settings; ``oversampling`` = fine grid rate / ``rate`` (an integer)."""

    rate: float = 51200.0                   # output sample rate [Hz]
    oversampling: int = 8                   # M: the simulator samples at M * rate
    passband: float = DEFAULT_PASSBAND      # flat band edge / rate
    attenuation_db: float = DEFAULT_ATTENUATION_DB
    noise_seed: int = 0
    channels: Tuple[ChannelSpec, ...] = field(default_factory=default_channels)

    @property
    def fine_rate(self) -> float:
        return self.rate * self.oversampling

    def validate(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f'rate must be > 0 Hz, got {self.rate}')
        if (isinstance(self.oversampling, bool) or not isinstance(self.oversampling, int)
                or self.oversampling < 2):
            raise ValueError(f'oversampling must be an integer >= 2, got {self.oversampling!r}')
        if not self.channels:
            raise ValueError('at least one channel')
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise ValueError(f'duplicate channel names: {names}')
        for c in self.channels:
            c.validate()
            if c.bandwidth_hz >= self.fine_rate / 2:
                raise ValueError(f'{c.name}: bandwidth_hz {c.bandwidth_hz:g} must be below '
                                 f'half the fine grid rate {self.fine_rate / 2:g} Hz')


def second_order_lowpass(f0: float, damping: float, fs: float) -> Tuple[np.ndarray, np.ndarray]:
    """(b, a) of w0^2 / (s^2 + 2 z w0 s + w0^2), bilinear transform pre-warped at f0."""
    k = 2.0 * math.pi * f0 / math.tan(math.pi * f0 / fs)       # = 2 fs with pre-warping
    w0 = 2.0 * math.pi * f0
    a0 = k * k + 2.0 * damping * w0 * k + w0 * w0
    b = np.array([w0 * w0, 2.0 * w0 * w0, w0 * w0]) / a0
    a = np.array([1.0, (2.0 * w0 * w0 - 2.0 * k * k) / a0,
                  (k * k - 2.0 * damping * w0 * k + w0 * w0) / a0])
    return b, a


@numba.njit(cache=True)
def _front_end(x, n_seen, fs, integ, b, a, active, z, hist, sens, clip, out):
    """Box-car difference or one-sample delay, sensor biquad, sensitivity, clipping.

    Input row r is fine sample i = n_seen + r; it completes output row i - 1 (fine sample
    i - 1), so ``out`` gets len(x) rows, one fewer on the very first call.  ``hist`` (C, 2)
    holds the inputs i - 2 and i - 1 across calls, ``z`` (C, 2) the biquad state.  Returns
    False if an input is not finite.
    """
    n, n_ch = x.shape
    finite = True
    for c in range(n_ch):
        s, lim = sens[c], clip[c]
        b0, b1, b2 = b[c, 0], b[c, 1], b[c, 2]
        a1, a2 = a[c, 1], a[c, 2]
        z0, z1 = z[c, 0], z[c, 1]
        x2, x1 = hist[c, 0], hist[c, 1]
        on = active[c]
        row = 0
        for r in range(n):
            xi = x[r, c]
            if not np.isfinite(xi):
                finite = False
            i = n_seen + r
            if i > 0:
                if integ[c]:
                    if i == 1:
                        val = (xi - x1) * fs
                    else:
                        val = (xi - x2) * (0.5 * fs)
                else:
                    val = x1
                if on:
                    if i == 1:      # a settled sensor: as if val had been applied forever
                        z0 = val - b0 * val
                        z1 = b2 * val - a2 * val
                    yi = b0 * val + z0
                    z0 = b1 * val - a1 * yi + z1
                    z1 = b2 * val - a2 * yi
                else:
                    yi = val
                v = yi * s
                if v > lim:
                    v = lim
                elif v < -lim:
                    v = -lim
                out[row, c] = v
                row += 1
            x2, x1 = x1, xi
        z[c, 0], z[c, 1] = z0, z1
        hist[c, 0], hist[c, 1] = x2, x1
    return finite


@dataclass(frozen=True)
class DaqBlock:
    """Output samples ``index0 .. index0 + n - 1``; sample k is at t0 + k / rate."""

    index0: int
    t: np.ndarray           # (n,) [s]
    values: np.ndarray      # (n, C) engineering units (ChannelSpec.unit)
    volts: np.ndarray       # (n, C) [V]

    def __len__(self) -> int:
        return self.t.shape[0]


class Daq:
    """Streaming DAQ over the fine grid: ``push(t_first, x)`` with x (n, C) in SI units."""

    def __init__(self, config: Optional[DaqConfig] = None) -> None:
        self.config = config if config is not None else DaqConfig()
        self.config.validate()
        ch = self.config.channels
        self.n_channels = len(ch)
        self._sens = np.array([c.sensitivity for c in ch])
        self._clip = np.array([c.full_scale_v if c.full_scale_v > 0 else np.inf for c in ch])
        self._noise = np.array([c.noise_density * c.sensitivity for c in ch])
        self._noise_rms = self._noise * math.sqrt(self.config.rate / 2.0)
        self._rng = self.new_noise(self.config.noise_seed)
        fs = self.config.fine_rate
        self._b = np.zeros((self.n_channels, 3))
        self._a = np.zeros((self.n_channels, 3))
        self._active = np.zeros(self.n_channels, dtype=np.bool_)
        for i, c in enumerate(ch):
            if c.bandwidth_hz > 0:
                self._b[i], self._a[i] = second_order_lowpass(c.bandwidth_hz, c.damping, fs)
                self._active[i] = True
        self._z = np.zeros((self.n_channels, 2))
        self._hist = np.zeros((self.n_channels, 2))
        self._integ = np.array([c.integrated_input for c in ch], dtype=np.bool_)
        self.decimator = Decimator(fs, self.config.rate, self.n_channels,
                                   self.config.passband, self.config.attenuation_db)
        self.equalizer: Optional[Equalizer] = None
        droop_db = -20.0 * math.log10(np.sinc(self.config.passband * self.config.rate * 2.0
                                              / fs))
        if self._integ.any() and droop_db > NEGLIGIBLE_DROOP_DB:
            eq = inverse_boxcar_taps(2.0 / fs, self.config.rate, self.config.passband,
                                     EQUALIZER_TAPS)
            err = _equalized_error_db(eq, 2.0 / fs, self.config.rate, self.config.passband)
            if err > MAX_EQUALIZER_ERROR_DB:
                raise ValueError(f'oversampling {self.config.oversampling} too small for '
                                 f'integrated_input channels: the box-car droop is left '
                                 f'uncorrected by {err:.3f} dB; use a larger oversampling')
            taps = np.array([eq if c.integrated_input else identity_taps(EQUALIZER_TAPS)
                             for c in ch])
            self.equalizer = Equalizer(taps, self.config.rate)
        self.t0 = math.nan      # time of the first fine sample [s]
        self.n_in = 0

    @property
    def channel_names(self) -> Tuple[str, ...]:
        return tuple(c.name for c in self.config.channels)

    @property
    def latency_s(self) -> float:
        """How far the last output lags the last input (the compensated filter delay)."""
        extra = 0.0 if self.equalizer is None else self.equalizer.stage.delay / self.config.rate
        return (self.decimator.latency_inputs + 1) / self.config.fine_rate + extra

    def time_of(self, index: np.ndarray) -> np.ndarray:
        """t0 + k / rate [s] of output samples k."""
        return self.t0 + np.asarray(index, dtype=np.float64) / self.config.rate

    def push(self, t_first: float, x: np.ndarray) -> DaqBlock:
        """Feed fine-grid samples starting at time ``t_first`` [s] (contiguous with the last)."""
        k0, volts = self.push_clean(t_first, x)
        return self.with_noise(k0, volts, self._rng)

    def push_clean(self, t_first: float, x: np.ndarray) -> Tuple[int, np.ndarray]:
        """:meth:`push` up to the noise: (index of the first output, its volts (n, C)).

        The chain before the noise is deterministic, so runs that differ only in their noise
        seed (a corpus's replicates) filter once and add their own noise with
        :meth:`with_noise`, and each gets exactly the block its own ``push`` would give."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_channels:
            raise ValueError(f'expected an (n, {self.n_channels}) array of '
                             f'{self.channel_names}, got shape {x.shape}')
        fs = self.config.fine_rate
        if len(x) and not math.isnan(self.t0):
            expect = self.t0 + self.n_in / fs
            if abs(t_first - expect) > 0.25 / fs:
                raise ValueError(
                    f'fine samples not contiguous: first at {t_first!r} s, expected '
                    f'{expect!r} s (grid {fs:g} Hz); a new grid needs a new Daq')
        z, hist = self._z.copy(), self._hist.copy()
        n_rows = max(0, len(x) - (0 if self.n_in else 1))
        buf, view = self.decimator.reserve(n_rows)
        if not _front_end(np.ascontiguousarray(x), self.n_in, fs, self._integ, self._b,
                          self._a, self._active, z, hist, self._sens, self._clip, view):
            raise ValueError('non-finite input sample (a diverged run must reset the Daq)')
        # the input is good: only now does any state change (a bad chunk loses nothing)
        self._z, self._hist = z, hist
        if len(x) and math.isnan(self.t0):
            self.t0 = float(t_first)
        self.n_in += len(x)
        out, k0 = self.decimator.push_reserved(buf)
        if self.equalizer is not None:
            first = self.equalizer.k_next
            out = self.equalizer.push(out)
            k0 = first
        return k0, out

    @staticmethod
    def new_noise(seed: int) -> np.random.Generator:
        """The noise generator a Daq with ``noise_seed = seed`` starts with."""
        return np.random.Generator(np.random.PCG64(seed))

    def with_noise(self, k0: int, volts: np.ndarray, rng: np.random.Generator) -> DaqBlock:
        """The block of :meth:`push_clean`'s output with the channels' noise drawn from rng."""
        out = volts
        if self._noise.any() and len(out):
            out = out + rng.standard_normal(out.shape) * self._noise_rms
        idx = k0 + np.arange(len(out))
        return DaqBlock(index0=k0, t=self.time_of(idx), values=out / self._sens, volts=out)


def _equalized_error_db(taps: np.ndarray, width_s: float, rate: float,
                        passband: float) -> float:
    f = np.linspace(0.0, passband * rate, 1024)
    k = np.arange(len(taps)) - (len(taps) - 1) // 2
    h = np.exp(-2j * np.pi * np.outer(f / rate, k)) @ taps
    return float(np.max(np.abs(20.0 * np.log10(np.abs(h * np.sinc(f * width_s))))))


def channel_inputs(samples, channels: Sequence[ChannelSpec],
                   housing: Optional[np.ndarray] = None) -> np.ndarray:
    """The (n, C) inputs of the default channels from a ``model.Samples``: the mesh force,
    and the accelerations or, for ``integrated_input``, the velocities of the bearing axes:
    the bodies' own (``Samples.vel``, ``Samples.acc``), or, given ``housing`` (n, 6), the
    housing velocities of the transfer path (sensors/housing.py)."""
    vel = samples.vel if housing is None else housing
    cols = []
    for spec in channels:
        name = spec.name
        if name == 'mesh_force':
            cols.append(samples.mesh_force)
            continue
        body, _, axis = name.partition('_accel_')
        if body not in ('pinion', 'gear') or axis not in ('x', 'y', 'z'):
            raise ValueError(f'no model signal for channel {name!r}; known: mesh_force, '
                             f'pinion_accel_x .. gear_accel_z')
        j = 3 * (body == 'gear') + 'xyz'.index(axis)
        if spec.integrated_input:
            cols.append(vel[:, j])
        elif housing is None:
            cols.append(samples.acc[:, j])
        else:
            raise ValueError(f'{name}: the housing path gives velocities; the channel needs '
                             'integrated_input')
    return np.column_stack(cols)
