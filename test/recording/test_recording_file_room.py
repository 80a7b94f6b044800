"""The file format room on its own: any binary stream, bounded writer memory, no rclpy, and our
CDR decoder checked against rclpy's deserialisation of the same bytes."""

import io
import math
import os
from pathlib import Path
import subprocess
import sys
import tracemalloc

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest

from bad_files import FIXTURES, small_recording
from gear_dyn_ros import contract
from gear_dyn_ros.recording import cdr, schemas
from gear_dyn_ros.recording.reader import McapReadError, RunReader
from gear_dyn_ros.recording.writer import McapRecorder
from gear_dyn_ros.ros.typed_reading import qos_profile, typed_messages

CLOCK = 'rosgraph_msgs/msg/Clock'


def _clock(t_ns):
    sec, nsec = divmod(t_ns, 10**9)
    return b'\x00\x01\x00\x00' + sec.to_bytes(4, 'little') + nsec.to_bytes(4, 'little')


def test_writer_accepts_a_binary_stream_and_leaves_it_open():
    buf = io.BytesIO()
    rec = McapRecorder(buf, compression='lz4', chunk_size=256, fsync=False)
    assert rec.path == '<stream>'
    for i in range(100):
        rec.write('/clock', CLOCK, qos_profile(contract.TOPICS['clock'][2]), _clock(i), i)
    rec.close()
    assert not buf.closed
    reader = make_reader(io.BytesIO(buf.getvalue()), validate_crcs=True,
                         decoder_factories=[DecoderFactory()])
    got = [(m.log_time, d.clock.nanosec)
           for _, _, m, d in reader.iter_decoded_messages(log_time_order=True)]
    assert got == [(i, i) for i in range(100)]
    summary = reader.get_summary()
    assert summary.statistics.message_count == 100 and len(summary.chunk_indexes) > 10


def test_writer_memory_does_not_grow_with_the_number_of_chunks(tmp_path):
    """Every chunk index used to stay in RAM (1.4 MB/min at the node's rate, issue 9); now it
    is spooled, so 20,000 more chunks cost less than the spool's RAM budget."""
    path = tmp_path / 'many_chunks.mcap'
    rec = McapRecorder(str(path), compression='none', chunk_size=1, fsync=False)
    for i in range(5000):                               # warm-up: caches, dicts, spool
        rec.write('/clock', CLOCK, None, _clock(i), i)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    peak_growth = 0
    for i in range(5000, 25000):
        rec.write('/clock', CLOCK, None, _clock(i), i)
        if i % 1000 == 0:
            peak_growth = max(peak_growth, tracemalloc.get_traced_memory()[0] - base)
    tracemalloc.stop()
    rec.close()
    assert peak_growth < 1.2 * (1 << 20), peak_growth       # old writer: ~20 MB here
    with open(path, 'rb') as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count == 25000
    with RunReader(path) as run:
        t = [m.log_time for _, _, m in run.raw_messages()]
    assert t == list(range(25000))


def test_recording_modules_import_no_rclpy(tmp_path):
    code = (
        'import sys\n'
        'from gear_dyn_ros.recording import cdr, reader, recover, schemas, writer\n'
        'from gear_dyn_ros.analysis.run import analyze\n'
        'from gear_dyn_ros.cli import analyze as cli\n'
        f'run = reader.RunReader({str(FIXTURES / "chaotic_omega1p6.mcap")!r})\n'
        'n = len(run.samples()) + len(run.poincare()) + len(run.events())\n'
        'n += len(run.parameter_changes()) + sum(1 for _ in run.decoded())\n'
        'bad = sorted(m for m in sys.modules if m.split(".")[0] == "rclpy"\n'
        '             or m.endswith("_msgs") or m.endswith("_interfaces"))\n'
        'print(n, bad)\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    n, bad = proc.stdout.split(' ', 1)
    assert int(n) > 0 and bad.strip() == '[]'


@pytest.mark.parametrize('name', ['periodic_omega1.mcap', 'chaotic_omega1p6.mcap'])
def test_cdr_decoder_agrees_with_rclpy_on_every_recorded_message(name):
    # tf2_msgs has no wheel here: /tf_static is checked against rosbags' own CDR decoder
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    with RunReader(FIXTURES / name) as run:
        tf = [t for t, kind in run.topics.items() if kind == 'tf2_msgs/msg/TFMessage']
        ours = list(run.decoded([t for t in run.topics if t not in tf]))
        theirs = list(typed_messages(run, [t for t in run.topics if t not in tf]))
        ours_tf = [m for _, _, m in run.decoded(tf)]
        raw_tf = [m.data for _, _, m in run.raw_messages(tf)]
    assert len(ours) == len(theirs) > 100       # one cloud per chunk and topic
    assert {t for t, _, _ in ours} >= {'/gear_dyn/samples', '/gear_dyn/events',
                                       '/gear_dyn/daq', '/gear_dyn/mesh_state'}
    for (t1, l1, a), (t2, l2, b) in zip(ours, theirs):
        assert (t1, l1) == (t2, l2)
        _same(a, b, t1)
    assert len(ours_tf) == 1
    ref = store.deserialize_cdr(raw_tf[0], 'tf2_msgs/msg/TFMessage')
    assert [tr.child_frame_id for tr in ours_tf[0].transforms] == \
        [tr.child_frame_id for tr in ref.transforms] == ['pinion_bearing', 'gear_bearing']
    for a, b in zip(ours_tf[0].transforms, ref.transforms):
        assert a.header.frame_id == b.header.frame_id == 'gear_pair'
        assert (a.transform.translation.x, a.transform.translation.y,
                a.transform.translation.z) == (b.transform.translation.x,
                                               b.transform.translation.y,
                                               b.transform.translation.z)


def _same(ours, theirs, where):
    """Field by field: our Message against the generated rclpy class (rclpy gives a ``byte``
    as a 1-byte bytes object, we give its integer value, as rosbags does)."""
    if isinstance(ours, int) and isinstance(theirs, bytes):
        theirs = theirs[0]
    if isinstance(ours, bytes) and not isinstance(theirs, bytes):
        theirs = bytes(b[0] if isinstance(b, bytes) else b for b in theirs)
    if isinstance(ours, cdr.Message):
        for name in theirs.get_fields_and_field_types():
            _same(getattr(ours, name), getattr(theirs, name), f'{where}.{name}')
    elif isinstance(ours, list):
        assert len(ours) == len(theirs), where
        for x, y in zip(ours, theirs):
            _same(x, y, where)
    elif isinstance(ours, np.ndarray):
        np.testing.assert_array_equal(ours, np.asarray(theirs), err_msg=where)
    elif isinstance(ours, float) and math.isnan(ours):
        assert math.isnan(theirs), where
    else:
        assert ours == theirs, where


def test_parameter_changes_and_plain_qos_without_rclpy_types():
    data = small_recording(8)
    path = Path(os.environ.get('TMPDIR', '/tmp')) / f'file_room_{os.getpid()}.mcap'
    path.write_bytes(data)
    try:
        with RunReader(path) as run:
            assert run.parameter_changes() == [(pytest.approx(4e-3), {'omega_h': 1.6})]
            assert run.parameter_changes(node='/other') == []
            q = run.qos(contract.resolve(contract.TOPICS['samples'][0]))
            assert q == [schemas.Qos(depth=contract.CHUNK_DEPTH, reliability='reliable',
                                     durability='volatile')]
            assert qos_profile(q[0]).depth == contract.CHUNK_DEPTH
    finally:
        path.unlink()


def test_reader_rejects_a_damaged_summary(tmp_path):
    data = bytearray(small_recording(4))
    footer = len(data) - 8 - 29
    summary_start = int.from_bytes(data[footer + 9:footer + 17], 'little')
    data[summary_start + 20] ^= 0xFF
    path = tmp_path / 'bad_summary.mcap'
    path.write_bytes(bytes(data))
    with pytest.raises(McapReadError, match='summary section fails its CRC'):
        RunReader(path)
