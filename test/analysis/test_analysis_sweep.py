"""Bifurcation sweeps: serial == parallel, resume == uninterrupted, continuation semantics."""

import os
import subprocess
import sys

import numpy as np
import pytest

from gear_dyn_ros.analysis.explore.sweep import point_params, refine_exponents, SweepResult, sweep
from gear_dyn_ros.model import GearParams, Simulator

BASE = GearParams()
VALUES = np.linspace(1.2, 1.9, 12)
KW = dict(transient_periods=40, record_periods=24, progress=False)


def _same(a: SweepResult, b: SweepResult) -> bool:
    return (np.array_equal(a.d, b.d, equal_nan=True) and np.array_equal(a.v, b.v, equal_nan=True)
            and np.array_equal(a.count, b.count)
            and (a.lyap is None or np.array_equal(a.lyap, b.lyap, equal_nan=True)))


@pytest.mark.parametrize('mode,direction', [('continuation', 'up'), ('continuation', 'down'),
                                            ('fresh', 'up')])
def test_serial_and_parallel_give_identical_points(mode, direction):
    kw = dict(KW, mode=mode, direction=direction, segments=3, overlap=2, lyapunov=True)
    ser = sweep(BASE, 'omega_h', VALUES, parallel=False, **kw)
    par = sweep(BASE, 'omega_h', VALUES, parallel=True, **kw)
    assert _same(ser, par)
    assert np.all(ser.count >= 23) and np.all(np.isfinite(ser.d[:, :23]))
    assert np.all(np.isfinite(ser.lyap[:, 0]))


def test_fresh_point_equals_a_simulator_run():
    """A fresh-start sweep point is the Simulator's own run: same integrator, same points."""
    res = sweep(BASE, 'omega_h', VALUES[:2], mode='fresh', parallel=True, **KW)
    sim = Simulator(point_params(BASE, 'omega_h', VALUES[1]), sample_rate=0.0, events=False)
    sim.advance_periods(40)
    pts = sim.advance_periods(24).poincare.raw
    n = min(res.count[1], pts.shape[0])
    assert n >= 23
    np.testing.assert_allclose(res.d[1, :n], pts[:n, 7], rtol=1e-9, atol=1e-9)


def test_continuation_carries_the_state():
    """One segment from 1.2 up: point 2 starts where point 1 ended, not at rest."""
    vals = VALUES[:3]
    cont = sweep(BASE, 'omega_h', vals, mode='continuation', segments=1, **KW)
    fresh = sweep(BASE, 'omega_h', vals, mode='fresh', **KW)
    np.testing.assert_array_equal(cont.d[0], fresh.d[0])
    assert not np.array_equal(cont.d[1], fresh.d[1], equal_nan=True)


def test_interrupted_sweep_resumes_exactly(tmp_path):
    ckpt = str(tmp_path / 'sweep.checkpoint.npz')
    kw = dict(KW, segments=2, lyapunov=True, rounds=6)
    whole = sweep(BASE, 'omega_h', VALUES, **kw)
    with pytest.raises(KeyboardInterrupt):
        sweep(BASE, 'omega_h', VALUES, checkpoint=ckpt, stop_after_rounds=2, **kw)
    assert os.path.exists(ckpt)
    with pytest.raises(ValueError):       # a checkpoint of another configuration is refused
        sweep(BASE, 'omega_h', VALUES[:-1], checkpoint=ckpt, resume=True, **kw)
    resumed = sweep(BASE, 'omega_h', VALUES, checkpoint=ckpt, resume=True, **kw)
    assert _same(whole, resumed)
    assert not os.path.exists(ckpt)


def test_result_files_round_trip(tmp_path):
    res = sweep(BASE, 'half_backlash', [10e-6, 40e-6, 120e-6],
                **dict(KW, transient_periods=20, record_periods=10))
    res.save_npz(str(tmp_path / 'r.npz'))
    back = SweepResult.load_npz(str(tmp_path / 'r.npz'))
    assert _same(res, back) and back.name == 'half_backlash'
    res.save_csv(str(tmp_path / 'p.csv'), str(tmp_path / 'c.csv'))
    lines = (tmp_path / 'c.csv').read_text().splitlines()
    assert lines[0].startswith('half_backlash,class,period_n') and len(lines) == 4
    with pytest.raises(ValueError):
        sweep(BASE, 'pinion_mass', [1.0], **KW)
    assert point_params(BASE, 'load_coefficient', 2.0).lambda_e == pytest.approx(0.05)


def test_bifurcation_cli_writes_diagram_points_and_classes(tmp_path):
    out = tmp_path / 'bif'
    cmd = [sys.executable, '-c', 'import sys; from gear_dyn_ros.cli.bifurcation import '
           'main as m; sys.exit(m(sys.argv[1:]))',
           '--start', '0.9', '--stop', '1.1', '--step', '0.05', '--transient', '300',
           '--record', '30', '--lyapunov', '--out', str(out), '--name', 'w']
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert 'sweep omega_h [' in r.stderr            # progress bar on stderr
    for f in ('w.png', 'w.npz', 'w_points.csv', 'w_classes.csv'):
        assert (out / f).stat().st_size > 0
    rows = (out / 'w_classes.csv').read_text().splitlines()[1:]
    assert len(rows) == 5 and all(',1T,1,' in row for row in rows)


def test_refined_exponents_separate_chaos_from_order():
    res = sweep(BASE, 'omega_h', [1.0, 1.6], transient_periods=300, record_periods=24,
                lyapunov=True, progress=False, segments=2)
    assert res.period.tolist() == [1, 0]
    before = res.lyap.copy()
    assert refine_exponents(res, BASE, periods=300) == 1      # only the nonperiodic point
    np.testing.assert_array_equal(res.lyap[0], before[0])
    lam, err = res.lyap[1]
    assert lam > 0.02 and lam > 3 * err
    assert res.labels == ['1T', 'chaotic']
