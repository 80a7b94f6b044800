"""The housing transfer path (sensors/housing.py) against independent computations.

The reference discretisation is scipy's (``signal.cont2discrete`` with the first-order-hold
method on a block-diagonal state space of the modal mobility), evaluated as a transfer
function with numpy; the path itself is measured from its own impulse response (a direct
DTFT sum at 20 frequencies, not FFT bins).
"""

from __future__ import annotations

import math

from gear_dyn_ros.sensors.housing import HousingModes, HousingPath
import numpy as np
import pytest
from scipy import signal

FS = 204800.0
MODES = HousingModes((2800.0, 9600.0, 16500.0), (0.03, 0.02, 0.02), (0.05, 0.1, 0.08))
FREQS = np.geomspace(50.0, 0.45 * 51200.0, 20)
UNIT = (np.ones(6), np.zeros(6), np.zeros(6))      # F = disp: k = 1, c = 0, no clearance


def _response(path: HousingPath, force: np.ndarray) -> np.ndarray:
    """Housing velocity of axis 0 for a force sequence (the same force on all six axes)."""
    x = np.repeat(force[:, None], 6, axis=1)
    out = path.push(x, np.zeros_like(x), *UNIT)
    assert np.array_equal(out[:, 0], out[:, 5])
    return out[:, 0]


def _scipy_system(modes: HousingModes, fs: float):
    """Mobility sum_m g s / (s^2 + 2 z w s + w^2) as state space, FOH-discretised by scipy."""
    n = len(modes.gains)
    a = np.zeros((2 * n, 2 * n))
    b = np.zeros((2 * n, 1))
    c = np.zeros((1, 2 * n))
    for i, (f, z, g) in enumerate(zip(modes.frequencies_hz, modes.damping, modes.gains)):
        w = 2 * math.pi * f
        a[2 * i, 2 * i + 1] = 1.0
        a[2 * i + 1, 2 * i] = -w * w
        a[2 * i + 1, 2 * i + 1] = -2 * z * w
        b[2 * i + 1, 0] = 1.0
        c[0, 2 * i + 1] = g
    return signal.cont2discrete((a, b, c, np.zeros((1, 1))), 1.0 / fs, method='foh')


def _impulse(n: int) -> np.ndarray:
    f = np.zeros(n)
    f[1] = 1.0          # sample 0 settles the modes (at F = 0)
    return f


def test_frequency_response_equals_the_modal_frf():
    h = _response(HousingPath(MODES, FS), _impulse(60000))[1:]
    assert abs(h[-1]) < 1e-14 * np.abs(h).max()            # decayed: the DTFT sum is exact
    k = np.arange(h.size)
    measured = np.array([np.sum(h * np.exp(-2j * np.pi * f / FS * k)) for f in FREQS])
    ad, bd, cd, dd, _ = _scipy_system(MODES, FS)
    z = np.exp(2j * np.pi * FREQS / FS)
    eye = np.eye(ad.shape[0])
    ref = np.array([(cd @ np.linalg.solve(zi * eye - ad, bd) + dd)[0, 0] for zi in z])
    np.testing.assert_allclose(measured, ref, rtol=1e-6)
    # ... and the discrete path follows the continuous modal mobility (the hold's error is
    # second order in f / fs, ~ (w T)^2 / 12): within 1e-3 to 3 kHz, 1 % to 10 kHz
    s = 2j * np.pi * FREQS
    cont = MODES.accelerance(FREQS) / s
    for top, tol in ((3e3, 1e-3), (1e4, 1e-2)):
        np.testing.assert_allclose(measured[FREQS < top], cont[FREQS < top], rtol=tol)
    fine = np.linspace(2000.0, 3600.0, 801)
    peak = fine[np.argmax(np.abs(MODES.accelerance(fine)))]
    assert abs(peak - 2800.0) < 4.0


def test_impulse_response_matches_the_independent_recursion():
    n = 4000
    h = _response(HousingPath(MODES, FS), _impulse(n))
    ad, bd, cd, dd, dt = _scipy_system(MODES, FS)
    _, ref, _ = signal.dlsim((ad, bd, cd, dd, dt), _impulse(n))
    np.testing.assert_allclose(h, ref[:, 0], rtol=0, atol=1e-9 * np.abs(ref).max())
    # the continuous impulse response sum_m g e^{-z w t} (cos w_d t - z w / w_d sin w_d t)
    # is the triangle-smoothed one's limit: close sample by sample after the first few
    t = (np.arange(n) - 1) / FS
    cont = np.zeros(n)
    for f, z, g in zip(MODES.frequencies_hz, MODES.damping, MODES.gains):
        w = 2 * math.pi * f
        wd = w * math.sqrt(1 - z * z)
        cont += g * np.exp(-z * w * t) * (np.cos(wd * t) - z * w / wd * np.sin(wd * t))
    cont[0] = 0.0
    np.testing.assert_allclose(h[20:] * FS, cont[20:], rtol=0, atol=0.02 * np.abs(cont).max())


def test_chunking_does_not_change_the_result():
    rng = np.random.default_rng(3)
    disp = rng.normal(0.0, 2e-5, (5000, 6)) + 3e-5
    vel = rng.normal(0.0, 1e-2, (5000, 6))
    coef = (np.full(6, 3.5e8), np.full(6, 800.0), np.full(6, 1e-5))
    one = HousingPath(MODES, FS).push(disp, vel, *coef)
    path = HousingPath(MODES, FS)
    cuts = [0, 1, 2, 17, 1000, 1001, 3333, 5000]
    parts = [path.push(disp[a:b], vel[a:b], *coef) for a, b in zip(cuts[:-1], cuts[1:])]
    assert np.array_equal(np.concatenate(parts), one)


def test_reaction_force_uses_the_dead_zone_and_damping():
    """A constant displacement inside the clearance gives no force; beyond it, k (x - b)."""
    path = HousingPath(HousingModes((1000.0,), (0.5,), (1.0,)), FS)
    n = 3
    k, c, b = np.full(6, 2.0), np.full(6, 0.0), np.full(6, 1.0)
    x = np.zeros((n, 6))
    x[:, 0] = [0.0, 0.5, 3.0]       # F: 0, 0, 4 (dead zone of half width 1 times k = 2)
    x[:, 1] = [0.0, -3.0, -3.0]     # F: 0, -4, -4
    out = path.push(x, np.zeros_like(x), k, c, b)
    ref = HousingPath(HousingModes((1000.0,), (0.5,), (1.0,)), FS)
    f = np.zeros((n, 6))
    f[:, 0] = [0.0, 0.0, 4.0]
    f[:, 1] = [0.0, -4.0, -4.0]
    np.testing.assert_array_equal(out, ref.push(f, np.zeros_like(f), *UNIT))
    damped = HousingPath(HousingModes((1000.0,), (0.5,), (1.0,)), FS)
    v = np.zeros((n, 6))
    v[:, 2] = [0.0, 1.0, 1.0]
    got = damped.push(np.zeros((n, 6)), v, np.zeros(6), np.full(6, 4.0), np.zeros(6))
    ref2 = HousingPath(HousingModes((1000.0,), (0.5,), (1.0,)), FS)
    f2 = np.zeros((n, 6))
    f2[:, 2] = [0.0, 4.0, 4.0]
    np.testing.assert_array_equal(got, ref2.push(f2, np.zeros_like(f2), *UNIT))


@pytest.mark.parametrize('bad', [((), (), ()), ((1e6,), (0.1,), (1.0,)),
                                 ((1000.0,), (0.0,), (1.0,)), ((1000.0, 2000.0), (0.1,), (1.0,))])
def test_bad_modes_are_refused(bad):
    with pytest.raises(ValueError):
        HousingPath(HousingModes(*bad), FS)
