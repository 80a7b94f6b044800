"""recover never writes its input, however the output is named, and streams in bounded memory."""

import os
from pathlib import Path
import resource
import subprocess
import sys

from mcap.reader import make_reader
import pytest

from bad_files import fingerprint, small_recording
from gear_dyn_ros.cli.recover import main as recover_main
from gear_dyn_ros.recording.recover import recover
from gear_dyn_ros.recording.writer import McapRecorder

MEMORY_LIMIT = 300 << 20            # issue 9: at most 300 MB whatever the file size


@pytest.fixture()
def cut(tmp_path):
    """A truncated recording (no summary) on disk."""
    data = small_recording(30)
    path = tmp_path / 'target.mcap'
    path.write_bytes(data[:len(data) * 3 // 4])
    return path


@pytest.mark.parametrize('how', ['symlink_input', 'symlink_output', 'hardlink', 'dotdot'])
def test_recover_refuses_to_overwrite_its_input(cut, tmp_path, how, capsys):
    before = fingerprint(cut)
    if how == 'symlink_input':           # the reproduction of issue 9
        src, out = tmp_path / 'link.mcap', cut
        src.symlink_to(cut)
    elif how == 'symlink_output':
        src, out = cut, tmp_path / 'alias.mcap'
        out.symlink_to(cut)
    elif how == 'hardlink':
        src, out = cut, tmp_path / 'hard.mcap'
        os.link(cut, out)
    else:
        (tmp_path / 'sub').mkdir()
        src, out = cut, tmp_path / 'sub' / '..' / cut.name
    assert recover_main([str(src), '-o', str(out), '--force']) == 1
    err = capsys.readouterr().err.strip()
    assert 'is the input file itself' in err and '\n' not in err
    assert fingerprint(cut) == before
    assert not [p for p in os.listdir(tmp_path) if p.endswith('.part')]


def test_recover_keeps_existing_output_without_force(cut, tmp_path):
    other = tmp_path / 'other.mcap'
    other.write_bytes(b'precious')
    report = recover(str(cut), str(other))
    assert not report.ok and 'exists' in report.error
    assert other.read_bytes() == b'precious'
    assert recover(str(cut), str(other), overwrite=True).ok


def test_recover_counts_and_order_of_a_cut_file(cut, tmp_path):
    report = recover(str(cut), str(tmp_path / 'out.mcap'))
    assert report.ok and not report.complete_input and report.lost_tail_bytes > 0
    with open(tmp_path / 'out.mcap', 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        logs = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
        stats = reader.get_summary().statistics
    assert len(logs) == report.messages == stats.message_count > 0
    assert logs == sorted(logs)


def _big_cut_recording(path: Path, size: int) -> int:
    """An uncompressed recording larger than ``size`` bytes, cut inside its last chunk;
    returns the number of messages in its complete chunks."""
    payload = bytes(60_000)
    with open(path, 'wb') as f:
        rec = McapRecorder(f, compression='none', chunk_size=4 << 20, fsync=False)
        i = 0
        while rec.bytes_written < size:
            rec.write('/big', 'std_msgs/msg/UInt8MultiArray', None,
                      i.to_bytes(8, 'little') + payload, i * 1000)
            i += 1
        complete = rec.durable_count
        rec.write('/big', 'std_msgs/msg/UInt8MultiArray', None, payload, i * 1000)
        rec.flush()                      # one more chunk, then cut inside it
        end = rec.bytes_written
        rec.close()
        f.truncate(end - 1000)
    return complete


def test_recover_streams_a_file_larger_than_its_memory_limit(tmp_path):
    src = tmp_path / 'big.mcap'
    complete = _big_cut_recording(src, MEMORY_LIMIT + (20 << 20))
    assert src.stat().st_size > MEMORY_LIMIT
    out = tmp_path / 'big.recovered.mcap'

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))

    proc = subprocess.run(
        [sys.executable, '-m', 'gear_dyn_ros.cli.recover', str(src), '-o', str(out)],
        capture_output=True, text=True, timeout=600, preexec_fn=limit)
    assert proc.returncode == 0, proc.stderr
    assert f'saved {complete} messages' in proc.stdout
    with open(out, 'rb') as f:
        stats = make_reader(f).get_summary().statistics
    assert stats.message_count == complete
