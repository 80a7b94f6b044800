"""Mutated and truncated MCAP files against the reader, recover, replay and analyze (issue 9).

Each example takes a small complete recording of our writer (zstd chunks, metadata, parameter
events), damages it (cut, flipped bytes, a spliced or dropped slice, a rewritten length field)
and hands it to a tool.  The tools may succeed or refuse, but only through their documented
error (``McapReadError``, ``ReplayError``, a failed ``RecoveryReport``, a non-zero exit code):
never another exception, and never a change to the input file.  Examples are few and the
recording small, so the suite runs in well under a minute.  ``GEAR_DYN_FUZZ_SCALE=20`` runs
20 times as many random (not derandomised) examples, for a longer hunt outside CI.
"""

import contextlib
import hashlib
import io
import os
from pathlib import Path
import tempfile

from bad_files import small_recording
from hypothesis import HealthCheck, settings, strategies as st
from hypothesis import event, given
from mcap.reader import make_reader

from gear_dyn_ros.cli.analyze import main as analyze_main
from gear_dyn_ros.recording.reader import McapReadError, RunReader
from gear_dyn_ros.recording.recover import recover
from gear_dyn_ros.ros.replay import ReplayError, ReplayNode

BASE = small_recording(6)
SCALE = float(os.environ.get('GEAR_DYN_FUZZ_SCALE', '0') or 0)
BASE_SETTINGS = settings(deadline=None, derandomize=not SCALE, database=None,
                         suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                HealthCheck.too_slow])


def fuzz(examples):
    """Bounded in time for CI: a fixed number of derandomised examples."""
    return settings(BASE_SETTINGS, max_examples=int(examples * (SCALE or 1)))


DAMAGES = st.lists(st.tuples(
    st.sampled_from(['cut', 'flip', 'splice', 'drop', 'length']),
    st.integers(0, 2**16 - 1),                  # where, as a fraction of the length
    st.integers(0, 2**16 - 1),                  # how much / which value
    st.binary(max_size=64)), min_size=1, max_size=3)
WILD_LENGTHS = (0, 1, 2**31, 2**63, 2**64 - 1)


def damaged(ops):
    """BASE with the damages applied in order (a small repr for failing examples)."""
    data = bytearray(BASE)
    for kind, where, amount, blob in ops:
        n = len(data)
        if n < 2:
            break
        at = where * n >> 16
        if kind == 'cut':
            data = data[:at]
        elif kind == 'flip':
            data[at] ^= 1 + amount % 255
        elif kind == 'splice':
            data[at:at] = blob or b'\x00'
        elif kind == 'drop':
            del data[at:at + 1 + amount % 256]
        else:                  # a record length (8 bytes after an opcode) set to a wild value
            at = min(at, max(0, n - 9))
            wild = WILD_LENGTHS[amount % len(WILD_LENGTHS)] if amount % 6 else n
            data[at + 1:at + 9] = wild.to_bytes(8, 'little')
    return bytes(data)


@contextlib.contextmanager
def on_disk(data):
    """The damaged bytes as a read-only file; the test fails if anyone changed them."""
    folder = Path(tempfile.mkdtemp(prefix='gear_dyn_fuzz_'))
    path = folder / 'damaged.mcap'
    path.write_bytes(data)
    path.chmod(0o444)
    digest = hashlib.sha256(data).hexdigest()
    try:
        yield path
        assert hashlib.sha256(path.read_bytes()).hexdigest() == digest, 'input changed'
    finally:
        for root, dirs, files in os.walk(folder, topdown=False):
            for name in files:
                os.chmod(os.path.join(root, name), 0o644)
                os.unlink(os.path.join(root, name))
            for name in dirs:
                os.rmdir(os.path.join(root, name))
        os.rmdir(folder)


def _read_everything(run):
    topics = run.topics
    for topic in topics:
        run.qos(topic)
        run.count(topic)
    run.samples()
    run.poincare()
    run.events()
    run.parameter_changes()
    for _ in run.decoded():
        pass
    return topics


@fuzz(200)
@given(ops=DAMAGES)
def test_reader_raises_only_its_own_error(ops):
    with on_disk(damaged(ops)) as path:
        for allow in (False, True):
            try:
                with RunReader(path, allow_truncated=allow) as run:
                    _read_everything(run)
                event(f'allow_truncated={allow}: read')
            except McapReadError as exc:
                assert str(exc).startswith(str(path)) and '\n' not in str(exc)
                event(f'allow_truncated={allow}: refused')


@fuzz(100)
@given(ops=DAMAGES)
def test_recover_reports_instead_of_raising(ops):
    with on_disk(damaged(ops)) as path:
        out = path.parent / 'out.mcap'
        report = recover(str(path), str(out))
        event('recovered' if report.ok else 'refused')
        if not report.ok:
            assert report.error and not out.exists()
            assert not [p for p in os.listdir(path.parent) if p.endswith('.part')]
            return
        with open(out, 'rb') as f:             # an independent reader accepts the result
            reader = make_reader(f, validate_crcs=True)
            n = sum(1 for _ in reader.iter_messages(log_time_order=False))
            assert reader.get_summary().statistics.message_count == n == report.messages
        try:                                   # ours reads it or says why (a damaged schema
            with RunReader(out) as run:        # outside a chunk has no CRC to catch it)
                _read_everything(run)
        except McapReadError as exc:
            assert '\n' not in str(exc)


@fuzz(25)
@given(ops=DAMAGES)
def test_analyze_exits_with_a_code_never_an_exception(ops, capsys):
    with on_disk(damaged(ops)) as path:
        code = analyze_main([str(path), '--lyapunov-periods', '0', '--transient', '1',
                             '--out', str(path.parent / 'analysis')])
        err = capsys.readouterr().err
        event(f'exit {code}')
        assert code in (0, 2)
        if code:
            assert err.startswith('analyze: ') and err.count('\n') == 1


@fuzz(30)
@given(ops=DAMAGES)
def test_replay_refuses_or_plays_never_crashes(ops, context):
    with on_disk(damaged(ops)) as path:
        for allow in (False, True):
            try:
                replay = ReplayNode(str(path), rate=0.0, context=context,
                                    node_name='gear_dyn_fuzz_replay', allow_truncated=allow)
            except ReplayError as exc:
                assert '\n' not in str(exc)
                continue
            try:
                replay.run()
            except McapReadError:
                pass
            finally:
                replay.destroy()


def test_the_undamaged_recording_passes_every_tool(tmp_path, context, capsys):
    """The base of the fuzzing is itself good: the properties above are not vacuous."""
    path = tmp_path / 'good.mcap'
    path.write_bytes(BASE)
    with RunReader(path) as run:
        assert len(_read_everything(run)) >= 6 and len(run.samples()) == 6 * 64
    assert recover(str(path), str(tmp_path / 'copy.mcap')).messages == len(list(
        make_reader(io.BytesIO(BASE)).iter_messages()))
    replay = ReplayNode(str(path), rate=0.0, context=context)
    try:
        assert replay.run() > 0
    finally:
        replay.destroy()
    assert analyze_main([str(path), '--lyapunov-periods', '0', '--transient', '1',
                         '--out', str(tmp_path / 'a')]) == 0
