"""``analyze`` with a decision budget: an exponent that cannot decide is rerun longer; a run
whose section alone is ambiguous is 'undecided', with the reason and its figures."""

import math

from gear_dyn_ros.dynamics import classify as cl
from gear_dyn_ros.analysis.run.analyze import analyze_direct
from gear_dyn_ros.analysis.run.segments import _classification, decide_exponent
from gear_dyn_ros.model import GearParams

SPECTRAL = {'check': None, 'aliased': False}


def _section(period=0, ratio=1.0, residuals=(1.0,), tol=1e-3):
    return {'period': period, 'spread_ratio_late_early': ratio,
            'residuals': list(residuals), 'tolerance': tol}


def _lyap(lam, err, n=100):
    return {'per_mesh_period': lam, 'per_mesh_period_stderr': err, 'intervals': n}


def test_an_exponent_near_the_band_edge_is_rerun_until_it_decides():
    calls = []

    def rerun(periods):         # the error of a batch mean falls as 1/sqrt(length)
        calls.append(periods)
        return _lyap(0.02, 0.006 * math.sqrt(100 / periods), periods)

    lyap, rounds = decide_exponent(_section(), _lyap(0.02, 0.006), rerun, 100, 3)
    assert calls == [200, 400][:rounds] and rounds == 2      # 0.02 - 3 x 0.003 > 0.01
    c = _classification(_section(), lyap, SPECTRAL, 'no impact', 1e-3, 1e-6, 16, rounds)
    assert c['motion'] == cl.CHAOTIC and c['decision']['decided']
    assert c['decision']['exponent_reruns'] == 2 and c['decision']['lyapunov_intervals'] == 400


def test_the_budget_bounds_the_reruns_and_leaves_the_run_undecided():
    calls = []

    def rerun(periods):
        calls.append(periods)
        return _lyap(0.01, 0.004, periods)                  # never clears the edge

    lyap, rounds = decide_exponent(_section(), _lyap(0.01, 0.004), rerun, 1000, 3)
    assert calls == [2000, 4000, 8000] and rounds == 3
    c = _classification(_section(), lyap, SPECTRAL, 'no impact', 1e-3, 1e-6, 16, rounds)
    assert c['motion'] == cl.UNDECIDED and not c['decision']['decided']
    assert c['decision']['reason'] == cl.AMBIGUITY[cl.AMBIG_EXPONENT]
    assert c['lyapunov_per_mesh_period'] == 0.01 and c['lyapunov_stderr'] == 0.004


def test_without_a_budget_the_classification_is_the_plain_one():
    c = _classification(_section(ratio=0.5), _lyap(0.0, 1e-4), SPECTRAL, 'no impact',
                        1e-3, 1e-6, 16)
    assert c['motion'] == cl.UNRESOLVED and 'decision' not in c


def test_a_run_still_settling_is_undecided_not_unresolved():
    """From rest the section points still spiral in: the exponent is clearly negative, so it
    is not rerun, and the recording's section cannot be lengthened."""
    rep = analyze_direct(GearParams(omega_h=1.0), periods=70, transient_periods=0,
                         lyapunov_periods=150, lyapunov_discard=20, decide=3)
    c = rep['classification']
    assert rep['poincare']['period'] == 0
    assert c['motion'] == cl.UNDECIDED
    assert c['decision']['exponent_reruns'] == 0
    assert c['decision']['reason'] in (cl.AMBIGUITY[cl.AMBIG_SETTLING],
                                       cl.AMBIGUITY[cl.AMBIG_NEAR_PERIOD])
    assert rep['_plot']['label'] == cl.UNDECIDED
    from gear_dyn_ros.analysis.plots import figures
    assert c['decision']['reason'] in figures._headline(rep, 'settling')
    figures.plt.close(figures.draw_response(rep, 'settling'))


def test_a_periodic_run_decides_at_once():
    rep = analyze_direct(GearParams(omega_h=1.0), periods=400, lyapunov_periods=150,
                         lyapunov_discard=20, decide=3)
    c = rep['classification']
    assert c['motion'] == '1T-periodic' and c['decision']['decided']
    assert c['decision']['exponent_reruns'] == 0
