"""Vibration levels (sensors/levels.py) against scipy computations of the same definitions."""

from __future__ import annotations

from gear_dyn_ros.sensors.levels import LEVELS, level_names, VibrationLevels, window_levels
import numpy as np
from scipy import signal, stats

RATE = 51200.0


def _scipy_levels(x: np.ndarray, rate: float) -> np.ndarray:
    """One channel: the six levels with scipy (periodogram, stats.kurtosis, hilbert)."""
    x = x - x.mean()
    f, psd = signal.periodogram(x, rate, window='boxcar', detrend=False, scaling='density')
    band = (f >= 10.0) & (f <= 1000.0)
    v = np.sqrt(np.sum(psd[band] / (2 * np.pi * f[band]) ** 2) * (f[1] - f[0]))
    rms = np.sqrt(np.mean(x ** 2))
    peak = np.abs(x).max()
    # the envelope band as an ideal filter (an FFT mask), then scipy's hilbert
    spec = np.fft.rfft(x)
    fr = np.fft.rfftfreq(x.size, 1 / rate)
    spec[(fr < 2000.0) | (fr > 20000.0)] = 0.0
    env = np.abs(signal.hilbert(np.fft.irfft(spec, x.size)))
    return np.array([rms, v, peak, peak / rms, stats.kurtosis(x, fisher=False),
                     np.std(env)])


def test_levels_match_scipy():
    rng = np.random.default_rng(1)
    n = 12800
    t = np.arange(n) / RATE
    x = np.column_stack([
        3.0 * np.sin(2 * np.pi * 160 * t) + 0.5 * np.sin(2 * np.pi * 7400 * t)
        + rng.normal(0, 0.2, n),
        (1 + 0.8 * np.sin(2 * np.pi * 37 * t)) * np.sin(2 * np.pi * 9000 * t) + 5.0,
    ])
    got = window_levels(x, RATE)
    for c in range(2):
        np.testing.assert_allclose(got[c], _scipy_levels(x[:, c], RATE), rtol=1e-9)
    # a 160 Hz sine of 3 m/s^2: velocity 3 / (2 pi 160) / sqrt(2)
    assert abs(got[0, 1] / (3 / (2 * np.pi * 160) / np.sqrt(2)) - 1) < 0.01


def test_streaming_windows_are_aligned_to_the_daq_index():
    rng = np.random.default_rng(2)
    x = rng.normal(0, 1, (10000, 3))
    lv = VibrationLevels(RATE, 0.02, 3)          # 1024 samples
    n = lv.n
    ends, out = [], []
    for a, b in ((100, 700), (700, 2600), (2600, 2601), (2601, 10000)):
        e, v = lv.push(a, x[a:b])
        ends.extend(e.tolist())
        out.extend(v)
    first = -(-100 // n) * n
    assert ends == list(range(first + n - 1, 10000, n))
    for e, v in zip(ends, out):
        np.testing.assert_array_equal(v, window_levels(x[e - n + 1:e + 1], RATE))
    # a gap (a restarted DAQ) starts over at the next boundary
    e, _ = lv.push(5, x[:3000])
    assert e.tolist() == [2 * n - 1]


def test_names():
    names = level_names(['pinion_accel_x', 'gear_accel_z'])
    assert len(names) == 2 * len(LEVELS)
    assert names[0] == 'pinion_accel_x/accel_rms' and names[-1] == 'gear_accel_z/envelope_rms'
