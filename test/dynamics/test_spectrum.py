"""Spectra of signals with known content: lines on bins with their exact amplitudes."""

import math

import numpy as np
import pytest

from gear_dyn_ros.dynamics.spectrum import (amplitude_spectrum, find_lines, lattice_fraction,
                                            spectral_period_check)

PERIOD = 1.0 / 7384.0           # mesh period [s] at omega_h = 1
CONTENT = ((0.5, 0.3), (1.0, 1.0), (2.0, 0.25), (3.0, 0.04))   # (omega/omega_h, amplitude)


def _signal(t, content=CONTENT, offset=4.1):
    x = np.full_like(t, offset)
    for j, (r, a) in enumerate(content):
        x += a * np.sin(2 * math.pi * r * t / PERIOD + 0.3 * j)
    return x


@pytest.mark.parametrize('per_period', [64.0, 6.934])    # on the grid / recorded 51.2 kHz
def test_sinusoids_give_exact_lines(per_period):
    t = np.arange(int(120 * per_period) + 5) * PERIOD / per_period
    spec = amplitude_spectrum(t, _signal(t), PERIOD, 100, t[0], max_ratio=3.4)
    assert spec.bin_width == pytest.approx(0.01)
    lines = find_lines(spec, 1e-3)
    got = {round(ln['ratio'], 6): ln['amplitude'] for ln in lines}
    tol = 1e-9 if per_period == 64.0 else 2e-3
    for r, a in CONTENT:
        assert got[r] == pytest.approx(a, rel=tol, abs=tol)
    assert len(lines) == len(CONTENT)
    assert spec.mean == pytest.approx(4.1, abs=1e-3)
    # The Hann window puts half the amplitude on the neighbours and nothing beyond.
    k = int(round(1.0 * spec.n_periods))
    assert spec.amplitude[k + 1] == pytest.approx(0.5, rel=10 * tol)
    if per_period == 64.0:
        assert spec.amplitude[k + 5] < 1e-12


def test_lattice_agrees_with_the_period():
    t = np.arange(64 * 120) * PERIOD / 64
    two_t = _signal(t, ((0.5, 0.3), (1.0, 1.0), (1.5, 0.1)))
    spec = amplitude_spectrum(t, two_t, PERIOD, 120)
    assert spectral_period_check(spec, 2)['agrees']
    assert not spectral_period_check(spec, 1)['agrees']
    assert lattice_fraction(spec, 1) < 0.95
    # 3T content (1/3 and 2/3) fails a claimed 6T only if the lines sit on the 1/3 lattice.
    three_t = _signal(t, ((1 / 3, 0.2), (2 / 3, 0.2), (1.0, 1.0)))
    spec3 = amplitude_spectrum(t, three_t, PERIOD, 120)
    assert spectral_period_check(spec3, 3)['agrees']
    assert not spectral_period_check(spec3, 6)['agrees']     # gcd(2, 4, 6) = 2: period 3
    with pytest.raises(ValueError):
        lattice_fraction(amplitude_spectrum(t, three_t, PERIOD, 119), 2)


def test_chirp_z_bins_equal_the_direct_transform():
    """The fast path for a uniform grid that does not divide the mesh period (a recording at
    51.2 kHz of a 7.4 kHz mesh) gives the direct transform's bins, and a line on a bin reads
    its amplitude; ns-rounded stamps still count as uniform."""
    from gear_dyn_ros.dynamics import spectrum as sp
    rng = np.random.default_rng(7)
    dt = 1.0 / 51200.0
    n, k_max = 4000, 1500
    ts = 0.3 * dt + dt * np.arange(n)
    length = 0.977 * n * dt
    y = rng.standard_normal(n)
    direct = sp._bins_direct(y, ts, length, k_max)
    fast = sp._bins_on_uniform_grid(y, ts[0], dt, length, k_max)
    assert np.max(np.abs(fast - direct)) <= 1e-10 * np.max(np.abs(direct))
    assert sp._uniform(np.rint(ts * 1e9) * 1e-9, dt)
    assert not sp._uniform(ts + rng.uniform(0, 0.1 * dt, n), dt)
    period = 1.0 / 7384.0
    t = dt * np.arange(int(40 * period / dt) + 1)
    x = 0.5 * np.sin(2 * np.pi * 3 * t / period + 0.4)
    spec = sp.amplitude_spectrum(t, x, period, 40, 0.0, max_ratio=3.0)
    assert abs(spec.amplitude[120] - 0.5) < 1e-3     # bin 3 omega_h at 40 periods
