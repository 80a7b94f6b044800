"""The classification on either side of each threshold, and every branch of it.

Each case sits just inside and just outside one threshold of ``analysis/classify.py``, so that
moving a threshold, flipping a comparison or dropping a branch fails a test.
"""

import math

import numpy as np
import pytest

from gear_dyn_ros.dynamics import classify as cl
from gear_dyn_ros.analysis.run.analyze import _classification, _impacts, analyze_direct, RunArrays
from gear_dyn_ros.dynamics.poincare import detect_periods
from gear_dyn_ros.analysis.explore.sweep import SweepResult
from gear_dyn_ros.model import GearParams

IN, OUT = 0.999, 1.001          # just inside / just outside a threshold
SMALL_ERR = 1e-4                # SIGMA * SMALL_ERR < LYAP_CHAOS: the absolute threshold rules


def test_thresholds_have_their_documented_values():
    assert cl.LYAP_CHAOS == 0.01 and cl.SIGMA == 3.0 and cl.SETTLING_RATIO == 0.8
    assert cl.SPECTRUM_LATTICE_FRACTION == 0.999 and cl.MIN_SAMPLES_PER_PERIOD == 4.0
    assert (cl.STATUS_OK, cl.STATUS_DIVERGED) == (0, 1)


@pytest.mark.parametrize('factor,want', [(OUT, 'chaotic'), (IN, 'quasi-periodic'),
                                         (1.0, 'quasi-periodic')])
def test_chaos_needs_the_absolute_threshold(factor, want):
    assert cl.motion(0, factor * cl.LYAP_CHAOS, SMALL_ERR) == want


@pytest.mark.parametrize('factor,want', [(OUT, 'chaotic'), (IN, 'quasi-periodic')])
def test_chaos_needs_sigma_standard_errors(factor, want):
    err = 0.02                              # SIGMA * err = 0.06 > LYAP_CHAOS
    assert cl.motion(0, factor * cl.SIGMA * err, err) == want


@pytest.mark.parametrize('err', [SMALL_ERR, 0.02])
@pytest.mark.parametrize('factor,want', [(OUT, 'unresolved'), (IN, 'quasi-periodic'),
                                         (1.0, 'quasi-periodic')])
def test_a_clearly_negative_exponent_without_period_is_unresolved(err, factor, want):
    band = max(cl.LYAP_CHAOS, cl.SIGMA * err)
    assert cl.exponent_band(err) == band
    assert cl.motion(0, -factor * band, err) == want


@pytest.mark.parametrize('factor,want', [(IN, 'unresolved'), (OUT, 'quasi-periodic'),
                                         (1.0, 'quasi-periodic')])
def test_contracting_section_points_are_not_a_torus(factor, want):
    assert cl.motion(0, 0.0, SMALL_ERR, factor * cl.SETTLING_RATIO) == want


def test_no_exponent_no_error_no_period_and_divergence():
    assert cl.motion(0) == 'nonperiodic'
    assert cl.motion(0, math.nan, 0.01) == 'nonperiodic'
    assert cl.motion(0, 0.0, SMALL_ERR, math.nan) == 'quasi-periodic'     # no spread judgement
    assert cl.motion(0, OUT * cl.LYAP_CHAOS, math.nan) == 'chaotic'        # error unknown
    assert cl.motion(0, IN * cl.LYAP_CHAOS, math.nan) == 'quasi-periodic'
    assert cl.motion(3, 1.0, SMALL_ERR) == '3T'             # the section's period wins
    assert cl.motion(-1, 0.0, SMALL_ERR) == 'diverged'      # no finite point
    assert cl.motion(1, 0.0, SMALL_ERR, status=cl.STATUS_DIVERGED) == 'diverged'


def test_labels_and_their_wording():
    assert cl.long_label('2T') == '2T-periodic' and cl.long_label('chaotic') == 'chaotic'
    assert cl.long_label('2T-periodic') == '2T-periodic'
    assert [cl.is_periodic(x) for x in ('12T', '1T-periodic', 'quasi-periodic', 'unresolved',
                                        'nonperiodic', 'diverged')] == [True, True] + [False] * 4
    assert cl.period_of('12T') == 12 and cl.period_of('6T-periodic') == 6
    assert cl.period_of('chaotic') == 0


def test_label_points_is_motion_per_point():
    period = np.array([0, 0, 0, 0, 2, -1, 1])
    lyap = np.array([[0.05, 1e-3], [0.0, 1e-3], [-0.05, 1e-3], [0.0, 1e-3], [0.3, 1e-3],
                     [0.0, 1e-3], [0.0, 1e-3]])
    ratio = np.array([1.0, 1.0, 1.0, 0.5, 1.0, 1.0, 1.0])
    status = np.array([0, 0, 0, 0, 0, 0, cl.STATUS_DIVERGED])
    assert cl.label_points(period, lyap, status, ratio) == [
        'chaotic', 'quasi-periodic', 'unresolved', 'unresolved', '2T', 'diverged', 'diverged']
    assert cl.label_points(period[:2], None, status[:2]) == ['nonperiodic'] * 2


def _spiral(m, rate):
    k = np.arange(m)
    z = np.exp((-rate + 2j * math.pi * 0.381966) * k)
    return 3.5 + 0.1 * z.real, -0.2 + 0.1 * z.imag


def test_spread_ratio_of_settling_and_of_stationary_points():
    d, v = _spiral(64, 0.0)                         # a torus: the halves have equal spread
    assert cl.spread_ratio(d, v) == pytest.approx(1.0, abs=0.05)
    d, v = _spiral(64, 0.02)                        # contracting by e^-0.64 over 32 points
    assert cl.spread_ratio(d, v) == pytest.approx(math.exp(-0.02 * 32), rel=0.1)
    assert cl.is_settling(cl.spread_ratio(d, v)) and not cl.is_settling(math.nan)
    assert math.isnan(cl.spread_ratio(d[:7], v[:7]))        # earlier half < 4 points
    assert math.isnan(cl.spread_ratio(np.ones(16), np.ones(16)))     # no spread to compare


def test_spread_ratio_rows_respect_their_counts():
    d1, v1 = _spiral(40, 0.02)
    d = np.full((2, 64), np.nan)
    v = np.full((2, 64), np.nan)
    d[0, :40], v[0, :40] = d1, v1
    d[1], v[1] = _spiral(64, 0.0)
    got = cl.spread_ratio(d, v, np.array([40, 64]))
    assert got[0] == pytest.approx(cl.spread_ratio(d1, v1))
    assert got[1] == pytest.approx(cl.spread_ratio(d[1], v[1]))
    res = SweepResult('omega_h', np.array([1.0, 1.1]), d, v, np.array([40, 64]),
                      np.zeros(2, dtype=int), np.array([[0.0, 1e-3], [0.0, 1e-3]]))
    np.testing.assert_array_equal(res.spread_ratio, got)
    assert detect_periods(d, v).tolist() == [0, 0]
    assert res.labels == ['unresolved', 'quasi-periodic']


@pytest.mark.parametrize('counts,separated,want', [
    ({}, False, 'no impact'),
    ({'back_release': 3, 'bearing_contact': 9}, False, 'no impact'),
    ({}, True, 'single-sided impact'),
    ({'drive_contact_loss': 1}, False, 'single-sided impact'),
    ({'drive_impact': 1}, False, 'single-sided impact'),
    ({'back_impact': 1}, False, 'double-sided impact'),
    ({'back_impact': 1, 'drive_impact': 5}, True, 'double-sided impact'),
])
def test_impact_regime(counts, separated, want):
    assert cl.impact_regime(counts, separated) == want
    assert want in cl.REGIMES and cl.REGIME_MEANING[want]


@pytest.mark.parametrize('period,check,aliased,chaotic,want', [
    (2, {'agrees': True}, False, False, True),
    (2, {'agrees': False}, False, False, False),
    (2, {'agrees': True}, False, True, False),      # a section period against a chaotic exponent
    (2, None, True, False, None),                   # aliased: the spectrum cannot tell
    (0, None, False, False, True),
    (0, None, True, False, None),
])
def test_spectrum_consistency(period, check, aliased, chaotic, want):
    assert cl.spectrum_consistency(period, check, aliased, chaotic) is want


def _section(period, ratio):
    return {'period': period, 'spread_ratio_late_early': ratio}


def _lyap(lam, err):
    return {'per_mesh_period': lam, 'per_mesh_period_stderr': err}


@pytest.mark.parametrize('period,lyap,ratio,want', [
    (0, _lyap(0.0, SMALL_ERR), 1.0, 'quasi-periodic'),
    (0, _lyap(0.0, SMALL_ERR), 0.5, 'unresolved'),
    (0, _lyap(-0.1, SMALL_ERR), 1.0, 'unresolved'),
    (0, _lyap(0.1, SMALL_ERR), 1.0, 'chaotic'),
    (0, None, 1.0, 'nonperiodic'),
    (3, _lyap(-0.1, SMALL_ERR), 1.0, '3T-periodic'),
    (-1, None, math.nan, 'nonperiodic'),
])
def test_report_classification_branches(period, lyap, ratio, want):
    spectral = {'check': None, 'aliased': False}
    c = _classification(_section(period, ratio), lyap, spectral, 'no impact', 1e-3, 1e-6, 16)
    assert c['motion'] == want
    assert c['period_n'] == (period if period > 0 else None)
    assert c['thresholds']['lyapunov_chaos_per_period'] == cl.LYAP_CHAOS
    assert c['thresholds']['settling_spread_ratio'] == cl.SETTLING_RATIO


def test_a_run_without_its_transient_is_unresolved():
    """From rest at omega_h = 1 the section points still spiral in: no period, a negative
    exponent and a contracting spread, so neither 1T nor quasi-periodic."""
    rep = analyze_direct(GearParams(omega_h=1.0), periods=70, transient_periods=0,
                         lyapunov_periods=150, lyapunov_discard=20)
    c = rep['classification']
    assert rep['poincare']['period'] == 0
    assert c['motion'] == 'unresolved'
    assert c['lyapunov_per_mesh_period'] < -cl.exponent_band(c['lyapunov_stderr'])
    assert rep['poincare']['spread_ratio_late_early'] < cl.SETTLING_RATIO


def test_a_chaotic_run_without_an_exponent_is_nonperiodic():
    rep = analyze_direct(GearParams(omega_h=1.6), periods=400, lyapunov_periods=0)
    c = rep['classification']
    assert c['motion'] == 'nonperiodic' and c['period_n'] is None
    assert math.isnan(c['lyapunov_per_mesh_period']) and rep['lyapunov'] is None


def _contact_run(delta, kinds=(), channels=()):
    n = delta.size
    t = np.arange(n) * 1e-5
    return RunArrays(params=GearParams(), t=t, delta=delta, delta_dot=np.zeros(n),
                     positions=None, velocities=None, poincare_t=np.zeros(0),
                     poincare_delta=np.zeros(0), poincare_delta_dot=np.zeros(0),
                     event_t=t[:len(kinds)], event_kind=np.array(kinds, dtype=object),
                     event_channel=np.array(channels, dtype=object),
                     event_velocity=np.ones(len(kinds)))


@pytest.mark.parametrize('dip,kinds,channels,want', [
    (0.0, (), (), 'no impact'),
    (1.01, (), (), 'no impact'),                    # delta stays just above b
    (0.99, (), (), 'single-sided impact'),          # a sample below b, no event
    (0.0, ('drive_contact_loss',), ('mesh',), 'single-sided impact'),
    (0.0, ('bearing_contact',), ('pinion_x',), 'no impact'),
    (0.0, ('back_impact',), ('pinion_x',), 'no impact'),        # not a mesh event
    (0.0, ('back_impact',), ('mesh',), 'double-sided impact'),
])
def test_the_report_regime_reads_the_samples_and_the_mesh_events(dip, kinds, channels, want):
    b = GearParams().half_backlash
    delta = np.full(100, 2.0 * b)
    if dip:
        delta[50] = dip * b
    imp = _impacts(_contact_run(delta, kinds, channels), 10.0, b)
    assert imp['regime'] == want
    assert imp['regime_meaning'] == cl.REGIME_MEANING[want]
