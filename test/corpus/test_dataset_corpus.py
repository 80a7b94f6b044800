"""A tiny corpus built three ways (embedded 2-worker cluster, a real ``dask scheduler`` with two
``dask worker`` processes one of which is killed mid-run, a client killed once and resumed) is
the same bytes; its index agrees with the ground truth inside the files, and the fault onset
with the tacho."""

import hashlib
import math
import os
import signal
import socket
import subprocess
import sys
import time

from gear_dyn_ros.contract.events import PINION_TACHO
import numpy as np
import pyarrow.parquet as pq
import pytest

from independent import labels, read

pytestmark = pytest.mark.slow   # three corpora and a dask cluster
DASK = os.path.join(os.path.dirname(sys.executable), 'dask')
Z1 = 8
DESIGN = """\
name: tiny
description: healthy and cracked pinion, constant speed
duration: 0.3
seed: 11
replicates: 2
factors:
  speed: [0.8]
  fault: [none, pinion_crack]
  severity: [0.3]
  tooth: [3]
fault_onset: 0.1
sensors:
  daq_rate: 25600
  accel_noise_density: 1.0e-3
  channels: [pinion_accel_x, gear_accel_z, mesh_force]
  parquet: true
split: {by: seed, train: 0.5, test: 0.5}
"""


def _dataset(design, out, *extra, wait=True):
    cmd = [sys.executable, '-m', 'gear_dyn_ros.cli.dataset', str(design), '--out', str(out),
           '--no-progress', *extra]
    if not wait:
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


def _run_exit(design, out, *extra):
    return subprocess.run([sys.executable, '-m', 'gear_dyn_ros.cli.dataset', str(design),
                           '--out', str(out), *extra], capture_output=True, text=True,
                          timeout=300)


def _kill(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def digests(folder):
    return {n: hashlib.sha256((folder / n).read_bytes()).hexdigest()
            for n in sorted(os.listdir(folder))}


@pytest.fixture(scope='module')
def design(tmp_path_factory):
    path = tmp_path_factory.mktemp('design') / 'tiny.yaml'
    path.write_text(DESIGN)
    return path


@pytest.fixture(scope='module')
def reference(design, tmp_path_factory):
    out = tmp_path_factory.mktemp('embedded') / 'corpus'
    r = _dataset(design, out, '--workers', '2')
    assert '4 runs in' in r.stdout and '0 reused' in r.stdout
    return out


def test_the_folder_holds_the_runs_the_index_and_the_card(reference):
    names = sorted(os.listdir(reference))
    assert names == ['README.md', 'design.yaml', 'index.csv', 'index.parquet'] + \
        [f'run_0000{i}.{e}' for i in range(4) for e in ('mcap', 'parquet')]
    card = (reference / 'README.md').read_text()
    assert '4 runs of 0.3 s' in card and 'fault_onset_s' in card
    rows = pq.read_table(reference / 'index.parquet').to_pylist()
    csv_lines = (reference / 'index.csv').read_text().splitlines()
    assert len(rows) == 4 and len(csv_lines) == 5
    assert csv_lines[0].split(',') == list(rows[0])
    for row in rows:
        data = (reference / row['file']).read_bytes()
        assert hashlib.sha256(data).hexdigest() == row['sha256'] and len(data) == row['bytes']
        assert row['omega_h'] == 0.8 and row['duration_s'] == 0.3
    assert sorted(r['split'] for r in rows) == ['test', 'test', 'train', 'train']
    assert len({r['seed'] for r in rows}) == 4


def test_the_labels_in_the_index_are_the_ground_truth_in_the_files(reference):
    rows = pq.read_table(reference / 'index.parquet').to_pylist()
    for row in rows:
        meta, clouds, changes = read(str(reference / row['file']))
        truth = labels(meta)
        for key in ('fault', 'severity_end', 'tooth', 'fault_onset_s', 'fault_set_s', 'seed',
                    'split', 'condition_label'):
            assert truth[key.replace('condition_label', 'condition')] == row[key], key
        # severity at the end and tooth: the last scripted values in /parameter_events
        last = {}
        for _, values in changes:
            last.update(values)
        if row['fault'] == 'none':
            assert row['severity_end'] == 0.0 and row['fault_onset_s'] is None
            assert not last.get('pinion_fault_severity')
        else:
            assert last['pinion_fault_severity'] == row['severity_end'] == 0.3
            assert last['pinion_fault_tooth'] == row['tooth'] == 3
        n = len(clouds['/gear_dyn/daq']['t'])
        assert n == row['n_daq_samples'] and n == pq.read_table(
            reference / row['parquet_file']).num_rows
        assert set(clouds['/gear_dyn/daq']) == {'t', 'pinion_accel_x', 'gear_accel_z',
                                                'mesh_force'}


def _tooth_in_mesh_from(t_pulse, k_pulse, t):
    """The pinion tooth in mesh at t, the angle interpolated linearly between tacho pulses
    (exact at constant speed)."""
    theta = np.interp(t, t_pulse, 2 * np.pi * k_pulse)
    return int(np.floor((theta % (2 * np.pi)) / (2 * np.pi / Z1)))


def test_the_fault_onset_is_the_first_faulty_mesh_cycle_from_the_tacho(reference):
    rows = [r for r in pq.read_table(reference / 'index.parquet').to_pylist()
            if r['fault'] != 'none']
    assert rows
    for row in rows:
        _, clouds, changes = read(str(reference / row['file']))
        ev = clouds['/gear_dyn/events']
        pulses = ev['kind'] == PINION_TACHO
        t_p = ev['t'][pulses]
        k_p = np.rint(ev['position'][pulses] / (2 * np.pi))
        assert len(t_p) >= 10 and np.all(np.diff(k_p) == 1)
        # the switch-on: the first /parameter_events message with a non-zero severity
        t_set = next(stamp for stamp, v in changes if v.get('pinion_fault_severity')) * 1e-9
        assert t_set == pytest.approx(row['fault_set_s'], abs=1e-9)
        tooth = row['tooth']
        if _tooth_in_mesh_from(t_p, k_p, t_set) == tooth:
            onset = t_set
        else:
            # the next time the pinion angle reaches 2 pi (k + tooth / z1)
            theta_set = np.interp(t_set, t_p, 2 * np.pi * k_p)
            k = math.floor(theta_set / (2 * np.pi))
            target = 2 * np.pi * (k + tooth / Z1)
            if target <= theta_set:
                target += 2 * np.pi
            onset = float(np.interp(target, 2 * np.pi * k_p, t_p))
        period = (t_p[-1] - t_p[0]) / (k_p[-1] - k_p[0]) / Z1     # one mesh cycle [s]
        assert row['fault_onset_s'] == pytest.approx(onset, abs=1e-6 * period * 1e3)
        assert row['fault_set_s'] <= row['fault_onset_s'] < row['fault_set_s'] + Z1 * period


@pytest.fixture
def cluster():
    """A real `dask scheduler` and two `dask worker` processes on loopback."""
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs = [subprocess.Popen([DASK, 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                               '--no-dashboard'], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    for _ in range(2):
        procs.append(subprocess.Popen(
            [DASK, 'worker', address, '--nthreads', '1', '--host', '127.0.0.1', '--no-nanny',
             '--no-dashboard'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True))
    from distributed import Client
    try:
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
        yield address, procs[1:]
    finally:
        for p in reversed(procs):
            _kill(p)


def _wait_for_a_run(out, proc, timeout=300.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if out.is_dir() and any(n.endswith('.mcap') for n in os.listdir(out)):
            return
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.02)
    raise AssertionError(f'no run file in {out} after {timeout} s')


def test_a_real_scheduler_with_a_killed_worker_gives_the_same_bytes(design, reference,
                                                                    cluster, tmp_path):
    """Two `dask worker` processes, one SIGKILLed once the first run is written: its run
    in flight is run again on the other."""
    address, workers = cluster
    out = tmp_path / 'corpus'
    proc = _dataset(design, out, '--scheduler', address, '--batch', '1', wait=False)
    try:
        _wait_for_a_run(out, proc)
        _kill(workers[0])
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            _kill(proc)
    assert proc.returncode == 0, stderr
    assert '0 reused' in stdout
    assert digests(out) == digests(reference)


def test_a_killed_client_resumes_to_the_same_bytes(design, reference, tmp_path):
    """One run per task here (--batch 1), the reference in batches of replicates: the same
    bytes either way."""
    out = tmp_path / 'corpus'
    proc = _dataset(design, out, '--workers', '1', '--batch', '1', wait=False)
    try:
        _wait_for_a_run(out, proc)
    finally:
        _kill(proc)                             # the client and its embedded cluster
    written = [n for n in os.listdir(out) if n.endswith('.mcap')]
    assert written and not (out / 'index.parquet').exists()
    r = _dataset(design, out, '--workers', '2', '--batch', '1', '--resume')
    reused = int(r.stdout.split(' reused')[0].rsplit('(', 1)[1])
    assert reused >= len(written)             # one run per task: its file after its row
    bad = _run_exit(design, out)
    assert bad.returncode == 2 and 'not empty' in bad.stderr       # a finished corpus
    again = _run_exit(design, out, '--resume')
    assert again.returncode == 2 and 'nothing to resume' in again.stderr
    assert digests(out) == digests(reference)


def test_analyze_reads_a_corpus_file_as_a_compact_recording(reference, tmp_path):
    row = next(r for r in pq.read_table(reference / 'index.parquet').to_pylist()
               if r['fault'] != 'none')
    r = subprocess.run([sys.executable, '-m', 'gear_dyn_ros.cli.analyze',
                        str(reference / row['file']), '--out', str(tmp_path), '--no-nvh'],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    reports = list(tmp_path.rglob('*.json'))
    assert reports
    text = reports[0].read_text()
    assert '"compact"' in text
    # two segments: healthy before the switch-on, cracked after
    assert r.stdout.count('segment ') == 2, r.stdout
