"""1-D sweeps as tiles on Dask: byte-identical to the serial sweep, tiles reused on resume.

The cluster is the embedded LocalCluster of atlas_dask (worker processes on 127.0.0.1)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from gear_dyn_ros.analysis.explore.tiles import connect, tile_path
from gear_dyn_ros.analysis.explore.sweep import sweep
from gear_dyn_ros.analysis.explore.sweep_dask import sweep_on_dask
from gear_dyn_ros.model import GearParams

pytestmark = pytest.mark.slow   # a Dask cluster, five sweeps and two bifurcation runs
FIELDS = ('d', 'v', 'count', 'status', 'lyap', 'state_end')
# Jumps, impacts and a chaotic window: the continuation carries real history between points.
VALUES = np.linspace(0.6, 1.7, 45)
KW = dict(transient_periods=40, record_periods=12, lyapunov=True)


@pytest.fixture(scope='module')
def client():
    client, cluster = connect(None, workers=2)
    assert all(addr.startswith('tcp://127.0.0.1:')
               for addr in [client.scheduler.address, *client.scheduler_info()['workers']])
    yield client
    client.close()
    cluster.close()


def _csv(res, tmp_path, tag):
    pts, cls = tmp_path / f'{tag}_points.csv', tmp_path / f'{tag}_classes.csv'
    res.save_csv(str(pts), str(cls))
    return pts.read_bytes() + cls.read_bytes()


@pytest.mark.parametrize('mode, direction, overlap', [('continuation', 'up', 0),
                                                      ('continuation', 'down', 3),
                                                      ('fresh', 'up', 0)])
def test_tiles_give_the_serial_sweep_bit_for_bit(client, tmp_path, mode, direction, overlap):
    base = GearParams()
    ser = sweep(base, 'omega_h', VALUES, mode=mode, direction=direction, segments=7,
                overlap=overlap, parallel=False, progress=False, **KW)
    # 7 segments in tiles of 2 (a short last tile); fresh: 45 points in tiles of 2
    tiled = sweep_on_dask(client, base, 'omega_h', VALUES, mode=mode, direction=direction,
                          segments=7, overlap=overlap, tiles_dir=str(tmp_path / 'tiles'),
                          per_tile=2, **KW)
    for f in FIELDS:
        assert np.array_equal(getattr(ser, f), getattr(tiled, f), equal_nan=True), f
    assert ser.config == tiled.config
    assert _csv(ser, tmp_path, 'serial') == _csv(tiled, tmp_path, 'tiled')
    assert len(set(tiled.labels)) > 1 if mode == 'continuation' else True
    assert np.all(tiled.count > 0)


def test_resume_reuses_the_tiles_written(client, tmp_path):
    base = GearParams()
    tiles = str(tmp_path / 'tiles')
    kw = dict(segments=6, tiles_dir=tiles, per_tile=2, **KW)
    first = sweep_on_dask(client, base, 'omega_h', VALUES, **kw)
    os.remove(tile_path(tiles, 1))                      # as if the client died before it
    seen = []
    again = sweep_on_dask(client, base, 'omega_h', VALUES, resume=True,
                          on_points=lambda done, reused: seen.append((done, reused)), **kw)
    assert seen[-1][0] == VALUES.size
    assert 0 < seen[-1][1] < VALUES.size                # two tiles reused, one recomputed
    for f in FIELDS:
        assert np.array_equal(getattr(first, f), getattr(again, f), equal_nan=True), f
    # another configuration does not reuse them
    seen.clear()
    sweep_on_dask(client, base, 'omega_h', VALUES, resume=True,
                  on_points=lambda done, reused: seen.append((done, reused)),
                  **{**kw, 'record_periods': 13})
    assert seen[-1][1] == 0


def test_bifurcation_cli_on_workers_writes_the_serial_files(tmp_path):
    common = ['--start', '0.9', '--stop', '1.3', '--step', '0.02', '--transient', '30',
              '--record', '10', '--segments', '3', '--no-progress', '--format', 'csv']

    def run(out, *extra):
        r = subprocess.run([sys.executable, '-c',
                            'import sys; from gear_dyn_ros.cli.bifurcation import '
                            'main as m; sys.exit(m(sys.argv[1:]))',
                            *common, '--out', str(out), *extra],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        return {n: (out / n).read_bytes() for n in sorted(os.listdir(out)) if n.endswith('.csv')}

    serial = run(tmp_path / 'serial', '--serial')
    tiled = run(tmp_path / 'tiled', '--workers', '2')
    assert serial and serial == tiled
    assert os.listdir(tmp_path / 'tiled' / 'omega_h_sweep_tiles')
