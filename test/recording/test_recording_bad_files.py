"""Every bad file of issue 9 against the installed ``analyze``, ``replay`` and ``recover``.

One clear line on stderr, a non-zero exit, no traceback, the input untouched and nothing written
next to it.  ``recover`` is the tool that fixes truncated files and rewrites any profile, so it
succeeds on those (keeping the ROS 1 / JSON profile) and refuses the others.
"""

import os
from pathlib import Path
import subprocess

import pytest

from bad_files import BAD_FILES, fingerprint
from gear_dyn_ros.recording.reader import RunReader

ROOT = Path(__file__).resolve().parents[2]
PREFIX = Path(os.environ.get('GEAR_DYN_ROS_PREFIX', ROOT / 'install' / 'gear_dyn_ros'))
BIN = PREFIX / 'lib' / 'gear_dyn_ros'

# (tool, case) -> a phrase the one line must contain
EXPECTED = {
    'empty': 'not an MCAP', 'random': 'not an MCAP', 'header_only': 'recover',
    'magic_only': 'header', 'truncated': 'recover', 'missing': 'o such file',
    'directory': 'irectory', 'ros1': 'ros1', 'json': 'json',
}
RECOVER_EXPECTED = {
    'empty': 'empty file', 'random': 'not an MCAP', 'header_only': 'nothing to save',
    'magic_only': 'header', 'missing': 'no such file', 'directory': 'directory',
}


def _run(tool, *args, cwd):
    return subprocess.run([str(BIN / tool), *map(str, args)], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


def _one_clean_line(proc):
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert 'Traceback' not in proc.stderr and 'Traceback' not in proc.stdout, proc.stderr
    assert len(lines) == 1, proc.stderr
    return lines[0]


@pytest.mark.parametrize('case', sorted(BAD_FILES))
def test_analyze_answers_bad_file_in_one_line(tmp_path, case):
    path = BAD_FILES[case](tmp_path)
    before = fingerprint(path)
    listing = sorted(os.listdir(tmp_path))
    proc = _run('analyze', path, '--lyapunov-periods', '0', cwd=tmp_path)
    line = _one_clean_line(proc)
    assert proc.returncode != 0 and line.startswith('analyze: ')
    assert EXPECTED[case] in line, line
    assert fingerprint(path) == before
    assert sorted(os.listdir(tmp_path)) == listing        # no empty report, no output folder


@pytest.mark.parametrize('case', sorted(BAD_FILES))
def test_replay_answers_bad_file_in_one_line(tmp_path, case):
    path = BAD_FILES[case](tmp_path)
    before = fingerprint(path)
    proc = _run('replay', path, '--rate', '0', cwd=tmp_path)
    line = _one_clean_line(proc)
    assert proc.returncode != 0 and line.startswith('replay: ')
    assert EXPECTED[case] in line, line
    if case in ('ros1', 'json'):
        assert 'refusing' in line and 'ros2msg' in line
    assert fingerprint(path) == before


@pytest.mark.parametrize('case', sorted(RECOVER_EXPECTED))
def test_recover_refuses_unsavable_file_in_one_line(tmp_path, case):
    path = BAD_FILES[case](tmp_path)
    before = fingerprint(path)
    listing = sorted(os.listdir(tmp_path))
    proc = _run('recover', path, cwd=tmp_path)
    line = _one_clean_line(proc)
    assert proc.returncode != 0 and line.startswith('recover: ')
    assert RECOVER_EXPECTED[case] in line, line
    assert fingerprint(path) == before
    assert sorted(os.listdir(tmp_path)) == listing        # no output, no .part left over


@pytest.mark.parametrize('case,profile', [('truncated', 'ros2'), ('ros1', 'ros1'),
                                          ('json', '')])
def test_recover_saves_what_is_there_and_keeps_the_profile(tmp_path, case, profile):
    path = BAD_FILES[case](tmp_path)
    before = fingerprint(path)
    out = tmp_path / 'out.mcap'
    proc = _run('recover', path, '-o', out, cwd=tmp_path)
    assert proc.returncode == 0 and 'Traceback' not in proc.stderr, proc.stderr
    assert fingerprint(path) == before
    with RunReader(out) as run:
        assert run.profile == profile
        assert run.statistics.message_count > 0


def test_replay_plays_a_mixed_file_once_the_foreign_channel_is_excluded(tmp_path, context):
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from geometry_msgs.msg import PointStamped
    from gear_dyn_ros.recording.schemas import message_definition
    from gear_dyn_ros.ros.replay import ReplayError, ReplayNode
    path = tmp_path / 'mixed.mcap'
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='mixed')
        good = w.register_channel('/points', 'cdr', w.register_schema(
            'geometry_msgs/msg/PointStamped', 'ros2msg',
            message_definition('geometry_msgs/msg/PointStamped').encode()))
        bad = w.register_channel('/json', 'json', w.register_schema('j', 'jsonschema', b'{}'))
        for i in range(5):
            w.add_message(good, log_time=i, data=serialize_message(PointStamped()),
                          publish_time=i)
            w.add_message(bad, log_time=i, data=b'{}', publish_time=i)
        w.finish()
    with pytest.raises(ReplayError, match=r'/json \(json, jsonschema\)'):
        ReplayNode(str(path), rate=0.0, context=context)
    replay = ReplayNode(str(path), rate=0.0, context=context, exclude=['/json'])
    try:
        assert replay.topics == ['/points'] and replay.run() == 5
    finally:
        replay.destroy()
