"""Recorder paths (issue 14, item 4): idle-chunk flush, summary after a write failure, fsync,
live change of the flush interval.

What is on disk is judged by what a SIGKILL leaves (read back by ``recover`` and the mcap
library), not by the recorder's own counters.  Waits are for a condition, with a generous
time-out; the only time bound used is a lower one (nothing can be flushed before its
interval), which a loaded machine cannot break.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from gear_dyn_ros.recording import writer as writer_module
from gear_dyn_ros.recording.recover import recover
from gear_dyn_ros.recording.writer import McapRecorder
from mcap.reader import make_reader
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

TOPIC, TYPE = '/gear_dyn/poincare', 'geometry_msgs/msg/PointStamped'
N = 50

# A child that records N messages, says so, and then idles until killed.
IDLE_CHILD = r'''
import sys, time
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from gear_dyn_ros.recording.writer import McapRecorder
path, interval, n = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
rec = McapRecorder(path, flush_interval=interval, chunk_size=1 << 24)
for i in range(n):
    m = PointStamped()
    m.point.x = float(i)
    rec.write('/gear_dyn/poincare', 'geometry_msgs/msg/PointStamped', QoSProfile(depth=10),
              serialize_message(m), i * 1000)
print('written', flush=True)
time.sleep(3600)
'''


def _point(i: int) -> bytes:
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message
    m = PointStamped()
    m.point.x = float(i)
    return serialize_message(m)


def _idle_child(path: Path, interval: float) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, '-c', IDLE_CHILD, str(path), str(interval), str(N)],
                            stdout=subprocess.PIPE, text=True, cwd=path.parent)
    assert proc.stdout.readline().strip() == 'written'
    return proc


def _kill(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)


def _recovered_count(path: Path) -> int:
    report = recover(str(path), overwrite=True)
    assert report.ok, report.error
    return report.messages


def test_idle_chunk_is_flushed_after_the_interval_and_not_before(tmp_path):
    # Long interval: killed well inside it, the open chunk is lost (nothing durable yet).
    long_path = tmp_path / 'long.mcap'
    proc = _idle_child(long_path, 60.0)
    time.sleep(0.5)
    _kill(proc)
    assert _recovered_count(long_path) == 0
    # Short interval: with no further messages the background thread flushes the idle chunk;
    # once the file has grown, a SIGKILL keeps every message.
    short_path = tmp_path / 'short.mcap'
    proc = _idle_child(short_path, 0.2)
    size0 = short_path.stat().st_size
    end = time.monotonic() + 30.0
    while short_path.stat().st_size == size0 and time.monotonic() < end:
        time.sleep(0.02)
    _kill(proc)
    assert short_path.stat().st_size > size0, 'the idle chunk was never flushed'
    assert _recovered_count(short_path) == N


def test_live_change_of_the_flush_interval_reaches_the_recorder(tmp_path):
    import rclpy
    from rclpy.context import Context
    from gear_dyn_ros.ros.node.recording_control import RecordingControl
    sys.path.insert(0, str(Path(__file__).parent))
    from recording_fake_source import FakeGearSource
    ctx = Context()
    rclpy.init(context=ctx)
    node = FakeGearSource(context=ctx)
    ctl = RecordingControl(node)
    try:
        node.set_parameters([Parameter('record_flush_interval', value=60.0)])
        ok, path = ctl.start(str(tmp_path / 'live.mcap'))
        assert ok, path
        for _ in range(3):
            node.step()
        rec = ctl.recorder
        time.sleep(0.3)
        assert rec.durable_count == 0           # 60 s: nothing flushed yet
        res = node.set_parameters([Parameter('record_flush_interval', value=0.1)])[0]
        assert res.successful, res.reason
        assert rec.flush_interval == 0.1
        end = time.monotonic() + 30.0
        while rec.durable_count < rec.message_count and time.monotonic() < end:
            time.sleep(0.02)
        assert rec.durable_count == rec.message_count > 0
        # ... and what is durable is on disk: a copy read by recover holds every message.
        copy = tmp_path / 'copy.mcap'
        copy.write_bytes(Path(path).read_bytes())
        assert _recovered_count(copy) == rec.message_count
    finally:
        ctl.close()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


class FsyncSpy:
    """os.fsync, counted (the real call still happens)."""

    def __init__(self, real):
        self.real, self.fds = real, []

    def __call__(self, fd):
        self.fds.append(fd)
        return self.real(fd)


@pytest.mark.parametrize('fsync', [True, False])
def test_fsync_after_flushes_and_at_close(tmp_path, monkeypatch, fsync):
    spy = FsyncSpy(os.fsync)
    monkeypatch.setattr(writer_module.os, 'fsync', spy)
    rec = McapRecorder(str(tmp_path / 'f.mcap'), flush_interval=0.1, fsync=fsync,
                       chunk_size=1 << 24)
    fd = rec._out.fd                  # the file descriptor the recorder writes and syncs
    for i in range(N):
        rec.write(TOPIC, TYPE, QoSProfile(depth=10), _point(i), i)
    end = time.monotonic() + 30.0
    while rec.durable_count < N and time.monotonic() < end:
        time.sleep(0.02)
    assert rec.durable_count == N
    end = time.monotonic() + 30.0
    while fsync and not spy.fds and time.monotonic() < end:
        time.sleep(0.02)
    synced_while_open = list(spy.fds)
    assert rec.active
    rec.close()
    assert not rec.active
    if fsync:
        assert synced_while_open and set(synced_while_open) == {fd}
        assert len(spy.fds) > len(synced_while_open), 'close() must fsync the summary'
    else:
        assert spy.fds == []


def _chunk_sizes(tmp_path: Path, chunk_size: int, n: int):
    """File size after each chunk, from an unlimited dry run (same bytes, no compression)."""
    sizes = []
    rec = McapRecorder(str(tmp_path / 'dry.mcap'), compression='none', chunk_size=chunk_size,
                       flush_interval=3600.0)
    for i in range(n):
        before = rec.bytes_written
        rec.write(TOPIC, TYPE, QoSProfile(depth=10), _point(i), i)
        if rec.bytes_written != before:
            sizes.append((rec.bytes_written, rec.durable_count))
    rec.close()
    return sizes


FAIL_CHILD = r'''
import resource, signal, sys
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from gear_dyn_ros.recording.writer import McapRecorder
path, limit, chunk, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
errors = []
rec = McapRecorder(path, compression='none', chunk_size=chunk, flush_interval=3600.0,
                   on_error=errors.append)
for i in range(n):
    m = PointStamped()
    m.point.x = float(i)
    rec.write('/gear_dyn/poincare', 'geometry_msgs/msg/PointStamped', QoSProfile(depth=10),
              serialize_message(m), i)
active = rec.active
rec.close()
print(len(errors), rec.durable_count, active, errors[0] if errors else '')
'''


def test_summary_is_written_after_a_write_failure(tmp_path):
    """A write fails (file size limit, like a full disk) with room left for the summary after
    the last complete chunk: the file is then complete and indexed, not just recoverable."""
    chunk, n = 4096, 2000
    sizes = _chunk_sizes(tmp_path, chunk, n)
    assert len(sizes) > 10
    (good, kept), (next_size, _) = sizes[5], sizes[6]
    limit = good + (next_size - good) // 2 + 1      # the 7th chunk cannot be written whole
    assert next_size - good > 2048, 'room for the summary after chunk 6'
    path = tmp_path / 'fail.mcap'
    out = subprocess.run([sys.executable, '-c', FAIL_CHILD, str(path), str(limit), str(chunk),
                          str(n)], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    n_errors, durable, active, message = out.stdout.split(' ', 3)
    assert int(n_errors) >= 1 and 'stopped' in message, out.stdout
    assert 'File too large' in message and active == 'False', out.stdout   # EFBIG, stated
    assert int(durable) == kept
    assert path.stat().st_size <= limit
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None, 'no summary after the failure'
        assert summary.statistics.message_count == kept
        xs = [m.log_time for _, _, m in reader.iter_messages()]
    assert xs == list(range(kept))


def test_summary_records_describe_the_file(tmp_path):
    """Chunk indexes span their messages' log times, summary offsets tile the summary,
    statistics count what is there; a closed recorder gives no channel (id 0)."""
    errors = []
    path = tmp_path / 's.mcap'
    rec = McapRecorder(str(path), compression='none', chunk_size=2048, flush_interval=3600.0,
                       on_error=errors.append)
    for i in range(400):
        rec.write(TOPIC, TYPE, QoSProfile(depth=10), _point(i), 1000 + 10 * i)
    assert rec.add_channel(TOPIC, TYPE) == 1
    rec.close()
    assert rec.add_channel('/late', TYPE) == 0 and not errors
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        times = [m.log_time for _, _, m in reader.iter_messages()]
    assert times == [1000 + 10 * i for i in range(400)]
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.message_start_time)
    assert len(chunks) > 5
    assert chunks[0].message_start_time == 1000 and chunks[-1].message_end_time == 4990
    for a, b in zip(chunks, chunks[1:]):
        assert a.message_start_time <= a.message_end_time < b.message_start_time
        assert b.message_start_time - a.message_end_time == 10
    st = summary.statistics
    assert (st.message_count, st.channel_count, st.attachment_count) == (400, 1, 0)
    assert st.chunk_count == len(chunks)
    from mcap.records import Footer, SummaryOffset
    from mcap.stream_reader import StreamReader
    with open(path, 'rb') as f:
        records = list(StreamReader(f).records)
    (footer,) = [r for r in records if isinstance(r, Footer)]
    offsets = sorted((r for r in records if isinstance(r, SummaryOffset)),
                     key=lambda o: o.group_start)
    assert len(offsets) >= 3 and offsets[0].group_start == footer.summary_start
    for a, b in zip(offsets, offsets[1:] + [None]):
        end = b.group_start if b is not None else footer.summary_offset_start
        assert a.group_start + a.group_length == end, (a, b)
