"""Each claim check of ``reproduce`` on crafted sweeps and point reports, on both sides.

A crafted "world" agrees with every claim of the paper; each test then changes the one thing
its claim looks at, just across the claim's criterion, and the verdict must flip.  The sweeps
are real :class:`SweepResult` objects whose section points carry the wanted classes (a cycle
of n points for nT, scattered points for chaos, a rotating circle for a torus), so the labels
come out of the same period detection and classifier as in a real run.
"""

import math

import numpy as np
import pytest

from gear_dyn_ros.dynamics import classify as cl
from gear_dyn_ros.analysis import reproduce as rp
from gear_dyn_ros.analysis.reproduce import claims, measures, report
from gear_dyn_ros.analysis.explore.sweep import SweepResult

STEP = 0.01
W = np.round(0.2 + STEP * np.arange(211), 10)           # 0.2 .. 2.3
M = 64                                                  # section points per sweep point
EXPONENT = {'chaotic': (0.1, 1e-3), 'quasi-periodic': (0.0, 1e-3),
            'unresolved': (-0.1, 1e-3)}


def _points(label: str, level: float, rng: np.random.Generator):
    k = np.arange(M)
    if cl.is_periodic(label):
        n = cl.period_of(label)
        j = (k % n) - 0.5 * (n - 1)                     # centred: the mean stays at level
        return level + 0.1 * j, -0.2 - 0.05 * j, (-0.1, 1e-3)
    if label == 'chaotic':
        return level + rng.uniform(-0.3, 0.3, M), rng.uniform(-0.5, 0.5, M), EXPONENT[label]
    ang = 2 * math.pi * 0.381966 * k                    # a torus: a circle, never closing
    return level + 0.2 * np.cos(ang), 0.2 * np.sin(ang), EXPONENT[label]


def crafted(labels, values=W, levels=None) -> SweepResult:
    """A sweep whose points carry ``labels`` (checked), mean section D = ``levels``."""
    rng = np.random.default_rng(7)
    n = len(values)
    d, v, lyap = np.empty((n, M)), np.empty((n, M)), np.empty((n, 2))
    for i, lab in enumerate(labels):
        level = 3.5 + 0.01 * values[i] if levels is None else levels[i]
        d[i], v[i], lyap[i] = _points(lab, level, rng)
    res = SweepResult('omega_h', np.asarray(values, float), d, v, np.full(n, M),
                      np.zeros(n, dtype=np.int64), lyap)
    assert res.labels == list(labels)
    return res


def _labels(ranges, default='1T', values=W):
    """Label per value: the first (lo, hi, label) range holding it, else ``default``."""
    out = []
    for w in values:
        out.append(next((lab for lo, hi, lab in ranges if lo - 1e-9 <= w < hi - 1e-9),
                        default))
    return out


# Fig. 2(a) as the paper describes it: 1T, 2T from 0.425, 1T from 0.8, chaos from 1.15 with a
# 7T window at 1.5-1.6, 2T at 2.0-2.05, then 1T to 2.3.
FIG2 = [(0.43, 0.8, '2T'), (1.15, 1.5, 'chaotic'), (1.5, 1.6, '7T'), (1.6, 2.0, 'chaotic'),
        (2.0, 2.05, '2T')]


def _fig2_levels(jump=0.3):
    return np.where(W >= 0.43 - 1e-9, 3.6 + jump, 3.6) + 1e-4 * W


def _point(motion, regime='single-sided impact', amplitude=0.5, separation=1e-7):
    return {'classification': {'motion': motion, 'lyapunov_per_mesh_period': 0.0,
                               'lyapunov_stderr': 0.0, 'impact_regime': regime},
            'spectrum': {'lines': [{'amplitude': amplitude}]},
            'impacts': {'max_separation_m': separation}}


def world():
    """Sweeps and point reports on which every claim of Section 3 holds."""
    fig2 = crafted(_labels(FIG2), levels=_fig2_levels())

    def chaos_from(lo):
        return crafted(_labels([(lo, 2.0, 'chaotic')]))
    sweeps = {'fig02_up': fig2, 'fig02_down': fig2,
              'fig06_zeta0.01': chaos_from(1.0), 'fig06_zeta0.04': chaos_from(1.1),
              'fig06_zeta0.12': crafted(['1T'] * W.size),
              'fig11_b10um': crafted(_labels([(1.2, 1.5, 'chaotic')])),
              'fig11_b80um': chaos_from(1.15), 'fig11_b120um': chaos_from(1.1)}
    points = {'fig03': _point('1T-periodic'), 'fig04': _point('chaotic'),
              'fig05': _point('6T-periodic'),
              'fig07': _point('1T-periodic', 'no impact', amplitude=0.1, separation=0.0),
              'fig08': _point('2T-periodic', amplitude=0.6), 'fig09': _point('1T-periodic'),
              'fig10': _point('chaotic'), 'fig12': _point('quasi-periodic'),
              'fig13': _point('quasi-periodic'), 'fig14': _point('chaotic'),
              'fig15': _point('chaotic')}
    return sweeps, points


@pytest.fixture(scope='module')
def agreeing():
    return world()


def _verdict(check, sweeps, points):
    model, agree = check(sweeps, points)
    assert isinstance(model, str) and model
    return agree


def test_the_crafted_world_agrees_with_every_claim(agreeing):
    rows = rp.evaluate(*agreeing)
    assert len(rows) == len(rp.CLAIMS) == 19
    assert [r['agree'] for r in rows] == ['yes'] * 19, [r for r in rows if r['agree'] != 'yes']
    assert [r['figure'] for r in rows] == [c.figure for c in rp.CLAIMS]
    assert {r['paper'] for r in rows} == {c.paper for c in rp.CLAIMS}


@pytest.mark.parametrize('bad,want', [(0, True), (1, True), (2, False)])
def test_1t_below_the_jump_needs_95_percent(agreeing, bad, want):
    ranges = FIG2 + [(0.2 + STEP * k, 0.2 + STEP * (k + 1), '2T') for k in range(bad)]
    f2 = crafted(_labels(ranges), levels=_fig2_levels())      # 22 points below 0.42
    assert _verdict(claims._one_t_below_jump, {'fig02_up': f2}, {}) is want


@pytest.mark.parametrize('jump,want', [(0.3, True), (0.06, True), (0.04, False),
                                       (0.0, False)])
def test_jump_must_stand_out_at_0425(agreeing, jump, want):
    f2 = crafted(_labels(FIG2), levels=_fig2_levels(jump))
    sw = {'fig02_up': f2, 'fig02_down': f2}
    assert _verdict(claims._jump_at_0425, sw, {}) is want


@pytest.mark.parametrize('upto,want', [(0.62, True), (0.61, False)])
def test_2t_range_needs_half_of_its_points(upto, want):
    # [0.425, 0.8) holds 37 points (0.43 .. 0.79): 2T on 19 of them is half, on 18 not.
    f2 = crafted(_labels([(0.43, upto, '2T')]))
    assert _verdict(claims._two_t_range, {'fig02_up': f2}, {}) is want


@pytest.mark.parametrize('onset,want', [(1.15, True), (1.1, True), (1.09, False),
                                        (1.25, True), (1.26, False)])
def test_long_1t_range_then_chaos_from_1p15(onset, want):
    f2 = crafted(_labels([(onset, 1.5, 'chaotic')]))
    assert _verdict(claims._long_one_t_then_chaos, {'fig02_up': f2}, {}) is want


def test_long_1t_range_needs_80_percent_1t():
    f2 = crafted(_labels([(0.8, 0.88, '2T'), (1.15, 1.5, 'chaotic')]))       # 8 of 35
    assert _verdict(claims._long_one_t_then_chaos, {'fig02_up': f2}, {}) is False


@pytest.mark.parametrize('kind,upto,want', [
    ('chaotic', 1.33, True), ('chaotic', 1.32, False),
    ('quasi-periodic', 1.33, True), ('unresolved', 1.5, False)])
def test_nonperiodic_up_to_1p5(kind, upto, want):
    # [1.15, 1.5) holds 35 points: 18 nonperiodic is half; 'unresolved' does not count.
    f2 = crafted(_labels([(1.15, upto, kind)]))
    assert _verdict(claims._nonperiodic_to_1p5, {'fig02_up': f2}, {}) is want


@pytest.mark.parametrize('width,want', [(3, True), (2, False)])
def test_periodic_windows_need_three_consecutive_points(width, want):
    window = (1.5, 1.5 + STEP * width, '3T')
    f2 = crafted(_labels([(1.15, 1.5, 'chaotic'), window,
                          (1.5 + STEP * width, 2.05, 'chaotic')]))
    assert _verdict(claims._periodic_windows, {'fig02_up': f2}, {}) is want


def test_periodic_windows_need_chaos_around_them():
    f2 = crafted(_labels([(1.5, 1.6, '3T')]))
    assert _verdict(claims._periodic_windows, {'fig02_up': f2}, {}) is False


@pytest.mark.parametrize('count,want', [(3, True), (2, False)])
def test_7t_needs_three_points(count, want):
    f2 = crafted(_labels([(1.6, 1.6 + STEP * count, '7T'), (1.4, 1.6, 'chaotic')]))
    assert _verdict(claims._seven_t, {'fig02_up': f2}, {}) is want


@pytest.mark.parametrize('at,want', [(2.05, True), (2.08, True), (2.09, False),
                                     (2.03, True), (2.02, False)])
def test_2t_gives_way_to_1t_at_2p05(at, want):
    # The transition is midway between the last 2T (at - 0.01) and the first 1T (at); it
    # must lie within 0.03 of 2.05.
    f2 = crafted(_labels([(1.9, at, '2T')]))
    assert _verdict(claims._two_t_to_one_t, {'fig02_up': f2}, {}) is want


def test_2t_to_1t_needs_90_percent_1t_above():
    f2 = crafted(_labels([(1.9, 2.05, '2T'), (2.1, 2.13, 'chaotic')]))    # 3 of 26 above
    assert _verdict(claims._two_t_to_one_t, {'fig02_up': f2}, {}) is False


@pytest.mark.parametrize('key,want', [('fig03', '1T-periodic'), ('fig04', 'chaotic'),
                                      ('fig05', '6T-periodic'), ('fig09', '1T-periodic'),
                                      ('fig10', 'chaotic'), ('fig12', 'quasi-periodic')])
def test_single_point_claims(agreeing, key, want):
    claim = next(c for c in rp.CLAIMS if c.figure == key[3:].lstrip('0'))
    _, points = agreeing
    assert _verdict(claim.check, {}, points) is True
    for other in ('1T-periodic', '2T-periodic', 'chaotic', 'quasi-periodic', 'unresolved'):
        if other != want:
            assert _verdict(claim.check, {}, {**points, key: _point(other)}) is False


def _width_sweeps(widths, keys, agreeing):
    sweeps = dict(agreeing[0])
    for key, (lo, hi) in zip(keys, widths):
        sweeps[key] = crafted(_labels([(lo, hi, 'chaotic')]))
    return sweeps


ZETA = ('fig06_zeta0.01', 'fig06_zeta0.04', 'fig02_up', 'fig06_zeta0.12')
BACKLASH = ('fig11_b10um', 'fig02_up', 'fig11_b80um', 'fig11_b120um')


@pytest.mark.parametrize('ranges,want', [
    (((1.0, 2.0), (1.1, 2.0), (1.2, 2.0), (1.3, 1.3)), True),
    (((1.0, 2.0), (1.1, 2.0), (1.1, 2.0), (1.3, 2.0)), True),      # equal widths are allowed
    (((1.0, 2.0), (1.1, 2.0), (1.2, 2.0), (1.19, 2.0)), False),    # one step wider at 0.12
    (((1.2, 2.0), (1.2, 2.0), (1.2, 2.0), (1.2, 2.0)), False),     # no narrowing at all
])
def test_chaos_narrows_as_zeta_grows(agreeing, ranges, want):
    sweeps = _width_sweeps(ranges, ZETA, agreeing)
    assert _verdict(claims._chaos_narrows_with_zeta, sweeps, {}) is want


@pytest.mark.parametrize('ranges,want', [
    (((1.3, 2.0), (1.2, 2.0), (1.1, 2.0), (1.0, 2.0)), True),
    (((1.3, 2.0), (1.2, 2.0), (1.21, 2.0), (1.0, 2.0)), False),
    (((1.2, 2.0), (1.2, 2.0), (1.2, 2.0), (1.2, 2.0)), False),
])
def test_chaos_expands_with_backlash(agreeing, ranges, want):
    sweeps = _width_sweeps(ranges, BACKLASH, agreeing)
    assert _verdict(claims._chaos_grows_with_backlash, sweeps, {}) is want


def test_chaotic_width_counts_only_chaotic_points():
    res = crafted(_labels([(1.0, 1.1, 'chaotic'), (1.1, 1.3, 'quasi-periodic')]))
    assert measures._width(res) == pytest.approx(10 * STEP)


@pytest.mark.parametrize('motion,regime,want', [
    ('1T-periodic', 'no impact', True), ('1T-periodic', 'single-sided impact', False),
    ('2T-periodic', 'no impact', False), ('1T-periodic', 'double-sided impact', False)])
def test_heavy_load_at_1p4_is_1t_without_impact(agreeing, motion, regime, want):
    _, points = agreeing
    pts = {**points, 'fig07': _point(motion, regime, separation=0.0)}
    assert _verdict(claims._heavy_1p4_no_impact, {}, pts) is want


@pytest.mark.parametrize('regime,light,want', [
    ('single-sided impact', 0.6, True), ('double-sided impact', 0.6, True),
    ('no impact', 0.6, False), ('single-sided impact', 0.1, False)])
def test_light_load_at_1p4_impacts_with_a_larger_spectrum(agreeing, regime, light, want):
    _, points = agreeing
    pts = {**points, 'fig08': _point('2T-periodic', regime, amplitude=light)}
    assert _verdict(claims._light_1p4_impacts_louder, {}, pts) is want


@pytest.mark.parametrize('seq,want', [
    (('quasi-periodic', 'quasi-periodic', 'chaotic', 'chaotic'), True),
    (('quasi-periodic', '1T-periodic', '1T-periodic', 'chaotic'), True),
    (('1T-periodic', 'quasi-periodic', 'chaotic', 'chaotic'), False),
    (('quasi-periodic', 'chaotic', 'chaotic', 'quasi-periodic'), False)])
def test_quasi_periodic_to_chaos_as_backlash_grows(agreeing, seq, want):
    _, points = agreeing
    pts = dict(points)
    for key, motion in zip(('fig12', 'fig13', 'fig14', 'fig15'), seq):
        pts[key] = _point(motion)
    assert _verdict(claims._quasi_to_chaos_with_backlash, {}, pts) is want


def test_markdown_counts_the_agreeing_claims(agreeing):
    sweeps, points = agreeing
    rows = rp.evaluate(sweeps, {**points, 'fig05': _point('chaotic')})
    result = {'settings': rp.QUICK.__dict__, 'claims': rows, 'elapsed_s': 1.0,
              'sweep_summary': {k: report._summary(v) for k, v in sweeps.items()}, 'figures': []}
    md = rp.markdown(result)
    assert '18 of 19 claims agree.' in md
    assert '| 5 | omega_h = 1.77: 6T-periodic | chaotic' in md
