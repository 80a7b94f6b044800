"""Analysis of the recorded fixtures equals the analysis of direct runs.

The fixtures are recorded with the real node by the recording tests' tooling
(test/fixtures/periodic_omega1.mcap at omega_h = 1, chaotic_omega1p6.mcap at omega_h = 1.6,
paper parameters otherwise).
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from gear_dyn_ros.analysis.run.analyze import analyze_arrays, recording_segments, simulate_arrays
from gear_dyn_ros.cli.analyze import main as analyze_main

FIXTURES = Path(os.environ.get('GEAR_DYN_FIXTURES',
                               Path(__file__).resolve().parents[1] / 'fixtures'))
CASES = {'periodic_omega1.mcap': '1T-periodic', 'chaotic_omega1p6.mcap': 'chaotic'}
KW = dict(transient_periods=300, lyapunov_periods=400, lyapunov_discard=20)


def _fixture(name):
    path = FIXTURES / name
    if not path.exists():
        pytest.skip(f'{path} not recorded yet (made by the recording fixtures)')
    return str(path)


@pytest.fixture(scope='module', params=sorted(CASES))
def pair(request):
    """(expected class, recorded analysis, direct-run analysis) for one fixture."""
    segs = recording_segments(_fixture(request.param))
    assert len(segs) == 1, 'the fixtures hold one constant-parameter segment'
    seg = segs[0]
    rec = analyze_arrays(seg, **KW)
    fs = seg.sample_rate
    assert fs and abs(fs * float(np.median(np.diff(seg.t))) - 1.0) < 1e-3
    direct = simulate_arrays(seg.params, float(seg.t[-1]) + 1e-9, sample_rate=fs)
    direct = direct.window(float(seg.t[0]) - 0.5 / fs, math.inf)
    direct.t_start = seg.t_start
    return CASES[request.param], rec, analyze_arrays(direct, **KW)


def test_recording_is_classified_as_expected(pair):
    want, rec, _ = pair
    assert rec['classification']['motion'] == want
    if want == 'chaotic':
        c = rec['classification']
        assert c['lyapunov_per_mesh_period'] > 3 * c['lyapunov_stderr']


def test_recording_analysis_equals_direct_run(pair):
    want, rec, direct = pair
    a, b = rec['classification'], direct['classification']
    assert a['motion'] == b['motion'] == want
    assert a['period_n'] == b['period_n']
    assert a['impact_regime'] == b['impact_regime']
    pa, pb = rec['poincare'], direct['poincare']
    n = min(len(pa['D_dimensionless']), len(pb['D_dimensionless']))
    assert n >= 32
    np.testing.assert_allclose(pa['D_dimensionless'][:n], pb['D_dimensionless'][:n],
                               rtol=1e-6, atol=1e-6)
    la = {round(x['ratio'], 6): x['amplitude'] for x in rec['spectrum']['lines'][:5]}
    lb = {round(x['ratio'], 6): x['amplitude'] for x in direct['spectrum']['lines'][:5]}
    if want != 'chaotic':
        assert la.keys() == lb.keys()
        top = max(lb.values())      # recorded stamps are ns-rounded: phase errors ~1e-5 rad
        for k in la:
            assert la[k] == pytest.approx(lb[k], rel=1e-4, abs=1e-4 * top)
    # Exponents: statistically equal (chaotic: within 4 combined standard errors).
    sa, sb = a['lyapunov_stderr'], b['lyapunov_stderr']
    assert abs(a['lyapunov_per_mesh_period'] - b['lyapunov_per_mesh_period']) <= \
        4 * math.hypot(sa, sb) + 1e-6
    assert rec['impacts']['counts']['drive_contact_loss'] == pytest.approx(
        direct['impacts']['counts']['drive_contact_loss'], abs=2)


def test_analyze_cli_on_a_recording(tmp_path):
    path = _fixture('periodic_omega1.mcap')
    assert analyze_main([path, '--lyapunov-periods', '100', '--out', str(tmp_path)]) == 0
    doc = json.loads((tmp_path / 'periodic_omega1_analysis.json').read_text())
    seg = doc['segments'][0]
    assert seg['classification']['motion'] == '1T-periodic'
    assert seg['spectrum']['aliased'] == (seg['spectrum']['samples_per_mesh_period'] < 4)
    assert (tmp_path / 'periodic_omega1_segment0.png').stat().st_size > 10000
