"""``atlas --resume`` reuses a tile only in its own slot; a lost scheduler is one line.

Real runs of the installed ``atlas`` on an embedded cluster, and on a real ``dask scheduler``
killed mid-run (the scheduler and worker are processes of their own, SIGKILLed by pid).
"""

import os
from pathlib import Path
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow   # atlas runs on Dask clusters

ROOT = Path(__file__).resolve().parents[2]
PREFIX = Path(os.environ.get('GEAR_DYN_ROS_PREFIX', ROOT / 'install' / 'gear_dyn_ros')).resolve()
ATLAS = PREFIX / 'lib' / 'gear_dyn_ros' / 'atlas'
DASK = os.path.join(os.path.dirname(sys.executable), 'dask')
SMALL = ['--x', 'omega_h:1.0:1.6:4', '--y', 'f_m:0.05:0.2:3', '--transient', '40',
         '--record', '8', '--tile-rows', '1', '--no-progress']


def _atlas(out, *extra, timeout=600):
    return subprocess.run([str(ATLAS), *SMALL, '--out', str(out), *extra],
                          capture_output=True, text=True, timeout=timeout)


def _reused(stdout):
    return int(stdout.split(' tiles reused')[0].rsplit('(', 1)[1])


def test_resume_recomputes_a_tile_copied_over_another_and_a_truncated_one(tmp_path):
    out = tmp_path / 'a'
    first = _atlas(out, '--workers', '1')
    assert first.returncode == 0, first.stderr
    reference = (out / 'atlas.csv').read_bytes()
    tiles = out / 'tiles'
    assert sorted(p.name for p in tiles.glob('tile_*.npz')) == \
        ['tile_00000.npz', 'tile_00001.npz', 'tile_00002.npz']
    shutil.copyfile(tiles / 'tile_00000.npz', tiles / 'tile_00001.npz')    # wrong slot
    data = (tiles / 'tile_00002.npz').read_bytes()
    (tiles / 'tile_00002.npz').write_bytes(data[:len(data) // 3])            # cut short
    (out / 'atlas.csv').unlink()
    r = _atlas(out, '--workers', '1', '--resume')
    assert r.returncode == 0, r.stderr
    assert 'Traceback' not in r.stderr
    assert _reused(r.stdout) == 1
    note = [ln for ln in r.stderr.splitlines() if ln.startswith('atlas: ')]
    assert len(note) == 1, r.stderr
    assert 'tile 1 written for another tile slot' in note[0]
    assert 'tile 2 unreadable' in note[0]
    assert (out / 'atlas.csv').read_bytes() == reference        # no wrong row survives
    again = _atlas(out, '--workers', '1', '--resume')
    assert again.returncode == 0 and _reused(again.stdout) == 3, again.stderr
    assert 'atlas: ' not in again.stderr
    assert (out / 'atlas.csv').read_bytes() == reference


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _kill(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def test_a_scheduler_killed_mid_run_is_one_line_and_exit_2(tmp_path):
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    scheduler = subprocess.Popen([DASK, 'scheduler', '--host', '127.0.0.1', '--port',
                                  str(port), '--no-dashboard'], **quiet)
    worker = subprocess.Popen([DASK, 'worker', address, '--nthreads', '1', '--host',
                               '127.0.0.1', '--no-nanny', '--no-dashboard'], **quiet)
    out = tmp_path / 'k'
    proc = None
    try:
        from distributed import Client
        with Client(address, timeout=60) as c:
            c.wait_for_workers(1, timeout=120)
        # 8 tiles, each long enough that the kill lands with most of them to do
        proc = subprocess.Popen(
            [str(ATLAS), '--x', 'omega_h:1.0:1.7:32', '--y', 'f_m:0.05:0.2:8', '--transient',
             '300', '--record', '24', '--lyapunov', '--tile-rows', '1', '--no-progress',
             '--scheduler', address, '--out', str(out)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        deadline = time.monotonic() + 600
        while not list((out / 'tiles').glob('tile_*[0-9].npz')):
            assert proc.poll() is None, proc.communicate()[1]
            assert time.monotonic() < deadline, 'no tile written'
            time.sleep(0.05)
        _kill(scheduler)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        for p in (proc, worker, scheduler):
            if p is not None and p.poll() is None:
                _kill(p)
    assert 'Traceback' not in stderr, stderr
    assert proc.returncode == 2, (proc.returncode, stderr)
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith('atlas: lost the Dask cluster'), stderr
    assert '--resume' in lines[0] and not (out / 'atlas.csv').exists()
