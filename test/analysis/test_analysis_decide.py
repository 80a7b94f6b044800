"""Points run longer until they decide: the same classes however the sweep is run or tiled,
and 'undecided' (with its figures) through every consumer.

The strip is a fresh-start sweep across the chaotic / quasi-periodic band of the paper's
default point (omega_h 1.55-1.90), where the in-sweep exponent lies near zero."""

import copy
import math

import numpy as np
import pytest

from gear_dyn_ros.dynamics import classify as cl
from gear_dyn_ros.analysis.explore.decide import DECISION_FIELDS, evidence, reasons
from gear_dyn_ros.analysis.explore.sweep import decide_result, sweep
from gear_dyn_ros.analysis.explore.sweep_dask import sweep_on_dask
from gear_dyn_ros.analysis.explore.sweep_result import SweepResult
from gear_dyn_ros.analysis.explore.tiles import close_quietly, connect
from gear_dyn_ros.analysis.reproduce.settings import PAPER_BASE
from gear_dyn_ros.model import GearParams

BASE = GearParams().with_changes(**PAPER_BASE)
STRIP = np.round(1.55 + 0.025 * np.arange(15), 10)
KW = dict(transient_periods=300, record_periods=100, mode='fresh', lyapunov=True)
FIELDS = ('d', 'v', 'count', 'status', 'lyap', 'state_end')
pytestmark = pytest.mark.slow   # a Dask cluster and four decided sweeps of the strip


def _same(a: SweepResult, b: SweepResult) -> None:
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert set(a.decision) == set(b.decision) == set(DECISION_FIELDS)
    for f in DECISION_FIELDS:
        np.testing.assert_array_equal(a.decision[f], b.decision[f], err_msg=f)
    assert a.labels == b.labels


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """The strip: serial lanes, parallel lanes, Dask tiles of 4 and of 7 points."""
    out = {'serial': sweep(BASE, 'omega_h', STRIP, parallel=False, progress=False, decide=3,
                           **KW),
           'lanes': sweep(BASE, 'omega_h', STRIP, parallel=True, progress=False, decide=3,
                          **KW)}
    client, cluster = connect(None, workers=2)
    try:
        for per in (4, 7):
            out[f'dask{per}'] = sweep_on_dask(
                client, BASE, 'omega_h', STRIP, decide=3, per_tile=per,
                tiles_dir=str(tmp_path_factory.mktemp(f'tiles{per}')), **KW)
    finally:
        close_quietly(client, cluster)
    return out


def test_serial_lanes_and_any_tiling_decide_alike_bit_for_bit(runs):
    for key in ('lanes', 'dask4', 'dask7'):
        _same(runs['serial'], runs[key])


def test_ambiguous_points_ran_longer_and_decided_ones_kept_their_figures(runs):
    res = runs['serial']
    dec = res.decision
    assert np.any(dec['dec_rounds'] > 0)                 # the strip has points near zero
    assert int(dec['dec_rounds'].max()) <= 3
    kept = dec['dec_rounds'] == 0
    np.testing.assert_array_equal(dec['dec_lyap'][kept], res.lyap[kept])
    longer = ~kept
    assert np.all(dec['dec_periods'][longer] == 100 * 2 ** dec['dec_rounds'][longer])
    period, ratio, near = evidence(res.d, res.v, res.count)
    first = reasons(period, res.lyap, ratio, near, res.status)
    assert np.all((first != cl.DECIDED) == longer)         # longer exactly where ambiguous
    undecided = dec['dec_reason'] != cl.DECIDED
    assert [lab == cl.UNDECIDED for lab in res.labels] == undecided.tolist()
    assert np.all(dec['dec_rounds'][undecided] == 3)     # only after the whole budget


def test_an_exhausted_budget_reports_undecided_with_its_figures(runs, tmp_path):
    res = copy.deepcopy(runs['serial'])
    res.decision = None
    res.config = dict(res.config)
    decide_result(res, BASE, budget=0)                    # no longer runs: ambiguity stays
    und = res.undecided()
    assert und and res.config['decided']['undecided'] == len(und)
    assert res.labels.count(cl.UNDECIDED) == len(und)
    for u in und:
        assert u['reason'] in cl.AMBIGUITY.values() and u['rounds'] == 0
        assert math.isfinite(u['lyapunov_per_period']) and u['record_periods'] == 100
    path = tmp_path / 's.npz'
    res.save_npz(str(path))
    back = SweepResult.load_npz(str(path))
    assert back.labels == res.labels and back.undecided() == und
    res.save_csv(str(tmp_path / 'p.csv'), str(tmp_path / 'c.csv'))
    rows = (tmp_path / 'c.csv').read_text().splitlines()
    assert rows[0].endswith(',record_periods,ambiguity')
    assert sum(f',{cl.UNDECIDED},' in r for r in rows) == len(und)
    from gear_dyn_ros.analysis.plots import figures
    assert (tmp_path / 'b.png').exists() is False
    figures.bifurcation_figure(res, str(tmp_path / 'b.png'), 'undecided strip')
    assert (tmp_path / 'b.png').stat().st_size > 0
    from gear_dyn_ros.analysis.reproduce import report
    summary = report._summary(res)
    assert summary['classes'][cl.UNDECIDED] == len(und)
    assert summary['undecided'] == und
    md = report.markdown({'settings': {'step': 0.025, 'transient': 300, 'record': 100,
                                       'point_periods': 1, 'point_transient': 1,
                                       'lyapunov_periods': 1, 'refine_periods': 1},
                          'elapsed_s': 0.0, 'claims': [], 'figures': [],
                          'sweep_summary': {'strip': summary}})
    assert '## Undecided sweep points' in md
    assert md.count('| strip |') == len(und) + 1


def test_deciding_needs_the_exponent():
    from gear_dyn_ros.analysis.explore.errors import ExploreError
    with pytest.raises(ExploreError, match='lyapunov'):
        sweep(BASE, 'omega_h', [1.0], 10, 8, lyapunov=False, decide=2, progress=False)
