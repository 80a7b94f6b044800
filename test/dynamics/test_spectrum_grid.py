"""The spectrum takes a fast transform on any time grid, whenever the record starts.

Reference values are the direct sum over the same samples (``_bins_direct``, the definition of
the transform) and the analytic amplitude of a sinusoid on a bin.
"""

import math

import numpy as np
import pytest

from gear_dyn_ros.dynamics import spectrum
from gear_dyn_ros.dynamics.spectrum import amplitude_spectrum, sample_grid

PERIOD = 1.0 / 7384.0


def _signal(t):
    return np.sin(2 * math.pi * t / PERIOD) + 0.3 * np.cos(2 * math.pi * t / (2 * PERIOD))


def _spectrum(t, t0, n_periods, max_ratio=4.0):
    before = dict(spectrum.TRANSFORMS)
    spec = amplitude_spectrum(t, _signal(t), PERIOD, n_periods, t0, max_ratio)
    used = {k: v - before.get(k, 0) for k, v in spectrum.TRANSFORMS.items()
            if v != before.get(k, 0)}
    return spec, used


def test_325k_samples_from_100_s_take_the_chirp_z_transform():
    """The recording of the report: 6 s at 51.2 kHz (here 325,000 samples) from sim t = 100 s."""
    t0, fs, n = 100.0, 51200.0, 325_000
    t = t0 + np.arange(n) / fs
    ts = t - t0
    dt = float(np.median(np.diff(ts)))
    drift = float(np.max(np.abs(ts - (ts[0] + dt * np.arange(n)))))
    assert drift > 1e-9          # what sent the old code to the O(N K) sum
    n_periods = 2 * (int(ts[-1] / PERIOD) // 2 - 1)     # even: omega_h/2 on a bin
    spec, used = _spectrum(t, t0, n_periods)
    assert used == {'chirp-z': 1} and spec.method == 'chirp-z'
    assert spec.amplitude[n_periods] == pytest.approx(1.0, abs=1e-9)
    assert spec.amplitude[n_periods // 2] == pytest.approx(0.3, abs=1e-9)


@pytest.mark.parametrize('t0', [0.0, 100.0, 1000.0, 1e4, 1e6])
def test_the_start_time_does_not_change_the_method_or_the_lines(t0):
    fs, n = 51200.0, 60_000
    t = t0 + np.arange(n) / fs
    n_periods = int((t[-1] - t0) / PERIOD) - 1
    spec, used = _spectrum(t, t0, n_periods)
    assert used == {'chirp-z': 1}, used
    ref, _ = _spectrum(np.arange(n) / fs, 0.0, n_periods)
    # float64 holds the late times to ~eps t0: phase noise 2 pi f eps t0 at the top bins
    noise = 2 * math.pi * 4.0 / PERIOD * np.finfo(float).eps * t0
    np.testing.assert_allclose(spec.amplitude, ref.amplitude, rtol=0, atol=1e-9 + 10 * noise)


def test_missing_samples_stay_on_the_fast_path_and_equal_the_direct_sum():
    fs, n = 16384.0, 6000
    rng = np.random.default_rng(3)
    keep = np.sort(rng.choice(n, size=int(0.97 * n), replace=False))
    t = 250.0 + keep / fs
    n_periods = int((n - 1) / fs / PERIOD) - 1
    spec, used = _spectrum(t, 250.0, n_periods)
    assert used == {'chirp-z': 1}
    # the definition, over the same samples and window
    length = n_periods * PERIOD
    sel = (t >= 250.0) & (t < 250.0 + length)
    ts = t[sel] - 250.0
    x = _signal(t)[sel]
    w = 0.5 - 0.5 * np.cos(2 * math.pi * ts / length)
    k_max = spec.amplitude.size - 1
    coef = spectrum._bins_direct((x - x.mean()) * w, ts, length, k_max)
    want = 2.0 * np.abs(coef) / np.sum(w)
    want[0] = abs(coef[0]) / np.sum(w)
    np.testing.assert_allclose(spec.amplitude, want, rtol=0, atol=1e-9 * want.max())


def test_irregular_times_take_the_direct_sum_and_say_so_when_long(monkeypatch, capsys):
    fs, n = 16384.0, 3000
    rng = np.random.default_rng(5)
    t = 10.0 + (np.arange(n) + rng.uniform(-0.2, 0.2, n)) / fs
    n_periods = int((t[-1] - 10.0) / PERIOD) - 1
    spec, used = _spectrum(t, 10.0, n_periods)
    assert used == {'direct': 1} and spec.method == 'direct'
    assert capsys.readouterr().err == ''              # short: nothing to announce
    monkeypatch.setattr(spectrum, 'DIRECT_ANNOUNCE_TERMS', 1e3)
    _spectrum(t, 10.0, n_periods)
    err = capsys.readouterr().err
    assert err.startswith('spectrum: ') and 'irregular sample times' in err
    assert 'quadratic in the record length' in err


def test_the_grid_tolerance_grows_with_the_time_magnitude_not_the_sample_count():
    # ns-rounded stamps far from zero: each within its own tolerance, the fit absorbs dt
    for t_big in (1e5, 1e7):
        k = np.arange(200_000)
        t = np.round((t_big + k / 51200.0) * 1e9) * 1e-9
        ts = t - t[0]
        grid = sample_grid(ts, float(np.median(np.diff(ts))), t_big)
        assert grid is not None, t_big
        t0, step, index = grid
        np.testing.assert_array_equal(index, k)
        assert step == pytest.approx(1 / 51200.0, rel=1e-9)
    # a real gap in the clock (a 0.3-sample jump) is not a grid
    ts = np.concatenate([np.arange(1000), np.arange(1000) + 1000.3]) / 51200.0
    assert sample_grid(ts, 1 / 51200.0, 0.0) is None
