"""Condition indicators on gear signals with known answers (z1 = 8, z2 = 41, Table 1)."""

import math

import numpy as np
import pytest

from gear_dyn_ros.analysis.nvh import condition as cd
from gear_dyn_ros.analysis.nvh import orders as od

Z1, Z2 = 8, 41
SPR = 256                       # TSA samples per pinion revolution
FS = 51200.0
CRACK_TOOTH = 5


def _theta(n=SPR):
    return np.arange(n) * (2 * math.pi / n)


def _am_mesh(theta, m=(0.3, 0.2, 0.1), a=1.0):
    """Mesh tone of the pinion amplitude-modulated by its shaft orders 1..3."""
    env = 1.0 + sum(mn * np.cos((n + 1) * theta) for n, mn in enumerate(m))
    return a * env * np.cos(Z1 * theta)


def test_am_sidebands_sit_at_mesh_plus_minus_n_shaft_orders():
    m = (0.3, 0.2, 0.1)
    sb = cd.sideband_amplitudes(_am_mesh(_theta(), m), Z1, n=3)
    assert sb[0] == pytest.approx(1.0, abs=1e-12)
    for n, mn in enumerate(m, start=1):
        assert sb[n] == pytest.approx(mn / 2, abs=1e-12)
        assert sb[-n] == pytest.approx(mn / 2, abs=1e-12)
    x = _am_mesh(_theta(), (0.3, 0.0, 0.0))
    var = 0.5 + 2 * 0.15 ** 2 / 2
    assert cd.sideband_level_factor(x, Z1) == pytest.approx(0.3 / math.sqrt(var), rel=1e-12)


def test_sidebands_in_a_frequency_spectrum_of_a_running_pair():
    f_pinion = 100.0                                  # rev/s; mesh at 800 Hz
    t = np.arange(int(FS)) / FS                       # 1 s = 100 whole revolutions
    x = _am_mesh(2 * math.pi * f_pinion * t)
    amp = 2 * np.abs(np.fft.rfft(x)) / x.size
    freq = np.fft.rfftfreq(x.size, 1 / FS)
    sb = cd.spectrum_sidebands(freq, amp, Z1 * f_pinion, f_pinion, n=3)
    assert [round(sb[k], 9) for k in (-3, -2, -1, 0, 1, 2, 3)] == \
        [0.05, 0.1, 0.15, 1.0, 0.15, 0.1, 0.05]


def _tsa_orders(theta, spec):
    return sum(a * np.cos(k * theta + 0.1 * k) for k, a in spec.items())


def test_residual_and_difference_remove_exactly_their_orders():
    th = _theta()
    keep_res = {5: 0.2, 7: 0.3, 9: 0.25, 12: 0.05, 17: 0.1, 30: 0.02}
    mesh = {8: 1.0, 16: 0.4, 24: 0.1}
    shaft = {1: 0.5, 2: 0.2, 3: 0.1}
    x = 3.0 + _tsa_orders(th, {**keep_res, **mesh, **shaft})
    res = cd.residual_signal(x, Z1)
    assert np.max(np.abs(res - _tsa_orders(th, keep_res))) < 1e-12
    diff = cd.difference_signal(x, Z1)
    keep_diff = {k: a for k, a in keep_res.items() if k not in (7, 9, 15, 17, 23, 25)}
    assert np.max(np.abs(diff - _tsa_orders(th, keep_diff))) < 1e-12
    reg = cd.regular_signal(x, Z1)
    assert np.max(np.abs(reg + diff + 3.0 - x)) < 1e-12
    assert cd.regular_orders(Z1, SPR)[:8].tolist() == [1, 2, 3, 7, 8, 9, 15, 16]


def test_statistics_match_scipy_and_textbook_values():
    stats = pytest.importorskip('scipy.stats')
    x = np.random.default_rng(5).standard_normal(4096) ** 3
    assert cd.kurtosis(x) == pytest.approx(stats.kurtosis(x, fisher=True) + 3.0, rel=1e-10)
    assert cd.m6a(x) == pytest.approx(stats.moment(x, 6) / stats.moment(x, 2) ** 3, rel=1e-10)
    sine = np.sin(_theta(4096))
    assert cd.crest_factor(sine) == pytest.approx(math.sqrt(2), rel=1e-6)
    assert cd.kurtosis(sine) == pytest.approx(1.5, rel=1e-9)
    assert cd.rms(sine) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert cd.m6a(sine) == pytest.approx(2.5, rel=1e-9)      # m6/m2^3 = (5/16)/(1/8)
    # A pure mesh tone: peak-to-peak 2 over the single mesh amplitude 1.
    assert cd.fm0(np.cos(Z1 * _theta()), Z1) == pytest.approx(2.0, rel=1e-12)


def test_na4_normalises_by_the_run_history():
    rng = np.random.default_rng(2)
    healthy = [rng.standard_normal(SPR) for _ in range(5)]
    now = 3.0 * rng.standard_normal(SPR)
    assert cd.na4(now) == pytest.approx(cd.kurtosis(now), rel=1e-12)
    mean_var = np.mean([np.var(r) for r in healthy + [now]])
    expected = np.mean((now - now.mean()) ** 4) / mean_var ** 2
    assert cd.na4(now, healthy) == pytest.approx(expected, rel=1e-12)
    assert cd.na4(now, healthy) > 5 * cd.kurtosis(now)       # growth against the run's trend


def _cracked_run(severity, seed=0, revolutions=120, kind='stiffness'):
    """Pinion at 100 rev/s +-5 %, mesh tone, gear shaft orders, noise, and a localized fault on
    tooth CRACK_TOOTH, Gaussian in angle and a quarter tooth wide: a stiffness loss while it is
    in mesh ('stiffness': the mesh tone drops by the severity) or an impact pulse once per
    revolution ('pulse': amplitude = severity)."""
    f0 = 100.0
    t = np.arange(int(revolutions / f0 * FS)) / FS
    theta = 2 * math.pi * f0 * t + 0.05 * f0 / 3.0 * np.sin(2 * math.pi * 3.0 * t)
    pos = np.mod(theta, 2 * math.pi)
    centre = (CRACK_TOOTH + 0.5) * 2 * math.pi / Z1
    width = 0.25 * 2 * math.pi / Z1
    window = np.exp(-0.5 * ((pos - centre) / (width / 2.355)) ** 2)
    gear = theta * Z1 / Z2
    noise = np.random.default_rng(seed).standard_normal(t.size)
    loss = severity * window if kind == 'stiffness' else 0.0
    pulse = severity * window if kind == 'pulse' else 0.0
    x = ((1.0 - loss) * (np.cos(Z1 * theta) + 0.3 * np.cos(2 * Z1 * theta)) + pulse
         + 0.2 * np.cos(theta) + 0.4 * np.cos(gear + 0.2) + 0.1 * np.cos(Z2 * gear)
         + 0.2 * noise)
    return x, theta


@pytest.mark.parametrize('kind', ['stiffness', 'pulse'])
def test_crack_indicators_grow_with_severity_and_point_at_the_tooth(kind):
    sector = od.tooth_sector(CRACK_TOOTH, Z1, SPR)
    fm4, kurt, m6, na4 = [], [], [], []
    history = []
    for s in (0.0, 0.2, 0.35, 0.5, 0.8):
        x, theta = _cracked_run(s, kind=kind)
        avg = od.tsa(x, theta, SPR)
        ind = cd.indicators(avg, Z1, residual_history=history)
        diff = cd.difference_signal(avg, Z1)
        fm4.append(ind['fm4'])
        kurt.append(cd.kurtosis(diff))
        m6.append(ind['m6a'])
        na4.append(ind['na4'])
        history.append(cd.residual_signal(avg, Z1))
        if s >= 0.2:
            peak = int(np.argmax(np.abs(diff)))
            assert sector.start <= peak < sector.stop, (s, peak)
    assert 2.4 < fm4[0] < 3.6                              # healthy: Gaussian residue
    assert all(b > a for a, b in zip(fm4, fm4[1:])), fm4
    assert all(b > a for a, b in zip(m6, m6[1:])), m6
    assert fm4[-1] > 6.0
    assert kurt == fm4
    assert na4[-1] > na4[0]


def test_bad_inputs_get_clear_errors():
    with pytest.raises(ValueError, match='cannot hold order'):
        cd.difference_signal(np.zeros(16), Z2)
    with pytest.raises(ValueError, match='teeth'):
        cd.residual_signal(np.zeros(64), 1)
    with pytest.raises(ValueError, match='finite'):
        cd.fm0(np.full(64, np.nan), Z1)


def test_undefined_ratios_are_nan_not_healthy_looking_numbers():
    flat = np.full(SPR, 2.0)
    assert math.isnan(cd.kurtosis(flat)) and math.isnan(cd.m6a(flat))
    assert math.isnan(cd.crest_factor(np.zeros(SPR)))
    assert math.isnan(cd.fm0(np.cos(3 * _theta()), Z1))          # no mesh tone at all
    assert math.isnan(cd.na4(flat)) and math.isnan(cd.sideband_level_factor(flat, Z1))
    ind = cd.indicators(np.cos(Z1 * _theta()), Z1)               # difference signal ~ 0
    assert ind['fm0'] == pytest.approx(2.0)
