"""Issue 9's node attacks, made permanent: every value inside a declared range works at
bounded cost, heavy sets do not freeze the node, start-up refuses what live refuses,
record_path tells the truth, and a stall stays visible.

The node is the installed ``sim`` executable (real process, real DDS, real services), except
for the property test, which drives an in-process SimNode's one validation path.  It runs at
real_time_factor 0 and is stepped in simulation time (``stop_time``): "the stream goes on"
is a count of blocks and the sim-clock time of their last sample, never a wall-clock window.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticStatus
from gear_dyn_ros import contract
from gear_dyn_ros.model import GearParams, spec
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.ros.node import pacing, sim_node
from gear_dyn_ros.ros.settings import FoxgloveParameters, NodeSettings, RecordingSettings
from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
import rclpy
from rcl_interfaces.srv import DescribeParameters
from rclpy.context import Context
from rclpy.parameter import Parameter
from sim_harness import HANG_TIMEOUT, Harness, run_sim, SimProcess, START_TIMEOUT
from std_srvs.srv import Trigger

LIVE_CLASSES = (GearParams, NodeSettings)
PORT_SPEC = FoxgloveParameters  # its live port gets its own tests (test_foxglove_ports.py)


def _bounds_cases():
    """(name, value) at both ends of every live numeric parameter's declared range."""
    cases = []
    for name, default, s in spec.iter_specs(LIVE_CLASSES):
        kind = spec.kind_of(default)
        if s.read_only or s.lo is None or kind not in ('float', 'int', 'float_array'):
            continue
        # An open end is declared as the nearest accepted double (ros/parameters.descriptor).
        ends = (math.nextafter(s.lo, s.hi) if s.lo_open else s.lo,
                math.nextafter(s.hi, s.lo) if s.hi_open else s.hi)
        for v in ends:
            if kind == 'int':
                v = int(v)
            elif kind == 'float_array':
                v = [float(v)] * (s.lengths[-1] if s.lengths else len(default))
            else:
                v = float(v)
            cases.append((name, v))
    return cases


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('robust')
    # Stepped (_streaming): the extremes (200 kHz sample rate, 100 000 steps per period)
    # stream a few chunks at a time, so a Python subscriber on a loaded machine never has to
    # drain hundreds of MB/s, and nothing depends on how fast the machine is.
    rclpy.init()
    h = Harness('gear_dyn_robust_test', keys=('samples', 'diagnostics'))
    proc = None
    try:
        # The kit's folder (parameter files, log) is not ``tmp``, which the record_path test
        # lists.
        proc = SimProcess(['-p', 'omega_h:=0.5', '-p', 'real_time_factor:=0.0',
                           '-p', 'paused:=true'], tmp_path_factory.mktemp('robust_sim'))
        h.wait_ready()
        yield proc, h, tmp
    finally:
        h.destroy()
        rclpy.shutdown()
        if proc is not None:
            proc.stop(signal.SIGINT)


def _plain(value):
    """A value read back by GetParameters, as SetParameters takes it again."""
    if isinstance(value, (bool, int, float, str)):
        return value
    values = [float(v) for v in (value if value is not None else [])]
    # An empty list has no inferable type: say it is a double array.
    return values or Parameter('', Parameter.Type.DOUBLE_ARRAY, []).to_parameter_msg()


def _last_sample_time(h: Harness) -> float:
    """Simulation time [s] of the newest sample received (0 before the first)."""
    for data in reversed(h.received['samples']):
        cloud = cloud_decode.decode(data)
        if cloud.width:
            return float(cloud.column('t')[-1])
    return 0.0


def _run_on(h: Harness, chunks: float) -> float:
    """Let the node run ``chunks`` chunk durations past what it has streamed (and past the
    previous stop) and hold there; the stop time [s].  Does not wait."""
    cfg = h.get(['chunk_duration'])
    stop = max(_last_sample_time(h), getattr(h, 'stop', 0.0)) + chunks * cfg['chunk_duration']
    h.stop = stop
    h.set_ok(stop_time=stop, paused=False)
    return stop


def _streaming(h: Harness, blocks: int = 3, timeout: float = HANG_TIMEOUT) -> bool:
    """Step ``blocks`` chunks on in simulation time; True once ``blocks`` more blocks have
    arrived and their last sample is within a sample period of the stop (sim-clock stamps).
    A node that ran on by itself (``stop_time`` 0) is held where it is; the blocks it sent
    meanwhile count.  The time-out only ends a hang."""
    n = len(h.received['samples'])
    stop = _run_on(h, blocks)
    period = 1.0 / h.get(['sample_rate'])['sample_rate']
    return h.spin_until(lambda: len(h.received['samples']) >= n + blocks
                        and _last_sample_time(h) >= stop - period - 1e-9, timeout)


def _status(h: Harness, name: str, start: int) -> DiagnosticStatus:
    assert h.spin_until(lambda: len(h.received['diagnostics']) > start, HANG_TIMEOUT)
    msg = h.messages('diagnostics')[-1]
    return next(s for s in msg.status if s.name == f'gear_dyn: {name}')


def test_describe_never_advertises_a_value_the_node_refuses(node):
    """Each end of each declared range is accepted live, and the node goes on streaming."""
    _, h, _ = node
    client = h.node.create_client(DescribeParameters, contract.NODE + '/describe_parameters')
    assert client.wait_for_service(timeout_sec=HANG_TIMEOUT)
    cases = _bounds_cases()
    names = sorted({n for n, _ in cases})
    described = h.call(client, DescribeParameters.Request(names=names)).descriptors
    declared = {d.name: d for d in described}
    before = h.get(names)
    for name, value in cases:
        d = declared[name]
        rng = (d.integer_range or d.floating_point_range)[0]
        first = value[0] if isinstance(value, list) else value
        assert rng.from_value <= first <= rng.to_value, (name, value)
        (result,) = h.set(**{name: value})
        assert result.successful, (name, value, result.reason)
        assert _streaming(h, 1), f'stream stalled after {name} = {value}'
        restore = _plain(before[name])
        if not isinstance(restore, (bool, int, float, str, list)):
            restore.name = name
        h.set_ok(**{name: restore})
    assert _streaming(h)


def test_heavy_set_keeps_services_answering(node):
    """steps_per_period = 100000 at omega_h = 2 (1.5e8 steps per simulated second): the work
    is cut into pieces, so parameter and recording services are answered meanwhile."""
    _, h, _ = node
    h.set_ok(steps_per_period=100000, omega_h=2.0)
    trigger = h.node.create_client(Trigger, contract.NODE + '/stop_recording')
    assert trigger.wait_for_service(timeout_sec=HANG_TIMEOUT)
    n = len(h.received['samples'])
    _run_on(h, 10)                  # 0.1 s of simulation: 1.5e7 steps to work through
    for _ in range(10):
        assert h.get(['steps_per_period'])['steps_per_period'] == 100000
        reply = h.call(trigger, Trigger.Request(), timeout=HANG_TIMEOUT)
        assert not reply.success and reply.message == 'not recording'
    assert h.spin_until(lambda: len(h.received['samples']) > n, HANG_TIMEOUT), \
        'no block at all'
    h.set_ok(steps_per_period=256, omega_h=0.5)
    assert _streaming(h)


def test_record_path_tells_the_truth(node):
    _, h, tmp = node
    blocker = tmp / 'a_file'
    blocker.write_text('x')
    for bad, word in ((str(blocker / 'sub' / 'x.mcap'), 'not a folder'),
                      ('   ', 'white space'),
                      ('/proc/gear_dyn_nope/x.mcap', 'cannot create'),
                      (str(tmp / ('n' * 300) / 'x.mcap'), 'bytes long')):
        (result,) = h.set(record_path=bad)
        assert not result.successful and word in result.reason, (bad, result.reason)
    assert not (tmp / ('n' * 10)).exists() and sorted(p.name for p in tmp.iterdir()) == \
        ['a_file']                                      # nothing was created
    assert h.get(['record_path'])['record_path'] == ''
    start = h.node.create_client(Trigger, contract.NODE + '/start_recording')
    stop = h.node.create_client(Trigger, contract.NODE + '/stop_recording')
    assert start.wait_for_service(timeout_sec=HANG_TIMEOUT)
    cwd_files = set(os.listdir(os.getcwd()))
    reply = h.call(start, Trigger.Request())
    assert reply.success, reply.message
    try:
        shown = h.get(['record_path'])['record_path']
        assert shown == reply.message and os.path.isfile(shown)   # the file being written
        assert _streaming(h)
    finally:
        reply = h.call(stop, Trigger.Request())
    assert reply.success
    assert h.get(['record_path'])['record_path'] == ''
    os.unlink(shown)
    assert set(os.listdir(os.getcwd())) == cwd_files


STALL_REPORTS = 20     # /diagnostics reports within which a stall must show


def test_a_stall_stays_visible_until_a_parameter_changes(node):
    """A set whose rest state diverges in its first step stays ERROR window after window."""
    _, h, _ = node
    h.set_ok(omega_h=0.01, steps_per_period=8, lambda_e=100.0)
    h.set_ok(stop_time=0.0, paused=False)    # running (not held), each window tries again
    # Reports already on their way, or windows before the first failed try, still say OK (a
    # loaded machine delays both by more than one window): the stall must show within
    # STALL_REPORTS reports, and from then on every report shows it.
    seen = len(h.received['diagnostics'])
    levels = [_status(h, 'dynamics', seen).level]
    while levels[-1] != DiagnosticStatus.ERROR and len(levels) < STALL_REPORTS:
        levels.append(_status(h, 'dynamics', seen + len(levels)).level)
    first = len(levels)
    for k in range(3):
        levels.append(_status(h, 'dynamics', seen + first + k).level)
    assert levels[first - 1:] == [DiagnosticStatus.ERROR] * 4, levels
    h.set_ok(omega_h=0.5, steps_per_period=256, lambda_e=0.3)
    seen = len(h.received['diagnostics'])
    assert h.spin_until(lambda: _status(h, 'dynamics', seen).level == DiagnosticStatus.OK,
                        HANG_TIMEOUT)
    assert _streaming(h)


# -- start-up -----------------------------------------------------------------------------------

def _start(domain, args, tmp: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """The installed node as the kit finds it, in the test's domain, run to its exit."""
    return run_sim(domain, *args, '-p', 'stop_time:=0.001', timeout=timeout, cwd=tmp)


@pytest.mark.parametrize('content, word', [
    ('gear_dyn:\n  ros__parameters:\n    steps_per_period: 512.0\n', 'integer'),
    ('gear_dyn:\n  ros__parameters:\n    omega_h: 2\n', 'floating point'),
    ('gear_dyn:\n  ros__parameters:\n    record_compression: gzip\n', 'record_compression'),
    ('gear_dyn:\n  ros__parameters:\n    record_flush_interval: .inf\n', 'finite'),
    ('gear_dyn: [1, 2\n', 'YAML'),
    ('- just\n- a list\n', 'ros__parameters'),
])
def test_bad_parameter_files_exit_2_with_the_reason(tmp_path, gear_dyn_domain, content, word):
    path = tmp_path / 'p.yaml'
    path.write_text(content)
    res = _start(gear_dyn_domain, ['--params-file', str(path)], tmp_path)
    assert res.returncode == 2, res.stderr
    assert word in res.stderr and 'Traceback' not in res.stderr, res.stderr


@pytest.mark.parametrize('which', ['missing', 'directory'])
def test_missing_or_directory_parameter_file_exits_2(tmp_path, gear_dyn_domain, which):
    path = tmp_path / 'nope.yaml' if which == 'missing' else tmp_path
    res = _start(gear_dyn_domain, ['--params-file', str(path)], tmp_path)
    assert res.returncode == 2 and 'Traceback' not in res.stderr, res.stderr
    assert ('no such file' if which == 'missing' else 'directory') in res.stderr


def test_unknown_keys_are_named_in_a_warning(tmp_path, gear_dyn_domain):
    path = tmp_path / 'p.yaml'
    path.write_text('gear_dyn:\n  ros__parameters:\n    omega_hh: 1.6\n')
    # A domain of the test's own: the module's node, also /gear_dyn, lives in the session's.
    proc = SimProcess(['--params-file', str(path), '-p', 'no_such:=1', '-p', 'paused:=true'],
                      domain=gear_dyn_domain)
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while 'unknown parameter(s)' not in proc.log() and proc.proc.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        assert proc.stop(signal.SIGTERM) == 0
    log = proc.log()
    assert 'unknown parameter(s) ignored' in log and 'omega_hh' in log and 'no_such' in log


# -- property: the one validation path ----------------------------------------------------------

def _values(name, default, s):
    kind = spec.kind_of(default)
    if kind == 'bool':
        return st.one_of(st.booleans(), st.integers(), st.text(max_size=3))
    if kind == 'str':
        return st.one_of(st.sampled_from(list(s.choices) or ['', 'x']), st.text(max_size=8),
                         st.floats(allow_nan=True))
    lo = -1e6 if s.lo is None else s.lo
    hi = 1e6 if s.hi is None else s.hi
    inside = (st.integers(int(math.ceil(lo)), int(hi)) if kind == 'int'
              else st.floats(lo, hi, allow_nan=False))
    anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                         st.integers(-2**62, 2**62), st.text(max_size=4), st.booleans())
    scalar = st.one_of(inside, inside, anything)
    if kind == 'float_array':
        return st.one_of(st.lists(st.floats(lo, hi, allow_nan=False), min_size=6, max_size=6),
                         st.lists(anything, max_size=8))
    return scalar


LIVE = [(n, d, s) for n, d, s in spec.iter_specs(LIVE_CLASSES + (RecordingSettings,))
        if not s.read_only and n != 'record_path']


@pytest.fixture(scope='module')
def inprocess():
    ctx = Context()
    rclpy.init(context=ctx)
    # Another name: the module's node process is /gear_dyn on the same domain, and two nodes
    # of one name would both offer /gear_dyn/set_parameters to the test's client.
    sim = sim_node.SimNode(context=ctx, parameter_overrides=[Parameter('paused', value=True)],
                           cli_args=['--ros-args', '-r', '__node:=gear_dyn_property_test'])
    yield sim
    sim.destroy_node()
    rclpy.shutdown(context=ctx)


def _param(name, value):
    try:
        return Parameter(name, value=value)
    except (TypeError, ValueError):
        return None


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.data())
def test_random_sets_are_validated_once_and_cost_is_bounded(inprocess, data):
    node = inprocess
    picks = data.draw(st.lists(st.sampled_from(LIVE), min_size=1, max_size=4,
                               unique_by=lambda e: e[0]))
    params = [_param(n, data.draw(_values(n, d, s))) for n, d, s in picks]
    if any(p is None for p in params):
        return
    before_gear, before = node.simulator.params, node.parameter_snapshot()
    result = node.set_parameters_atomically(params)
    if not result.successful:
        assert result.reason
        assert node.simulator.params == before_gear
        assert node.parameter_snapshot() == before       # a rejected set changes nothing
        return
    length = node.pacing.chunk_length()
    if length is None:                                   # holding at stop_time
        return
    steps = length * node.simulator.params.omega_h * node.simulator.derived.omega_n \
        * node.simulator.params.steps_per_period / (2.0 * math.pi)
    assert steps <= pacing.MAX_STEPS_PER_PIECE * (1 + 1e-9) + 1
    chunk = node.simulator.advance(length)                 # one piece: bounded, finite
    assert chunk.diverged or all(math.isfinite(v) for v in chunk.samples.delta.tolist())
    if chunk.diverged:
        node.simulator.reset()
    node.set_parameters([Parameter(n, value=v) for n, v in before.items()
                         if n in {p.name for p in params}])


def test_a_burst_of_parameter_requests_is_answered_in_full(node):
    """201 SetParameters requests in flight at once: every one is answered (the services keep
    1000 requests, like rclpy's parameter services)."""
    _, h, _ = node
    from rcl_interfaces.srv import SetParameters
    from rclpy.qos import qos_profile_parameters
    # A client as deep as the services (rclpy's parameter QoS, 1000): a default client keeps
    # only 10 responses, and under load its own reader drops the rest of a burst.
    client = h.node.create_client(SetParameters, contract.NODE + '/set_parameters',
                                  qos_profile=qos_profile_parameters)
    assert client.wait_for_service(timeout_sec=HANG_TIMEOUT)
    futures = []
    for k in range(201):
        req = SetParameters.Request(parameters=[
            Parameter('zeta', value=0.08 + 1e-4 * (k % 7)).to_parameter_msg()])
        futures.append(client.call_async(req))
    assert h.spin_until(lambda: all(f.done() for f in futures), HANG_TIMEOUT), \
        f'{sum(not f.done() for f in futures)} of 201 requests unanswered'
    assert all(f.result().results[0].successful for f in futures)
    h.set_ok(zeta=0.08)
