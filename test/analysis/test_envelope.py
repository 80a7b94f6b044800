"""Envelope analysis (analysis/nvh/envelope.py, kurtogram.py) on signals with a known answer,
against independent computations (scipy.signal.hilbert, numpy FFT)."""

from __future__ import annotations

import math

from gear_dyn_ros.analysis.nvh import envelope
from gear_dyn_ros.analysis.nvh.kurtogram import fast_kurtogram
from gear_dyn_ros.model.bearing_geometry import DEFAULT_BEARING
import numpy as np
import pytest
from scipy import signal

FS = 51200.0


def _ringing_impulses(rate_hz: float, n: int, rng, f_res: float = 9000.0,
                      jitter: float = 0.01) -> np.ndarray:
    """Impulses at rate_hz (random slip ~ jitter) ringing a resonance at f_res."""
    x = np.zeros(n)
    t, period = 0.01, 1.0 / rate_hz
    while t < n / FS:
        x[int(t * FS)] += 1.0
        t += period * (1.0 + jitter * rng.standard_normal())
    b, a = signal.iirpeak(f_res, 30.0, FS)
    return signal.lfilter(b, a, x) * 50.0


def test_ses_equals_an_independent_hilbert_computation():
    rng = np.random.default_rng(0)
    n = 20000
    x = rng.normal(0, 1, n) + _ringing_impulses(137.0, n, rng)
    band = (6000.0, 12000.0)
    f, ses = envelope.squared_envelope_spectrum(x, FS, band)
    spec = np.fft.rfft(x - x.mean())
    fr = np.fft.rfftfreq(n, 1 / FS)
    spec[(fr < band[0]) | (fr > band[1])] = 0
    e2 = np.abs(signal.hilbert(np.fft.irfft(spec, n))) ** 2
    ref = np.abs(np.fft.rfft(e2 - e2.mean())) * 2 / n
    np.testing.assert_allclose(ses, ref, rtol=0, atol=1e-9 * ref.max())
    np.testing.assert_allclose(f, fr)


def test_kurtogram_finds_the_ringing_band():
    rng = np.random.default_rng(1)
    n = 51200
    t = np.arange(n) / FS
    x = (rng.normal(0, 1, n) + 5 * np.sin(2 * np.pi * 3000 * t)
         + _ringing_impulses(90.0, n, rng, f_res=15000.0))
    kg = fast_kurtogram(x, FS)
    lo, hi = kg.best_band
    assert lo <= 15000.0 <= hi and hi - lo <= 6400.0
    assert kg.best_kurtosis > 1.0
    assert kg.levels[:4] == (0.0, 1.0, 1.6, 2.0) and [r.size for r in kg.rows[:4]] == [1, 2, 3, 4]


@pytest.mark.parametrize('part', ['outer', 'inner'])
def test_diagnose_names_the_defect_and_bearing(part):
    rng = np.random.default_rng(2)
    n = int(FS)
    shaft = {'pinion': 925.0, 'gear': 180.5}
    fr = DEFAULT_BEARING.frequencies(shaft['gear'])
    rate = fr['bpfo'] if part == 'outer' else fr['bpfi']
    x = _ringing_impulses(rate, n, rng)
    if part == 'inner':     # load-zone modulation at the shaft rate: +-f_shaft sidebands
        x *= 1.0 + 0.8 * np.cos(2 * np.pi * shaft['gear'] * np.arange(n) / FS)
    chans = {'gear_accel_x': x + rng.normal(0, 0.3, n),
             'pinion_accel_x': rng.normal(0, 0.3, n)}
    values = {f'gear_bearing_{part}_severity': 50.0}
    rep, figs = envelope.diagnose(chans, FS, shaft, values)
    g = rep['gear']
    assert g['diagnosis'] == part and g['agrees'] and g['ground_truth'] == {part: 50.0}
    d = g['defects'][part]
    assert abs(d['harmonics'][0]['found_hz'] / rate - 1) <= 0.02
    assert sum(h['snr_db'] >= 6 for h in d['harmonics']) >= 3
    if part == 'inner':
        assert all(s['snr_db'] >= 6 for s in d['sidebands'])
    assert rep['pinion']['diagnosis'] == 'healthy' and rep['pinion']['agrees']
    assert set(figs) == {'pinion', 'gear'}


def test_band_parsing():
    assert envelope.parse_band('8000:14000') == (8000.0, 14000.0)
    for bad in ('8000', 'a:b', '5:1', '-1:4', 'nan:3'):
        with pytest.raises(ValueError, match='--envelope-band'):
            envelope.parse_band(bad)
    assert math.isclose(envelope.shaft_rates(np.array([0.0, 2.0]),
                                             {'s': np.array([0.0, 8 * math.pi])})['s'], 2.0)


def test_mesh_lines_removed_leave_the_rest_untouched():
    """A steady mesh's harmonics (whole cycles in the record) go; a tone between them stays."""
    n = 51200
    mesh = 8 * 925.0                     # 7400 Hz: whole cycles in the 1 s record
    t = np.arange(n) / FS
    periodic = sum(np.cos(2 * np.pi * k * mesh * t + k) / k for k in range(1, 4))
    tone = 0.3 * np.sin(2 * np.pi * 5000.0 * t)
    out = envelope.without_mesh_lines(periodic + tone, FS, mesh)
    assert np.max(np.abs(out - tone)) <= 1e-9
    assert np.max(np.abs(envelope.without_mesh_lines(tone, FS, 0.0) - tone)) <= 1e-12


def test_periodic_mesh_impacts_do_not_hide_a_bearing_defect():
    """Mesh impacts (strictly periodic, 5x stronger, ringing another resonance) next to a
    slipping outer-race defect: with the mesh lines removed the diagnosis finds BPFO; a
    synchronous average subtracted from the same signal (independent: per-cycle folding on
    the exact mesh period) leaves the same envelope line."""
    rng = np.random.default_rng(4)
    n = int(FS)
    shaft = {'pinion': 925.0, 'gear': 180.5}
    fr = DEFAULT_BEARING.frequencies(shaft['gear'])
    bearing = _ringing_impulses(fr['bpfo'], n, rng, f_res=12000.0)
    period = int(round(FS / 400.0))          # a 400 Hz impact train: 128 samples per period
    impacts = np.zeros(2 * n)
    impacts[::period] = 5.0
    b, a = signal.iirpeak(6000.0, 30.0, FS)
    gear = signal.lfilter(b, a, impacts)[n:] * 50.0     # the filter's start transient dropped
    x = bearing + gear + rng.normal(0, 0.3, n)
    chans = {'gear_accel_x': x, 'pinion_accel_x': rng.normal(0, 0.3, n)}
    values = {'gear_bearing_outer_severity': 50.0}
    rep, _ = envelope.diagnose(chans, FS, shaft, values, mesh_hz=400.0)
    g = rep['gear']
    assert g['diagnosis'] == 'outer' and g['agrees'], g['found']
    assert g['mesh_lines_removed_hz'] == 400.0
    # Independent: subtract the synchronous average (fold on the 128-sample period).
    cycles = n // period
    avg = x[:cycles * period].reshape(cycles, period).mean(axis=0)
    resid = x - np.resize(avg, n)
    band = tuple(g['band_hz'])
    sos = signal.butter(4, np.asarray(band) / (FS / 2), 'bandpass', output='sos')
    e = np.abs(signal.hilbert(signal.sosfiltfilt(sos, resid))) ** 2
    spec = np.abs(np.fft.rfft(e - e.mean()))
    f = np.fft.rfftfreq(n, 1 / FS)
    m = (f >= 0.5 * fr['bpfo']) & (f <= 5 * fr['bpfo'])
    assert abs(f[m][np.argmax(spec[m])] / fr['bpfo'] - 1) <= 0.02
    # Without the removal the mesh impacts win the kurtogram and the defect is missed.
    rep, _ = envelope.diagnose(chans, FS, shaft, values)
    assert rep['gear']['diagnosis'] == 'healthy' and rep['gear']['mesh_lines_removed_hz'] is None
