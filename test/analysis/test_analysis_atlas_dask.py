"""Atlas on a real Dask cluster: external scheduler + 2 workers, a killed worker, a killed
client resumed; the CSV is byte-identical to the embedded cluster's in every case."""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow   # four atlas runs and a dask cluster

DASK = os.path.join(os.path.dirname(sys.executable), 'dask')
# 8 rows, one tile per row; each tile takes a good fraction of a second, so kills land mid-run.
GRID = ['--x', 'omega_h:1.0:1.7:16', '--y', 'f_m:0.05:0.2:8', '--transient', '250',
        '--record', '24', '--lyapunov', '--no-progress']


def _atlas(out, *extra, wait=True):
    cmd = [sys.executable, '-m', 'gear_dyn_ros.cli.atlas', *GRID, '--out', str(out),
           *extra]
    if not wait:
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _kill(proc: subprocess.Popen) -> None:
    """SIGKILL a process this test started, with its children (its own session)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def _wait_for_tiles(tiles_dir, n, proc, timeout=300.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if os.path.isdir(tiles_dir) and sum(
                f.endswith('.npz') and '.tmp' not in f for f in os.listdir(tiles_dir)) >= n:
            return
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ''
        time.sleep(0.05)
    raise AssertionError(f'no {n} tile(s) in {tiles_dir} after {timeout} s')


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """The atlas by the embedded LocalCluster (default tiles: all 8 rows in one tile)."""
    out = tmp_path_factory.mktemp('embedded')
    _atlas(out, '--workers', '2')
    return (out / 'atlas.csv').read_bytes()


@pytest.fixture
def cluster():
    """A real `dask scheduler` and two `dask worker` processes on loopback."""
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs = [subprocess.Popen([DASK, 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                               '--no-dashboard'], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    workers = []
    for _ in range(2):
        workers.append(subprocess.Popen(
            [DASK, 'worker', address, '--nthreads', '1', '--host', '127.0.0.1', '--no-nanny',
             '--no-dashboard'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True))
    procs += workers
    from distributed import Client
    with Client(address, timeout=60) as c:
        c.wait_for_workers(2, timeout=120)
    yield address, workers
    for p in reversed(procs):
        _kill(p)


def test_external_cluster_with_a_killed_worker_gives_the_same_bytes(tmp_path, reference,
                                                                    cluster):
    address, workers = cluster
    out = tmp_path / 'ext'
    proc = _atlas(out, '--scheduler', address, '--tile-rows', '1', wait=False)
    try:
        _wait_for_tiles(out / 'tiles', 1, proc)
        _kill(workers[0])                           # mid-run: its tile in flight is re-run
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            _kill(proc)
    assert proc.returncode == 0, stderr
    assert '0 tiles reused' in stdout
    assert len([f for f in os.listdir(out / 'tiles') if f.endswith('.npz')]) == 8
    assert (out / 'atlas.csv').read_bytes() == reference


def test_killed_client_resumes_from_the_tiles_written(tmp_path, reference):
    out = tmp_path / 'res'
    proc = _atlas(out, '--workers', '1', '--tile-rows', '1', wait=False)
    try:
        _wait_for_tiles(out / 'tiles', 1, proc)
    finally:
        _kill(proc)                                 # the client and its embedded cluster
    written = len([f for f in os.listdir(out / 'tiles') if f.endswith('.npz')
                   and '.tmp' not in f])
    assert 1 <= written < 8 and not (out / 'atlas.csv').exists()
    r = _atlas(out, '--workers', '2', '--tile-rows', '1', '--resume')
    reused = int(r.stdout.split(' tiles reused')[0].rsplit('(', 1)[1])
    assert reused >= written
    assert (out / 'atlas.csv').read_bytes() == reference
