"""The domain claim and the child-process guard, with real processes and real signals."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from gear_dyn_ros.testing.domain import DOMAIN_IDS, DomainClaim, is_held, NoFreeDomain
from gear_dyn_ros.testing.processes import Child, find_executable
import psutil
import pytest

PREFIX = Path(__file__).resolve().parents[2] / 'install' / 'gear_dyn_ros'


def _python(code: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True,
                            **kw)


def _gone(pid: int, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.05)
    return False


def test_a_claimed_domain_is_held_until_released():
    claim = DomainClaim.claim()
    try:
        assert claim.id in DOMAIN_IDS and is_held(claim.id)
        other = _python('import sys\nfrom gear_dyn_ros.testing.domain import DomainClaim, '
                        'NoFreeDomain\ntry:\n    DomainClaim.claim(ids=[int(sys.argv[1])])\n'
                        'except NoFreeDomain:\n    print("busy")\n'.replace(
                            'sys.argv[1]', str(claim.id)))
        assert other.communicate(timeout=60)[0].strip() == 'busy'
        env = claim.env(base={'ROS_STATIC_PEERS': '10.0.0.5', 'ROS_DOMAIN_ID': '0'})
        assert env['ROS_DOMAIN_ID'] == str(claim.id)
        assert env['ROS_STATIC_PEERS'] == '10.0.0.5'                   # the user's choice
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'     # the default
    finally:
        claim.release()
    with pytest.raises(NoFreeDomain):
        held = DomainClaim.claim(ids=[claim.id])
        try:
            DomainClaim.claim(ids=[claim.id])
        finally:
            held.release()


def test_the_kernel_releases_a_killed_holders_lock():
    holder = _python('from gear_dyn_ros.testing.domain import DomainClaim\nimport time\n'
                     'c = DomainClaim.claim()\nprint(c.id, flush=True)\ntime.sleep(600)\n')
    domain = int(holder.stdout.readline())
    assert is_held(domain)
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert not is_held(domain)


def test_the_installed_executable_first_then_the_entry_point(tmp_path):
    assert find_executable('sim') == [str(PREFIX / 'lib' / 'gear_dyn_ros' / 'sim')]
    # no prefix, no ament index entry, no script on PATH: the distribution's entry point
    env = dict(os.environ, AMENT_PREFIX_PATH=str(tmp_path), PATH='/usr/bin:/bin')
    env.pop('GEAR_DYN_ROS_PREFIX', None)
    out = _python('import json\nfrom gear_dyn_ros.testing.processes import find_executable\n'
                  'print(json.dumps(find_executable("replay")))', env=env)
    import json
    cmd = json.loads(out.communicate(timeout=60)[0])
    assert cmd[0] == sys.executable and cmd[1] == '-c'
    assert 'gear_dyn_ros' in cmd[2] and 'replay' in cmd[2]
    res = subprocess.run(cmd + [str(tmp_path / 'none.mcap')], env=env, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 1 and res.stderr.startswith('replay: '), res.stderr


def test_stop_ends_the_whole_process_group(tmp_path):
    child = Child(['sh', '-c', 'sleep 300 & echo $! ; wait'], os.environ, tmp_path / 'sh.log')
    deadline = time.monotonic() + 30
    while not child.log().strip() and time.monotonic() < deadline:
        time.sleep(0.05)
    grandchild = int(child.log().split()[0])
    assert psutil.pid_exists(grandchild)
    assert child.stop(signal.SIGTERM) == -signal.SIGTERM
    assert _gone(grandchild)


def test_a_child_dies_with_the_process_that_started_it(tmp_path):
    parent = _python('import os, time\nfrom gear_dyn_ros.testing.processes import Child\n'
                     f'c = Child(["sleep", "300"], os.environ, {str(tmp_path / "s.log")!r})\n'
                     'print(c.pid, flush=True)\ntime.sleep(600)\n')
    pid = int(parent.stdout.readline())
    assert psutil.Process(pid).is_running()
    parent.send_signal(signal.SIGKILL)          # no atexit: the parent-death signal alone
    parent.wait()
    assert _gone(pid)
