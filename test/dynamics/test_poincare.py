"""Period detection from section points: n-periodic signals give n clusters."""

import numpy as np
import pytest

from gear_dyn_ros.dynamics.poincare import (analyse_section, count_clusters, detect_periods,
                                            return_residuals)


def _orbit(n, m=100, noise=0.0, seed=1):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(3.0, 5.0, size=(n, 2))
    k = np.arange(m) % n
    pts = centres[k] + noise * rng.standard_normal((m, 2))
    return pts[:, 0], pts[:, 1]


@pytest.mark.parametrize('n', [1, 2, 3, 5, 6, 7, 12])
def test_period_n_gives_n_clusters(n):
    d, v = _orbit(n, noise=1e-9)
    sec = analyse_section(d, v)
    assert sec['period'] == n
    assert sec['clusters'] == n


def test_chaotic_points_have_no_period():
    x = np.empty(200)
    x[0] = 0.3
    for k in range(199):
        x[k + 1] = 3.9 * x[k] * (1 - x[k])          # logistic map, chaotic
    sec = analyse_section(x[:-1], x[1:])
    assert sec['period'] == 0
    assert sec['clusters'] > 50


def test_quasi_periodic_circle_has_no_period():
    k = np.arange(150)
    ang = 2 * np.pi * k * (np.sqrt(5) - 1) / 2
    assert detect_periods(4 + 0.2 * np.cos(ang), 0.2 * np.sin(ang))[0] == 0


def test_spiralling_transient_is_not_a_period():
    # A settling orbit with a complex multiplier ~ exp(-0.06 + 2 pi i / 3): it returns closer
    # after 3 periods than after 1, but is not a 3T orbit.
    k = np.arange(100)
    z = 1e-5 * np.exp((-0.06 + 2j * np.pi / 3) * k)
    d, v = 3.5 + z.real, -0.1 + z.imag
    res = return_residuals(d, v)
    assert res[2] < res[0]
    assert detect_periods(d, v)[0] == 0
    assert detect_periods(d[None, :] * 0 + 3.5, v[None, :] * 0 - 0.1)[0] == 1


def test_batch_rows_and_padding():
    rows = [_orbit(n, 60) for n in (1, 2, 4)]
    d = np.full((4, 64), np.nan)
    v = np.full((4, 64), np.nan)
    for i, (a, b) in enumerate(rows):
        d[i, :60], v[i, :60] = a, b
    assert detect_periods(d, v).tolist() == [1, 2, 4, -1]
    assert count_clusters(d[2], v[2], 1e-6) == 4
