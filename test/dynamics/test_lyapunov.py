"""Largest Lyapunov exponent: Lorenz (published 0.906) and the gear model itself."""

import numba as nb
import numpy as np
import pytest

from gear_dyn_ros.dynamics.lyapunov import gear_exponent, largest_exponent
from gear_dyn_ros.model import GearParams, Simulator

LORENZ_LAMBDA = 0.9056          # sigma = 10, rho = 28, beta = 8/3 (Sprott, Chaos and Time-Series)


@nb.njit
def _lorenz_rhs(y, dy):
    dy[0] = 10.0 * (y[1] - y[0])
    dy[1] = y[0] * (28.0 - y[2]) - y[1]
    dy[2] = y[0] * y[1] - 8.0 / 3.0 * y[2]


@nb.njit
def lorenz_advance(y, aux, p):
    """p = [h, steps per interval]: classical RK4 (test-only system)."""
    h = p[0]
    k1, k2, k3, k4, yt = (np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3))
    for _ in range(int(p[1])):
        _lorenz_rhs(y, k1)
        for i in range(3):
            yt[i] = y[i] + 0.5 * h * k1[i]
        _lorenz_rhs(yt, k2)
        for i in range(3):
            yt[i] = y[i] + 0.5 * h * k2[i]
        _lorenz_rhs(yt, k3)
        for i in range(3):
            yt[i] = y[i] + h * k3[i]
        _lorenz_rhs(yt, k4)
        for i in range(3):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    aux[0] += h * p[1]
    return 0


def test_lorenz_exponent_matches_the_published_value():
    est = largest_exponent(lorenz_advance, np.array([1.0, 1.0, 20.0]), np.zeros(1),
                           np.array([0.01, 10.0]), interval_time=0.1, n_intervals=20000,
                           n_discard=100)
    assert est.exponent == pytest.approx(LORENZ_LAMBDA, rel=0.03)
    assert est.stderr < 0.02
    assert abs(est.exponent - LORENZ_LAMBDA) < 4 * est.stderr + 0.01


def _settled(omega_h, periods=300):
    p = GearParams(omega_h=omega_h)
    sim = Simulator(p, sample_rate=0.0, events=False)
    sim.advance_periods(periods)
    return p, sim.state


def test_periodic_gear_case_has_a_negative_exponent():
    p, y = _settled(1.0)
    r = gear_exponent(p, y, periods=400, discard=20)
    assert r['per_mesh_period'] < 0
    assert r['per_mesh_period'] + 3 * r['per_mesh_period_stderr'] < 0
    assert r['per_second'] == pytest.approx(r['per_tau'] * 46396, rel=1e-3)


def test_chaotic_gear_case_has_a_positive_exponent():
    p, y = _settled(1.6)
    r = gear_exponent(p, y, periods=600, discard=20)
    assert r['per_mesh_period'] > 0.02
    assert r['per_mesh_period'] - 3 * r['per_mesh_period_stderr'] > 0


def test_lane_exponents_are_the_scalar_estimator_bit_for_bit():
    """Pairs of lanes renormalised every period = benettin(gear_advance) point by point,
    including a point whose trajectory leaves the divergence bound (nothing stored)."""
    from gear_dyn_ros.dynamics.lyapunov import (benettin, gear_advance, gear_aux, GEAR_MASK,
                                                lane_exponents)
    from gear_dyn_ros.model import GearParams, Simulator
    from gear_dyn_ros.model.derived import pack
    plist = [GearParams(omega_h=w) for w in (1.0, 1.6, 1.45, 0.7)]
    plist.append(GearParams(omega_h=1.3, lambda_e=40.0))
    states = []
    for p in plist:
        sim = Simulator(p, sample_rate=0.0, events=False)
        sim.advance_periods(50)
        states.append(sim.state)
    states = np.stack(states)
    logs, stored = lane_exponents(plist, states, 40, 5, limit=8.0)
    assert stored.tolist()[:4] == [40] * 4 and stored[4] == 0
    for j, p in enumerate(plist):
        y = states[j].copy()
        ref = np.zeros(40)
        n = benettin(gear_advance, y, gear_aux(p, y, limit=8.0), pack(p), GEAR_MASK, 1e-8, 5,
                     40, ref)
        assert n == stored[j]
        assert np.array_equal(ref[:n], logs[j, :n])
