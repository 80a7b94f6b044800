"""Run-up waterfall / Campbell diagram: a resonance of known frequency crossed by mesh orders."""

import math

import numpy as np
import pytest

from gear_dyn_ros.analysis.nvh.campbell import campbell_png, waterfall

FS = 51200.0
HZ_PER_OMEGA_H = 46396.39 / (2 * math.pi)      # omega_n / 2 pi of Table 1 [Hz]
F_RES, ZETA = 9000.0, 0.04                      # a housing resonance [Hz]


def _run_up(duration=3.0, w0=0.2, w1=2.3):
    """Mesh order 1 and 2 of omega_h(t) ramping w0 -> w1, filtered by one resonance."""
    t = np.arange(int(duration * FS)) / FS
    omega_h = w0 + (w1 - w0) * t / duration
    phase = 2 * math.pi * HZ_PER_OMEGA_H * (w0 * t + 0.5 * (w1 - w0) / duration * t * t)
    x = np.zeros_like(t)
    for k, a in ((1, 1.0), (2, 0.3)):
        r = k * HZ_PER_OMEGA_H * omega_h / F_RES
        gain = 1.0 / np.sqrt((1 - r * r) ** 2 + (2 * ZETA * r) ** 2)
        x += a * gain * np.cos(k * phase)
    return t, omega_h, x


def test_waterfall_peak_sits_at_the_resonance(tmp_path):
    t, omega_h, x = _run_up()
    wf = waterfall(x, FS, omega_h, segment=1024, overlap=0.5)
    expected = F_RES * math.sqrt(1 - 2 * ZETA ** 2) / HZ_PER_OMEGA_H     # peak of |H|
    for k in (1, 2):
        peak = wf.peak_speed(k * HZ_PER_OMEGA_H, half_width=3)
        assert peak == pytest.approx(expected / k, abs=0.01), k
    # Off the order lines there is nothing but window leakage.
    assert wf.along(1.5 * HZ_PER_OMEGA_H, half_width=1).max() < 0.05 * wf.amplitude.max()
    png = campbell_png(str(tmp_path / 'campbell.png'), wf,
                       [(f'mesh x{k}', k * HZ_PER_OMEGA_H) for k in (1, 2, 3)],
                       signal_label='housing acceleration')
    image = pytest.importorskip('matplotlib.image').imread(png)
    assert image.shape[0] > 300 and image.shape[1] > 600


def test_waterfall_rows_match_scipy_spectrogram():
    signal = pytest.importorskip('scipy.signal')
    t, omega_h, x = _run_up(0.5)
    wf = waterfall(x, FS, omega_h, segment=512, overlap=0.75)
    f, ts, sxx = signal.spectrogram(x, FS, window='hann', nperseg=512, noverlap=384,
                                    detrend='constant', scaling='spectrum', mode='psd')
    assert np.allclose(f, wf.freq) and np.allclose(ts, wf.time)
    ref = np.sqrt(2 * sxx.T)
    assert np.allclose(wf.amplitude[:, 1:-1], ref[:, 1:-1], rtol=1e-9, atol=1e-12)


def test_waterfall_refuses_bad_input():
    with pytest.raises(ValueError, match='same length'):
        waterfall(np.zeros(100), FS, np.zeros(99), 16)
    with pytest.raises(ValueError, match='segment'):
        waterfall(np.zeros(100), FS, np.zeros(100), 200)
