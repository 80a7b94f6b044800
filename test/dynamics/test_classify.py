"""Motion classification of direct runs, the analyze CLI and the reproduction report."""

import json

import numba
import numpy as np
import pytest

from gear_dyn_ros.analysis.run.analyze import analyze_direct, public, simulate_arrays
from gear_dyn_ros.cli.analyze import main as analyze_main
from gear_dyn_ros.cli.reproduce import main as reproduce_main
from gear_dyn_ros.model import GearParams


# (figure, start of the paper's claim) -> verdict of `reproduce --quick` (see the test).
QUICK_VERDICTS = {
    ('2(a)', '1T-periodic for omega_h < 0.425'): 'yes',
    ('2(a)', 'jump phenomenon'): 'no',
    ('2(a)', '2T-periodic motion'): 'no',
    ('2(a)', 'nonperiodic motion from 1.15'): 'no',
    ('2(c)', '7T-periodic'): 'no',
    ('3', 'omega_h = 1:'): 'yes',
    ('4', 'omega_h = 1.6:'): 'yes',
    ('5', 'omega_h = 1.77:'): 'no',
    ('6', 'chaotic region narrows'): 'yes',
    ('7', 'heavy load, omega_h = 1.4'): 'no',
    ('8', 'light load, omega_h = 1.4'): 'yes',
    ('9', 'heavy load, omega_h = 1.8'): 'yes',
    ('10', 'light load, omega_h = 1.8'): 'yes',
    ('12', 'omega_h = 2.23, b = 10 um'): 'no',
    ('13-15', 'omega_h = 2.23'): 'no',
}


@pytest.fixture(scope='module')
def reports():
    out = {}
    for w in (1.0, 1.3, 1.6):
        out[w] = analyze_direct(GearParams(omega_h=w), periods=500, transient_periods=300,
                                lyapunov_periods=400)
    return out


def test_omega_1_is_1t_with_negative_exponent(reports):
    c = reports[1.0]['classification']
    assert c['motion'] == '1T-periodic' and c['period_n'] == 1
    assert c['consistent_with_spectrum']
    assert c['lyapunov_per_mesh_period'] + 3 * c['lyapunov_stderr'] < 0
    top = reports[1.0]['spectrum']['lines'][0]
    assert top['ratio'] == pytest.approx(1.0)
    assert top['frequency_hz'] == pytest.approx(reports[1.0]['mesh_frequency_hz'])
    assert reports[1.0]['poincare']['clusters'] == 1


def test_2t_orbit_shows_its_subharmonic(reports):
    rep = reports[1.3]
    assert rep['classification']['motion'] == '2T-periodic'
    check = rep['spectrum']['period_check']
    assert check['agrees'] and check['subharmonic_lines'][0]['j_over_n'] == '1/2'
    assert rep['poincare']['clusters'] == 2
    assert rep['spectrum']['n_periods'] % 2 == 0


def test_omega_1p6_is_chaotic(reports):
    c = reports[1.6]['classification']
    assert c['motion'] == 'chaotic'
    assert c['lyapunov_per_mesh_period'] > 3 * c['lyapunov_stderr']
    assert reports[1.6]['poincare']['period'] == 0
    assert reports[1.6]['lyapunov']['per_second'] > 0


def test_impact_statistics_follow_the_samples(reports):
    imp = reports[1.6]['impacts']
    sep = imp['separated_time_fraction'] > 0
    assert sep == (imp['counts']['drive_contact_loss'] > 0)
    assert imp['regime'].startswith('single') or imp['regime'].startswith('double')
    assert json.dumps(public(reports[1.6]))        # JSON-ready


def test_window_keeps_the_segment_consistent():
    run = simulate_arrays(GearParams(omega_h=1.0), 0.01)
    w = run.window(0.004, 0.008)
    assert w.t.min() >= 0.004 and w.t.max() < 0.008
    assert np.all((w.poincare_t >= 0.004) & (w.poincare_t < 0.008))
    assert w.positions.shape == (w.t.size, 7)


def test_analyze_cli_direct_writes_png_and_json(tmp_path, capsys):
    rc = analyze_main(['--direct', '-p', 'omega_h:=1.3', '--periods', '400', '--transient',
                       '300', '--lyapunov-periods', '200', '--out', str(tmp_path)])
    assert rc == 0
    doc = json.loads((tmp_path / 'direct_analysis.json').read_text())
    assert doc['segments'][0]['classification']['motion'] == '2T-periodic'
    assert (tmp_path / 'direct_segment0.png').stat().st_size > 10000
    assert '2T-periodic' in capsys.readouterr().out


@pytest.mark.slow          # the whole reproduction at the quick resolution
def test_reproduce_quick_writes_the_claims_table(tmp_path):
    """The claim-by-claim verdicts of the quick reproduction.

    On one numba thread: every quick sweep has 2 continuation segments (43 points, at least 16
    per segment, whatever the thread count), i.e. one block of lanes, so a second thread has
    nothing to do but wait at the end of each of ~10^4 parallel calls, and beside the other
    pytest-xdist worker it waits for a core each time (quick sweeps 4.5 s on one thread, 23 s on
    two with one core busy, same bits).  Threads do not change the numbers (blocks of lanes are
    independent; test_analysis_sweep checks serial == parallel).
    """
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        assert reproduce_main(['--quick', '--out', str(tmp_path), '--no-progress']) == 0
    finally:
        numba.set_num_threads(threads)
    doc = json.loads((tmp_path / 'reproduction.json').read_text())
    assert len(doc['claims']) >= 19
    assert {r['agree'] for r in doc['claims']} <= {'yes', 'no', 'n/a'}
    md = (tmp_path / 'reproduction.md').read_text()
    assert '| Fig. | Paper | This model | Agree | Evidence |' in md
    for f in doc['figures']:
        assert (tmp_path / f).stat().st_size > 10000
    assert any('fig02a' in f for f in doc['figures']) and len(doc['figures']) == 17
    fig4 = next(r for r in doc['claims'] if r['figure'] == '4')
    assert fig4['agree'] == 'yes'               # omega_h = 1.6 is chaotic in this model too
    # The verdicts that the quick grid shares with the full-resolution run, with margin (the
    # others -- the long 1T range, the periodic windows, the 2T -> 1T point, Fig. 11 -- hinge
    # on the grid step).  A change of any of these is a change of the model or the classifier.
    got = {(r['figure'], r['paper']): r['agree'] for r in doc['claims']}
    assert len(got) == len(doc['claims'])
    for (fig, start), want in QUICK_VERDICTS.items():
        hits = [v for (f, p), v in got.items() if f == fig and p.startswith(start)]
        assert hits == [want], (fig, start, hits)
