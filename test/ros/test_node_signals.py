"""Every stop signal during a recording ends the node in order: exit 0, one log line naming the
signal, and a file with its summary and index, as the independent ``mcap`` reader sees it.

SIGHUP (a closed terminal), SIGUSR1 and SIGUSR2 used to kill the node on the spot (no log line,
a file that needed ``recover``); SIGQUIT was ignored or dumped core.  Now SIGQUIT also writes
every thread's stack to stderr first, and a SIGHUP the parent ignores (nohup) stays ignored.
"""

import signal
import subprocess
import time

from gear_dyn_ros.testing.processes import find_executable
from mcap.reader import make_reader
import pytest

from sim_harness import START_TIMEOUT   # a first start compiles the numba kernels


def _spawn(domain, tmp_path, ignore_hup=False):
    """The installed node (the kit's lookup) in the test's domain, with a SIGHUP disposition
    handed down as a parent would (hence Popen here, not the kit's own spawn)."""
    out = tmp_path / 'run.mcap'
    cmd = find_executable('sim') + [
        '--ros-args', '-p', f'record_path:={out}', '-p', 'real_time_factor:=0.0',
        '-p', 'sample_rate:=16384.0', '-p', 'daq_rate:=16384.0', '-p', 'live_rate:=256.0',
        '-p', 'record_flush_interval:=0.2']
    disposition = signal.SIG_IGN if ignore_hup else signal.SIG_DFL

    def child_signals():                # what the parent hands down (nohup, a pytest's own)
        signal.signal(signal.SIGHUP, disposition)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=child_signals, env=domain.env())
    return proc, out


def _wait_growth(proc, path, size, timeout=START_TIMEOUT):
    """Until the recording is larger than ``size`` bytes (the node is streaming)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if path.exists() and path.stat().st_size > size:
            return path.stat().st_size
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f'the node did not record: {proc.communicate()}')


def _assert_complete(path):
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, 'no summary section'
        assert summary.statistics.message_count > 0
        assert summary.chunk_indexes, 'no chunk index'
        assert sum(1 for _ in reader.iter_messages()) == summary.statistics.message_count


@pytest.mark.parametrize('sig', [signal.SIGHUP, signal.SIGUSR1, signal.SIGUSR2, signal.SIGQUIT],
                         ids=lambda s: signal.Signals(s).name)
def test_a_stop_signal_closes_the_recording_with_its_summary(gear_dyn_domain, tmp_path, sig):
    proc, out = _spawn(gear_dyn_domain, tmp_path)
    _wait_growth(proc, out, 200_000)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    log = stdout + stderr
    assert proc.returncode == 0, log[-3000:]
    assert f'{signal.Signals(sig).name} received: shutting down' in log, log[-3000:]
    if sig == signal.SIGQUIT:
        assert 'most recent call first' in stderr, stderr[-3000:]     # the stacks
    _assert_complete(out)


def test_an_ignored_sighup_stays_ignored(gear_dyn_domain, tmp_path):
    proc, out = _spawn(gear_dyn_domain, tmp_path, ignore_hup=True)
    size = _wait_growth(proc, out, 200_000)
    proc.send_signal(signal.SIGHUP)
    _wait_growth(proc, out, size + 500_000)             # still recording after the SIGHUP
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, (stdout + stderr)[-3000:]
    assert 'SIGHUP received' not in stdout + stderr
    assert 'SIGTERM received: shutting down' in stdout + stderr
    _assert_complete(out)
