"""Crash safety: SIGKILL -> recover keeps every flushed chunk; SIGTERM -> complete file;
write failure -> recording stops, streaming goes on, the file stays valid.

The recording process is a real child running RecordingControl + McapRecorder fed by a real
rclpy node (recording_fake_source.py).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.serialization import deserialize_message
from recording_fake_source import make_messages

from gear_dyn_ros import contract
from gear_dyn_ros.recording.reader import McapReadError, RunReader
from gear_dyn_ros.cli.recover import main as recover_main
from gear_dyn_ros.recording.recover import recover
from gear_dyn_ros.testing.processes import find_executable
from gear_dyn_ros.testing.sim import START_TIMEOUT
from gear_dyn_ros.ros.typed_reading import message_class as import_type

HERE = Path(__file__).resolve().parent
SOURCE = HERE / 'recording_fake_source.py'


def _expected_stream(steps):
    """(topic, log_time, message) in publish order, regenerated from the step index."""
    from recording_fake_source import STEP_NS
    out = []
    for step in range(steps):
        for key, msg in make_messages(step):
            out.append((contract.resolve(contract.TOPICS[key][0]), step * STEP_NS, msg))
    return out


def _decoded(msgs):
    """Padding bytes in CDR are not deterministic across processes: compare messages."""
    out = []
    for topic, t, data in msgs:
        key = next(k for k, v in contract.TOPICS.items() if contract.resolve(v[0]) == topic)
        out.append((topic, t, deserialize_message(data, import_type(contract.TOPICS[key][1]))))
    return out


def _spawn(tmp_path, *extra):
    out = tmp_path / 'run.mcap'
    progress = tmp_path / 'progress'
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(HERE), env.get('PYTHONPATH', '')])
    proc = subprocess.Popen([sys.executable, str(SOURCE), str(out), '--progress', str(progress),
                             *extra], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    return proc, out, progress


def _wait_progress(proc, progress, min_durable, timeout=60.0, min_steps=1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            steps, durable = map(int, progress.read_text().split())
        except (OSError, ValueError):
            steps, durable = 0, -1
        if durable >= min_durable and steps >= min_steps:
            return steps, durable
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f'recorder made no progress: {proc.communicate()}')


def _read_all(path):
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        msgs = [(ch.topic, m.log_time, m.data)
                for _, ch, m, _ in reader.iter_decoded_messages(log_time_order=False)]
    return summary, msgs


def test_sigkill_then_recover_keeps_all_flushed_messages(tmp_path):
    proc, out, progress = _spawn(tmp_path, '--flush', '0.2')
    steps, durable = _wait_progress(proc, progress, min_durable=60)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    with pytest.raises(McapReadError, match='recover'):
        RunReader(out)
    with RunReader(out, allow_truncated=True) as cut:     # linear read of the cut file
        assert cut.truncated and cut.parameters['omega_h'] == 1.0
        readable = sum(1 for _ in cut.raw_messages())
    report = recover(str(out))
    assert report.ok, report.error
    assert not report.complete_input
    assert report.messages == readable
    assert report.messages >= durable > 0
    summary, msgs = _read_all(report.output)
    assert summary.statistics.message_count == report.messages == len(msgs)
    # exactly the first N published messages, byte for byte
    want = _expected_stream(len(msgs) // 4 + 10)
    assert _decoded(msgs) == want[:len(msgs)]
    # the CLI form reports the same count; a second run refuses to overwrite
    assert recover_main([str(out), '-o', str(tmp_path / 'cli.mcap')]) == 0
    assert recover_main([str(out), '-o', str(tmp_path / 'cli.mcap')]) == 1
    with RunReader(tmp_path / 'cli.mcap') as run:
        assert run.statistics.message_count == report.messages
        assert run.parameters['omega_h'] == 1.0


def test_sigterm_leaves_complete_file(tmp_path):
    proc, out, progress = _spawn(tmp_path, '--flush', '5.0')
    _wait_progress(proc, progress, min_durable=0, min_steps=20)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode in (0, -signal.SIGTERM), stderr
    steps = int(stdout.split('steps ')[1].split()[0])
    assert steps > 0
    with RunReader(out) as run:                    # summary + index present
        # the signal may land inside a step, after its first messages went out
        assert run.count('/gear_dyn/samples') in (steps, steps + 1)
    summary, msgs = _read_all(out)
    full = _expected_stream(steps)
    assert len(msgs) >= len(full)                  # every completed step is in the file
    assert _decoded(msgs) == _expected_stream(steps + 1)[:len(msgs)]
    assert summary.statistics.message_count == len(msgs)


def test_write_failure_stops_recording_keeps_file_valid(tmp_path):
    proc, out, _ = _spawn(tmp_path, '--steps', '400', '--fsize-limit', '300000',
                          '--flush', '0.05')
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert 'steps 400' in stdout                  # streaming continued to the end
    assert 'level 2' in stdout and 'stopped' in stdout
    assert 'recording to' in stderr and 'stopped' in stderr       # the error log
    assert out.stat().st_size <= 300000
    try:
        run = RunReader(out)                       # finished at the last good chunk ...
    except McapReadError:
        report = recover(str(out))                 # ... or at least recoverable
        assert report.ok and report.messages > 0
        run = RunReader(report.output)
    with run:
        n = run.count('/gear_dyn/samples')
    assert 0 < n < 400
    summary, msgs = _read_all(run.path)
    assert _decoded(msgs) == _expected_stream(n + 1)[:len(msgs)]


def test_recover_reports_damaged_input(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(os.urandom(2000))
    report = recover(str(junk))
    assert not report.ok and 'not an MCAP' in report.error
    assert recover_main([str(junk)]) == 1
    assert recover_main([str(tmp_path / 'missing.mcap')]) == 1


# -- the real sim node with record_path set ----------------------------------------------------

def _spawn_sim(domain, tmp_path, flush):
    """The installed node (the kit's lookup) in the test's domain, its pipes kept here."""
    out = tmp_path / 'sim.mcap'
    cmd = find_executable('sim') + [
        '--ros-args', '-p', f'record_path:={out}', '-p', 'real_time_factor:=0.0',
        '-p', 'sample_rate:=16384.0', '-p', 'daq_rate:=16384.0', '-p', 'live_rate:=256.0',
        '-p', f'record_flush_interval:={flush}']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=domain.env())
    return proc, out


def _complete_chunk_messages(path):
    """Messages in the complete chunks of a cut file, counted by the mcap stream reader."""
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk, StreamReader
    n = 0
    with open(path, 'rb') as f:
        try:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    try:
                        n += sum(1 for r in breakup_chunk(rec, validate_crc=True)
                                 if type(r).__name__ == 'Message')
                    except Exception:
                        break                      # the truncated last chunk
        except Exception:
            pass
    return n


def _assert_contiguous(run):
    s = run.samples()
    assert len(s) > 100
    dt = 1.0 / 16384.0
    assert s.t[0] == 0.0
    assert abs(float(s.t[-1]) - (len(s) - 1) * dt) < 1e-6    # no sample lost in between


def _wait_size(proc, path, size, timeout=START_TIMEOUT):
    """Until the recording exceeds ``size`` bytes (a first start compiles the kernels)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if path.exists() and path.stat().st_size > size:
            return
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f'sim node did not record: {proc.communicate()}')


def test_sim_node_sigkill_recover(gear_dyn_domain, tmp_path):
    proc, out = _spawn_sim(gear_dyn_domain, tmp_path, 0.2)
    _wait_size(proc, out, 3_000_000)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    flushed = _complete_chunk_messages(out)
    assert flushed > 0
    report = recover(str(out))
    assert report.ok and report.messages == flushed
    with RunReader(report.output) as run:
        assert run.statistics.message_count == flushed
        assert run.parameters['record_path'] == str(out)
        _assert_contiguous(run)


def test_sim_node_sigterm_complete(gear_dyn_domain, tmp_path):
    proc, out = _spawn_sim(gear_dyn_domain, tmp_path, 5.0)
    _wait_size(proc, out, 1_000)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (0, -signal.SIGTERM), err
    with RunReader(out) as run:
        assert run.statistics.message_count > 0
        assert set(contract.resolve(t) for t, _, _ in contract.TOPICS.values()) <= \
            set(run.topics)
        _assert_contiguous(run)
