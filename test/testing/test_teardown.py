"""No node and no domain lock outlives a test: passed, failed, or its pytest killed.

An inner pytest (a subprocess, the plugin loaded from its entry point as for any user) starts
``gear_dyn_sim`` 20 times in a row on 2 xdist workers, a quarter of the tests failing after
the start; a second inner pytest, also on 2 workers, is killed with SIGKILL while each worker's
test holds a running node (no finalizer and no atexit run: the xdist workers lose their
controller and exit, and the kernel's parent-death signal stops the nodes).  Every node the
inner runs started inherits a marker variable, so afterwards a scan of the host's processes
finds any that survived, whoever its parent became.
"""

import os
import signal
import subprocess
import sys
import time
import uuid

from gear_dyn_ros.testing.domain import DomainClaim, is_held
from inner_runs import assert_no_process_left, records
import psutil
import pytest

MARK = 'GEAR_DYN_TEARDOWN_TEST'
INNER = '''
import json, os, time
import pytest

def note(sim, i):
    with open(os.environ['RECORD'], 'a') as f:
        f.write(json.dumps({'i': i, 'pid': sim.child.pid, 'domain': sim.domain.id}) + '\\n')

@pytest.mark.parametrize('i', range(int(os.environ.get('STARTS', '20'))))
def test_start(gear_dyn_sim, i):
    sim = gear_dyn_sim()
    note(sim, i)
    if os.environ.get('HANG'):
        open(os.environ['HANG'] + f'.{i}', 'w').close()
        time.sleep(3600)            # killed here by the outer test
    sim.advance_to(0.002)
    if i % 4 == 1:
        assert sim.stop() == 0
    elif i % 4 == 2:
        raise AssertionError('a failing test: its node is stopped all the same')
'''
WAIT_GONE_S = 120.0         # a node that got SIGTERM mid-start finishes loading, then exits


def inner_pytest(tmp_path, mark, env_extra, args):
    (tmp_path / 'test_inner.py').write_text(INNER)
    env = dict(os.environ, **{MARK: mark, 'RECORD': str(tmp_path / 'record.jsonl')},
               **env_extra)
    env.pop('PYTEST_ADDOPTS', None)
    cmd = [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', '--rootdir',
           str(tmp_path), str(tmp_path / 'test_inner.py'), *args]
    return subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def assert_nothing_left(mark, recs):
    assert_no_process_left(MARK, mark, recs, WAIT_GONE_S)
    for domain in {rec['domain'] for rec in recs}:
        # free now: the lock went with its holder (another process may claim it later)
        assert not is_held(domain) or _claimed_by_someone_else(domain), domain


def _claimed_by_someone_else(domain: int) -> bool:
    """A held lock that is no inner run's: another test process took the id since."""
    claim = None
    try:
        claim = DomainClaim.claim(ids=[domain])
    except RuntimeError:
        return True
    finally:
        if claim is not None:
            claim.release()
    return False


@pytest.mark.slow
def test_twenty_starts_on_two_workers_leave_nothing(tmp_path):
    mark = uuid.uuid4().hex
    proc = inner_pytest(tmp_path, mark, {'STARTS': '20'}, ['-p', 'xdist', '-n', '2'])
    out, _ = proc.communicate(timeout=1800)
    recs = records(tmp_path / 'record.jsonl')
    assert len(recs) == 20, out[-3000:]
    # 5 tests fail on purpose (i % 4 == 2); the other 15 pass
    assert proc.returncode == 1 and '5 failed, 15 passed' in out, out[-3000:]
    assert len({r['pid'] for r in recs}) == 20
    assert_nothing_left(mark, recs)


@pytest.mark.slow
def test_killed_pytest_leaves_nothing(tmp_path):
    mark = uuid.uuid4().hex
    hang = tmp_path / 'hanging'
    proc = inner_pytest(tmp_path, mark, {'STARTS': '2', 'HANG': str(hang)},
                        ['-p', 'xdist', '-n', '2'])
    deadline = time.monotonic() + 900
    while not all((tmp_path / f'hanging.{i}').exists() for i in range(2)):
        assert proc.poll() is None, proc.stdout.read()[-3000:]
        assert time.monotonic() < deadline, 'the inner tests never started their nodes'
        time.sleep(0.1)
    recs = records(tmp_path / 'record.jsonl')
    assert len(recs) == 2
    for rec in recs:            # both nodes run, both domains are held: mid-test
        assert psutil.Process(rec['pid']).is_running() and is_held(rec['domain'])
    proc.send_signal(signal.SIGKILL)            # the controller: no finalizer, no atexit
    proc.wait()
    assert_nothing_left(mark, recs)
