"""``gear_dyn_sim`` started 20 times in a row, the pytest process killed once mid-test:
afterwards no gear_dyn process and no held domain lock is left.

An inner pytest (a subprocess, one process, no xdist: the starts come one after the other,
the plugin loaded from its entry point as for any user) starts the node in each of its tests.
At start number KILL_AT the test holds its running node and the outer test sends the inner
pytest SIGKILL: no finalizer and no atexit hook run, only the kernel's parent-death signal
stops the node.  Right after, nothing of that run may be left; then a second inner pytest
makes the remaining starts, up to 20 in all, and nothing may be left after it either.  Every
process of the inner runs inherits a marker variable, so a scan of the host's processes finds
any survivor whoever its parent became; the domain locks are probed by claiming them.
"""

import os
import signal
import subprocess
import sys
import time
import uuid

from gear_dyn_ros.testing.domain import is_held, lock_path
from inner_runs import assert_no_process_left, mark_of, records
import psutil
import pytest

STARTS = 20
KILL_AT = 7                 # the start during which the inner pytest is killed
MARK = 'GEAR_DYN_TWENTY_STARTS_TEST'
INNER = '''
import json, os, time
import pytest

FIRST, KILL_AT = int(os.environ['FIRST']), int(os.environ.get('KILL_AT', '-1'))

@pytest.mark.parametrize('i', range(FIRST, int(os.environ['STARTS'])))
def test_start(gear_dyn_sim, i):
    sim = gear_dyn_sim()
    with open(os.environ['RECORD'], 'a') as f:
        f.write(json.dumps({'i': i, 'pid': sim.child.pid, 'domain': sim.domain.id}) + '\\n')
    if i == KILL_AT:
        open(os.environ['HANG'], 'w').close()
        time.sleep(3600)            # killed here by the outer test
    assert sim.advance_to(0.002) >= 0.002
'''
GONE_S = 120.0              # a node that got SIGTERM mid-start finishes loading, then exits
RUN_S = 1800.0


def inner_pytest(tmp_path, mark, **env_extra):
    (tmp_path / 'test_inner.py').write_text(INNER)
    env = dict(os.environ, **{MARK: mark, 'RECORD': str(tmp_path / 'record.jsonl'),
                              'HANG': str(tmp_path / 'hanging'), 'STARTS': str(STARTS)},
               **{k: str(v) for k, v in env_extra.items()})
    env.pop('PYTEST_ADDOPTS', None)
    cmd = [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', '-p', 'no:xdist',
           '--rootdir', str(tmp_path), str(tmp_path / 'test_inner.py')]
    return subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def lock_holders(domain):
    """The processes that have ``domain``'s lock file open (an flock lives in an open file)."""
    path = lock_path(domain)
    out = []
    for proc in psutil.process_iter(['pid']):
        try:
            if any(f.path == path for f in proc.open_files()):
                out.append(proc)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    return out


def assert_nothing_left(mark, recs):
    assert_no_process_left(MARK, mark, recs, GONE_S)
    for domain in sorted({rec['domain'] for rec in recs}):
        holders = lock_holders(domain)
        assert not [p.pid for p in holders if mark_of(p, MARK) == mark], domain
        # free, or held by a process of someone else that claimed the id since
        assert not is_held(domain) or any(mark_of(p, MARK) != mark for p in holders), domain


@pytest.mark.slow
def test_twenty_starts_in_a_row_with_one_kill_leave_nothing(tmp_path):
    mark = uuid.uuid4().hex
    first = inner_pytest(tmp_path, mark, FIRST=0, KILL_AT=KILL_AT)
    deadline = time.monotonic() + RUN_S
    while not (tmp_path / 'hanging').exists():
        assert first.poll() is None, first.stdout.read()[-3000:]
        assert time.monotonic() < deadline, 'the inner run never reached the start to kill'
        time.sleep(0.1)
    recs = records(tmp_path / 'record.jsonl')
    assert [r['i'] for r in recs] == list(range(KILL_AT + 1))
    hanging = recs[-1]          # mid-test: its node runs and its domain is held
    assert psutil.Process(hanging['pid']).is_running() and is_held(hanging['domain'])
    first.send_signal(signal.SIGKILL)
    first.wait()
    first.stdout.close()
    assert_nothing_left(mark, recs)

    rest = inner_pytest(tmp_path, mark, FIRST=KILL_AT + 1)
    out, _ = rest.communicate(timeout=RUN_S)
    assert rest.returncode == 0 and f'{STARTS - KILL_AT - 1} passed' in out, out[-3000:]
    recs = records(tmp_path / 'record.jsonl')
    assert [r['i'] for r in recs] == list(range(STARTS))
    assert len({r['pid'] for r in recs}) == STARTS
    assert_nothing_left(mark, recs)
