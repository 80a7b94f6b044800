"""Derived quantities against the paper's numbers and hand formulas; parameter validation."""

import math

import numpy as np
import pytest

from gear_dyn_ros.model import (derive, describe, f_m_from_torque, GearParams, pinion_torque,
                                static_equilibrium)
from gear_dyn_ros.model.params_file import load_gear_params, default_params_file


def test_paper_values():
    d = derive(GearParams())
    # Values quoted in the issue from Table 1 (computed by hand from eqs. 7 and 18).
    assert d.omega_n == pytest.approx(46396, rel=2e-5)
    assert d.m_e == pytest.approx(0.5528, rel=1e-4)
    assert d.c_m == pytest.approx(5038.5, rel=1e-4)
    # a2 is negative: the reason for the sign reading of the y rows.
    assert d.a[1] == pytest.approx(-0.442, abs=1e-3)


def test_hand_formulas():
    p = GearParams()
    d = derive(p)
    an, be, g1 = map(math.radians, (21.15, 35.0, 12.75))
    assert d.a[0] == pytest.approx(math.sin(an) * math.cos(g1)
                                   + math.cos(an) * math.sin(be) * math.sin(g1))
    assert d.a[5] == pytest.approx(math.cos(an) * math.cos(be))
    w2 = d.omega_n ** 2
    assert d.kbar[0] == pytest.approx(0.35e9 / (1.0 * w2))
    assert d.kbar[3] == pytest.approx(0.35e9 / (5.0 * w2))
    assert d.zeta_mj[1] == pytest.approx(d.c_m / (2 * 5.0 * d.omega_n))
    assert d.zeta_m == pytest.approx(d.c_m / (2 * d.m_e * d.omega_n))
    assert d.backlash_bar == pytest.approx(4.0)
    assert d.clearance_bar == pytest.approx([1.0] * 6)
    assert d.mesh_frequency_hz == pytest.approx(d.omega_n / (2 * math.pi))


def test_describe_lists_everything():
    text = describe(GearParams())
    for key in ('m_e', 'omega_n', 'c_m', 'a1', 'a6', 'zeta_m1', 'kbar_m2', 'kbar_x1',
                'zeta_z2', 'clearance_y2', 'backlash', 'pinion torque'):
        assert key in text


def test_torque_round_trip():
    p = GearParams(f_m=0.1)
    torque = pinion_torque(p)
    d = derive(p)
    assert torque == pytest.approx(0.1 * d.m_e * 10e-6 * d.omega_n ** 2 * 0.030)
    assert f_m_from_torque(p, torque) == pytest.approx(0.1)


def test_config_file_is_the_paper_set():
    assert load_gear_params(default_params_file()) == GearParams()


@pytest.mark.parametrize('change, word', [
    ({'omega_h': float('nan')}, 'finite'),
    ({'omega_h': 0.0}, 'outside'),
    ({'zeta': -0.1}, 'outside'),
    ({'epsilon': 1.0}, 'epsilon'),
    ({'f_m': 'heavy'}, 'number'),
    ({'bearing_half_clearance': [1e-5] * 5}, '6 values'),
    ({'force_sign': 'other'}, 'force_sign'),
    ({'steps_per_period': 4}, 'outside'),
    ({'no_such': 1.0}, 'unknown'),
])
def test_invalid_changes_are_rejected(change, word):
    with pytest.raises(ValueError, match=word):
        GearParams().with_changes(**change)


def test_static_equilibrium_balances_forces():
    p = GearParams(lambda_e=0.0, epsilon=0.0)
    y = static_equilibrium(p)
    d = derive(p)
    # Mesh row: a6 f(D) = f_m; pinion x row: kbar f(X1) = -a1 (m_e/m1) f(D).
    f_d = y[6] - d.backlash_bar
    assert d.a[5] * f_d == pytest.approx(p.f_m)
    f_x1 = y[0] + d.clearance_bar[0]
    assert d.kbar[0] * f_x1 == pytest.approx(-d.a[0] * d.me_mj[0] * f_d)
    assert np.all(y[7:14] == 0.0)
