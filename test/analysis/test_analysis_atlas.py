"""Atlas: bad input refused up front; rows equal the serial sweep; outputs; the file layout."""

import json
import os

import numpy as np
import pytest

from gear_dyn_ros.cli import atlas as atlas_cli
from gear_dyn_ros.analysis.explore.atlas import (AtlasSpec, Axis, check_memory, REGIME_DOUBLE,
                                                 REGIME_SINGLE, run_tile)
from gear_dyn_ros.analysis.explore.tiles import SchedulerUnreachable, connect
from gear_dyn_ros.analysis.explore.sweep import point_params, sweep
from gear_dyn_ros.model import GearParams

BASE = GearParams()


@pytest.mark.parametrize('x,y,message', [
    ('omega_hh:0.5:1.5:4', 'f_m:0.05:0.2:3', 'omega_hh'),                 # unknown
    ('pinion_mass:0.5:1.5:4', 'f_m:0.05:0.2:3', 'read-only'),             # structural
    ('omega_h:0.5:1.5:0', 'f_m:0.05:0.2:3', 'empty range'),
    ('omega_h:1.5:0.5:4', 'f_m:0.05:0.2:3', 'inverted'),
    ('omega_h:0.5:1.5', 'f_m:0.05:0.2:3', 'name:start:stop:count'),
    ('omega_h:0.0:1.5:4', 'f_m:0.05:0.2:3', 'omega_h'),                   # outside bounds
    ('omega_h:0.5:1.5:4', 'omega_h:0.05:0.2:3', 'both'),
    ('omega_h:0.2:2.3:200000', 'f_m:0.02:0.3:200000', 'too many points for the memory'),
])
def test_bad_input_is_refused_before_any_work(tmp_path, capsys, x, y, message):
    out = tmp_path / 'a'
    code = atlas_cli.main(['--x', x, '--y', y, '--out', str(out), '--no-progress'])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()                  # nothing was started, nothing written


def test_unreachable_scheduler_fails_within_its_time_out(tmp_path, capsys):
    import socket
    import time
    with socket.socket() as s:                # a port nobody listens on
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(SchedulerUnreachable, match='within 2 s'):
        connect(f'tcp://127.0.0.1:{port}', timeout=2.0)
    assert time.monotonic() - t0 < 15.0
    code = atlas_cli.main(['--x', 'omega_h:0.5:1.5:4', '--y', 'f_m:0.05:0.2:3', '--scheduler',
                           f'tcp://127.0.0.1:{port}', '--timeout', '1', '--out',
                           str(tmp_path / 'a'), '--no-progress'])
    assert code == 2 and 'cannot reach the Dask scheduler' in capsys.readouterr().err
    assert not (tmp_path / 'a' / 'tiles').exists()


def test_memory_check_counts_the_section_points():
    spec = AtlasSpec(BASE, Axis('omega_h', 0.2, 2.3, 201), Axis('f_m', 0.02, 0.3, 101))
    check_memory(spec, available=10 * spec.memory_bytes())
    with pytest.raises(ValueError, match='too many points'):
        check_memory(spec, available=spec.memory_bytes())


@pytest.mark.parametrize('continuation', [True, False])
def test_a_row_of_the_atlas_is_the_serial_sweep(continuation):
    """Same points bit for bit as sweep() along x at the row's y value (lanes vs lanes of
    another batch; the sweep itself equals the scalar kernel, see test_model_lanes)."""
    spec = AtlasSpec(BASE, Axis('omega_h', 1.2, 1.7, 5), Axis('f_m', 0.05, 0.15, 3),
                     continuation, transient_periods=40, record_periods=20, lyapunov=True,
                     tile_rows=2, tile_cols=3)
    spec.check()
    tiles = [t for t in spec.tiles() if 1 in t.rows]
    row = {}
    for t in tiles:
        arrays = run_tile(t)
        r = t.rows.index(1)
        for k, c in enumerate(t.cols):
            row[c] = (arrays['d'][r, k], arrays['lyap'][r, k], arrays['count'][r, k])
    base_y = point_params(BASE, 'f_m', float(spec.y.values[1]))
    ref = sweep(base_y, 'omega_h', spec.x.values, 40, 20, segments=1, lyapunov=True,
                mode='continuation' if continuation else 'fresh', progress=False)
    for c in range(spec.x.count):
        d, lyap, count = row[c]
        assert count == ref.count[c]
        assert np.array_equal(d, ref.d[c], equal_nan=True)
        assert np.array_equal(lyap, ref.lyap[c], equal_nan=True)


def test_outputs_describe_themselves(tmp_path):
    out = tmp_path / 'at'
    code = atlas_cli.main(['--x', 'omega_h:0.6:1.6:6', '--y', 'lambda_e:0.3:1.2:3',
                           '-p', 'f_m:=0.03', '--transient', '60', '--record', '16',
                           '--lyapunov', '--workers', '1', '--out', str(out), '--no-progress'])
    assert code == 0
    side = json.loads((out / 'atlas.json').read_text())
    assert side['coordinates']['x']['name'] == 'omega_h'
    assert side['coordinates']['y']['values'] == pytest.approx([0.3, 0.75, 1.2])
    assert side['attributes']['parameters']['f_m'] == 0.03
    assert side['attributes']['software']['numba']
    z = np.load(out / 'atlas.npz')
    assert z['period'].shape == (3, 6) and z['D'].shape[:2] == (3, 6)
    assert np.all(z['max_mesh_force'] > 0) and np.all(z['housing_acc_rms'] > 0)
    # light load and large error amplitude: the teeth separate, and impact on both sides
    assert REGIME_SINGLE in z['impact_regime'] or REGIME_DOUBLE in z['impact_regime']
    lines = (out / 'atlas.csv').read_text().splitlines()
    assert lines[0].startswith('omega_h,lambda_e,label,period_n,lyapunov_per_period')
    assert len(lines) == 1 + 18
    for name in ('period', 'class', 'lyapunov', 'impact_regime', 'max_mesh_force',
                 'housing_acc_rms'):
        assert (out / f'atlas_{name}.png').stat().st_size > 5000
    assert len(os.listdir(out / 'tiles')) == 1
