"""The installed ``sim`` and ``replay`` as a ROS user runs them: --help, SIGINT at any moment,
and replay's waits for subscribers.

The moments of a signal are found, not timed: "importing" is the moment the process has mapped
an extension module it loads during its imports (``/proc/<pid>/maps``), the others are what
the process says in its log or sends on DDS.  Every run must end with exit 0 and no traceback.
"""

from pathlib import Path
import signal
import subprocess
import time

from gear_dyn_ros.cli import sim as sim_cli
from gear_dyn_ros.cli.reference import HELP_WIDTH
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.testing.plugin import TestDomain
from gear_dyn_ros.testing.processes import find_executable
import pytest

START_S = 300.0             # the first start after a build loads (or compiles) the kernels
DAQ = '/gear_dyn/daq'
CLOUD = 'sensor_msgs/msg/PointCloud2'
# Extension modules mapped while an executable imports (numba's LLVM, rclpy's C core).
LLVMLITE, RCLPY = 'libllvmlite', '_rclpy_pybind11'


def wait_for(predicate, what, child=None, timeout=START_S, poll=0.002):
    deadline = time.monotonic() + timeout
    while not predicate():
        if child is not None and child.poll() is not None:
            pytest.fail(f'the process ended before {what}: {child.log_tail()}')
        assert time.monotonic() < deadline, f'never saw {what}'
        time.sleep(poll)


def mapped(pid, fragment):
    try:
        return fragment in Path(f'/proc/{pid}/maps').read_text()
    except OSError:
        return False


def assert_quiet_exit(child, code):
    log = child.log()
    assert code == 0, log[-3000:]
    assert 'Traceback' not in log and 'KeyboardInterrupt' not in log, log[-3000:]


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """A short recording of the default node (0.2 s of simulation)."""
    folder = tmp_path_factory.mktemp('recording')
    path = folder / 'run.mcap'
    with TestDomain(folder / 'live') as live:
        sim = live.sim({'record_path': str(path)})
        sim.advance_to(0.2)
        assert sim.stop() == 0
    with RunReader(str(path)) as run:
        counts = {t: sum(1 for _ in run.raw_messages([t])) for t in run.topics}
        types = dict(run.topics)
    return path, counts, types


# -- sim --help --------------------------------------------------------------------------------
def test_sim_help_prints_the_usage_and_starts_nothing(gear_dyn_domain):
    env = gear_dyn_domain.env(extra={'COLUMNS': str(HELP_WIDTH + 2)})
    want = sim_cli.build_parser().format_help()
    for args in (['--help'], ['-h'], ['--ros-args', '--help'],
                 ['--ros-args', '-p', 'omega_h:=1.2', '--', '--help']):
        out = subprocess.run(find_executable('sim') + args, env=env, capture_output=True,
                             text=True, timeout=START_S)
        assert out.returncode == 0 and out.stdout == want, (args, out.stdout, out.stderr)
        assert 'streaming at' not in out.stderr and 'Traceback' not in out.stderr
    assert 'gear_dyn' not in [n for n, _ in
                              gear_dyn_domain.session.node.get_node_names_and_namespaces()]
    bad = subprocess.run(find_executable('sim') + ['--bogus'], env=env, capture_output=True,
                         text=True, timeout=START_S)
    assert bad.returncode == 2 and bad.stderr.startswith('sim: unrecognized arguments: --bogus')
    assert len(bad.stderr.strip().splitlines()) == 1 and 'Traceback' not in bad.stderr


# -- SIGINT at any moment ----------------------------------------------------------------------
SIM_ARGS = ['--ros-args', '-p', 'real_time_factor:=1.0', '-p', 'status_period:=0.0']


@pytest.mark.parametrize('moment', ['importing numba', 'importing rclpy', 'node built',
                                    'streaming', 'shutting down'])
def test_sigint_at_any_moment_of_sim_exits_0_quietly(gear_dyn_domain, moment):
    d = gear_dyn_domain
    timing = d.session.stream('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
    child = d.spawn(find_executable('sim') + SIM_ARGS, name='sim')
    if moment.startswith('importing'):
        lib = LLVMLITE if moment.endswith('numba') else RCLPY
        wait_for(lambda: mapped(child.pid, lib), f'{lib} mapped', child)
    elif moment == 'node built':
        wait_for(lambda: 'streaming at' in child.log(), 'the start-up line', child)
    else:
        wait_for(lambda: len(timing) > 0, 'a /diagnostics report', child)
    child.proc.send_signal(signal.SIGINT)
    if moment == 'shutting down':
        time.sleep(0.02)
        child.proc.send_signal(signal.SIGINT)
    assert_quiet_exit(child, child.proc.wait(START_S))


@pytest.mark.parametrize('moment', ['importing rclpy', 'waiting for subscribers', 'replaying',
                                    'ending'])
def test_sigint_at_any_moment_of_replay_exits_0_quietly(gear_dyn_domain, recording, moment):
    path, counts, _ = recording
    d = gear_dyn_domain
    daq = d.session.stream(DAQ, CLOUD)
    args = [str(path)]
    if moment == 'waiting for subscribers':
        args += ['--topics', '/gear_dyn/samples', '--wait-subscribers', '600']
    elif moment == 'replaying':
        args += ['--loop', '--topics', DAQ]
    else:
        args += ['--rate', '0', '--topics', DAQ]
    child = d.spawn(find_executable('replay') + args, name='replay')
    if moment == 'importing rclpy':
        wait_for(lambda: mapped(child.pid, RCLPY), f'{RCLPY} mapped', child)
    elif moment == 'waiting for subscribers':
        wait_for(lambda: 'waiting for a subscriber on /gear_dyn/samples' in child.log(),
                 'the wait named', child)
    elif moment == 'replaying':
        wait_for(lambda: len(daq) > 0, 'a replayed message', child)
    else:
        wait_for(lambda: 'replayed' in child.log() or child.poll() is not None,
                 'the end of the file')
    if child.poll() is None:
        child.proc.send_signal(signal.SIGINT)
    assert_quiet_exit(child, child.proc.wait(START_S))


# -- replay's waits ----------------------------------------------------------------------------
def test_wait_subscribers_names_the_missing_topic_and_skips_parameter_events(
        gear_dyn_domain, recording):
    path, counts, types = recording
    d = gear_dyn_domain
    s = d.session
    replayed = {t for t in types if types[t] and _importable(types[t])}
    listened = sorted(replayed - {'/parameter_events', DAQ})
    streams = {t: s.stream(t, types[t]) for t in listened}
    assert s.node.count_subscribers('/parameter_events') == 0
    child = d.spawn(find_executable('replay') + [str(path), '--rate', '0',
                                                 '--wait-subscribers', '600'], name='replay')
    wait_for(lambda: f'waiting for a subscriber on {DAQ}' in child.log(), 'the wait named',
             child)
    assert 'parameter_events' not in child.log()
    assert child.poll() is None                 # still waiting, for /gear_dyn/daq alone
    streams[DAQ] = s.stream(DAQ, CLOUD)
    assert_quiet_exit(child, child.proc.wait(START_S))
    for topic, stream in streams.items():
        s.wait(lambda st=stream, n=counts[topic]: len(st) >= n, 120, f'all of {topic}')
        stream.check_complete(counts[topic])


def test_a_running_listener_gets_the_start_without_any_wait_option(gear_dyn_domain, recording):
    path, counts, _ = recording
    d = gear_dyn_domain
    daq = d.session.stream(DAQ, CLOUD)         # the listener runs before the replay starts
    child = d.spawn(find_executable('replay') + [str(path), '--rate', '0', '--topics', DAQ],
                    name='replay')
    assert_quiet_exit(child, child.proc.wait(START_S))
    d.session.wait(lambda: len(daq) >= counts[DAQ], 120, f'all of {DAQ}')
    daq.check_complete(counts[DAQ])


def _importable(type_name):
    from gear_dyn_ros.ros.typed_reading import message_class
    from gear_dyn_ros.recording.schemas import SchemaError
    try:
        message_class(type_name)
    except SchemaError:
        return False
    return True
