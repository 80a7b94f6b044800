"""Bad Foxglove settings: clear errors at start-up and live, never a crash (installed node).

A port held by another process leaves the node streaming with an ERROR in /diagnostics; a
live change to a free port brings the server up; a live change to a busy or out-of-range port
is refused with the reason.  Out-of-range at start-up ends the node with a message; the
privilege and host rules are checked on ``validate_settings`` itself.  A non-loopback host is
tried inside a private network namespace (nothing can reach it from outside).
"""

import json
import os
from pathlib import Path
import shlex
import shutil
import signal
import socket
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticStatus
from gear_dyn_ros.ros.foxglove.settings import (FoxgloveSettings, is_loopback, probe_bind,
                                                validate_settings)
from gear_dyn_ros.testing.processes import find_executable
import pytest
import rclpy
from sim_harness import HANG_TIMEOUT, Harness, run_sim, SimProcess
from test_foxglove_node import connect, free_port

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope='module')
def busy_node(tmp_path_factory):
    rclpy.init()
    tmp = tmp_path_factory.mktemp('foxglove_ports')
    holder = socket.socket()
    holder.bind(('127.0.0.1', 0))
    holder.listen(1)
    busy = holder.getsockname()[1]
    h = Harness('gear_dyn_foxglove_ports_test', keys=('samples', 'diagnostics'))
    proc = None
    try:
        proc = SimProcess(['-p', f'foxglove_port:={busy}', '-p', 'real_time_factor:=0.2'],
                          tmp / 'node')
        h.wait_ready()
        h.startup_status = _foxglove_status(h)   # before any test changes the port
        yield proc, h, busy
    finally:
        h.destroy()
        if proc is not None:
            proc.stop(signal.SIGINT)
        holder.close()
        rclpy.shutdown()


def _foxglove_status(h: Harness) -> DiagnosticStatus:
    start = len(h.received['diagnostics'])
    assert h.spin_until(lambda: len(h.received['diagnostics']) > start + 1, HANG_TIMEOUT)
    found = [s for s in h.messages('diagnostics')[-1].status if s.name == 'gear_dyn: foxglove']
    assert len(found) == 1
    return found[0]


def test_port_in_use_at_start_is_an_error_in_diagnostics_and_streaming_goes_on(busy_node):
    proc, h, busy = busy_node
    status = h.startup_status
    assert status.level == DiagnosticStatus.ERROR and 'in use' in status.message, status
    n = len(h.received['samples'])
    assert h.spin_until(lambda: len(h.received['samples']) > n + 10, HANG_TIMEOUT), \
        'stream stalled'
    assert proc.proc.poll() is None
    assert f'127.0.0.1:{busy} is already in use' in proc.log()


def test_live_port_changes(busy_node):
    _, h, busy = busy_node
    [r] = h.set(foxglove_port=70000)
    assert not r.successful and 'foxglove_port' in r.reason, r.reason
    port = free_port()
    h.set_ok(foxglove_port=port)
    status = _foxglove_status(h)
    assert status.level == DiagnosticStatus.OK and f'127.0.0.1:{port}' in status.message
    client = connect(port, timeout=HANG_TIMEOUT)
    try:
        assert 'time' in client.server_info['capabilities']
    finally:
        client.close()
    [r] = h.set(foxglove_port=busy)
    assert not r.successful and 'already in use' in r.reason, r.reason
    assert h.get(['foxglove_port'])['foxglove_port'] == port
    h.set_ok(foxglove_port=0)
    status = _foxglove_status(h)
    assert status.level == DiagnosticStatus.OK and status.message.startswith('off'), status


def test_port_change_through_the_protocol_itself(busy_node):
    """The server restarts on a port set by one of its own clients (and still answers it)."""
    _, h, _ = busy_node
    first, second = free_port(), free_port()
    h.set_ok(foxglove_port=first)
    client = connect(first, timeout=HANG_TIMEOUT)
    try:
        reply = client.set_parameters([{'name': '/gear_dyn.foxglove_port', 'value': second}],
                                      'move')
        assert reply == {'/gear_dyn.foxglove_port': second}
    finally:
        client.close()
    assert h.get(['foxglove_port'])['foxglove_port'] == second
    moved = connect(second, timeout=HANG_TIMEOUT)
    try:
        assert 'parameters' in moved.server_info['capabilities']
    finally:
        moved.close()
    h.set_ok(foxglove_port=0)


def test_out_of_range_port_at_start_up_exits_with_a_message(gear_dyn_domain):
    out = run_sim(gear_dyn_domain, '-p', 'foxglove_port:=70000', timeout=300)
    assert out.returncode != 0
    assert 'foxglove_port' in (out.stdout + out.stderr)


@pytest.mark.parametrize('settings, words', [
    (FoxgloveSettings(port=70000), 'outside 0..65535'),
    (FoxgloveSettings(port=-1), 'outside 0..65535'),
    (FoxgloveSettings(port=8765, host='gearbox.local'), 'not an IP address'),
    (FoxgloveSettings(port=8765, host=''), 'empty'),
])
def test_validate_settings_reasons(settings, words):
    assert words in validate_settings(settings)


def test_privileged_port_needs_rights():
    s = FoxgloveSettings(port=80)
    reason = validate_settings(s, may_bind_privileged=lambda: False, privileged_below=1024)
    assert 'privileged' in reason and 'CAP_NET_BIND_SERVICE' in reason
    assert validate_settings(s, may_bind_privileged=lambda: True, privileged_below=1024) is None
    assert validate_settings(FoxgloveSettings(port=8765), may_bind_privileged=lambda: False,
                             privileged_below=1024) is None


def test_probe_bind_reports_a_busy_port():
    with socket.socket() as holder:
        holder.bind(('127.0.0.1', 0))
        holder.listen(1)
        reason = probe_bind('127.0.0.1', holder.getsockname()[1])
    assert reason and 'already in use' in reason
    assert 'not an address of this machine' in probe_bind('192.0.2.123', 0)


def test_remote_control_policy():
    assert is_loopback('127.0.0.1') and is_loopback('::1') and is_loopback('localhost')
    assert is_loopback('::ffff:127.0.0.1') and not is_loopback('0.0.0.0')
    local = FoxgloveSettings(port=1)
    assert local.parameters_on and local.services_on
    remote = FoxgloveSettings(port=1, host='0.0.0.0')
    assert not remote.parameters_on and not remote.services_on
    allowed = FoxgloveSettings(port=1, host='0.0.0.0', allow_remote_control=True)
    assert allowed.parameters_on and allowed.services_on
    assert not FoxgloveSettings(port=1, allow_parameters=False).parameters_on


def _netns_available() -> bool:
    if shutil.which('unshare') is None or shutil.which('ip') is None:
        return False
    return subprocess.run(['unshare', '-n', 'true'], capture_output=True).returncode == 0


@pytest.mark.skipif(not _netns_available(), reason='needs unshare -n (root) for a private '
                    'network namespace, so that a non-loopback bind exposes nothing')
@pytest.mark.parametrize('remote_control', [False, True])
def test_non_loopback_host_warns_and_drops_control(remote_control, tmp_path, gear_dyn_domain):
    """In a namespace with only ``lo``, bind 0.0.0.0 as a user naming another host would
    (the probe starts the node the kit finds, in the test's domain, with the kit's Child)."""
    command = json.dumps(find_executable('sim'))
    script = (f'ip link set lo up && exec {sys.executable} {HERE / "foxglove_netns_probe.py"} '
              f'{shlex.quote(command)} {int(remote_control)} {tmp_path / "sim.log"}')
    env = gear_dyn_domain.env(extra={'PYTHONPATH': os.pathsep.join([str(HERE)] + sys.path)})
    out = subprocess.run(['unshare', '-n', 'sh', '-c', script], capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode == 0, out.stdout + out.stderr
    info = json.loads(out.stdout.strip().splitlines()[-1])
    log = (tmp_path / 'sim.log').read_text()
    assert 'no authentication' in log
    caps = set(info['capabilities'])
    assert 'time' in caps
    assert ('parameters' in caps) is remote_control
    assert ('services' in caps) is remote_control
    assert info['channels'] > 5
