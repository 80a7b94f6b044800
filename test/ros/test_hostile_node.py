"""Hostile files against the running ``sim`` executable (real process, DDS and services).

- Start-up: a hostile ``-p scenario:=`` or ``--params-file`` ends the node with exit 2 and one
  line naming ``file:line`` within 5 s (or, on a machine so busy that a plain bad file already
  takes longer, within the reader's deadline of that), and SIGINT / SIGTERM sent while it
  starts end it at once, without a traceback.
- Live: ``scenario`` set to a hostile file is refused within 1 s while ``/clock`` keeps
  ticking, and the running scenario and the stream go on untouched.

Real time is the subject here, so these tests measure it; the hypothesis example counts are
small because every start-up case is a process start (a few seconds each).
"""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import time

from hostile_files import cases, check_refusal, materialize, PARAMS_HEAD, SCENARIO_HEAD
from hypothesis import given, HealthCheck, Phase, settings, strategies as st
from gear_dyn_ros.ros.node.scenario_driver import LIVE_WAIT_S, STARTUP_TIMEOUT_S
import pytest
import rclpy
from sim_harness import HANG_TIMEOUT, Harness, sim_command, SimProcess

SLOW_OK = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
           HealthCheck.data_too_large, HealthCheck.large_base_example]
PREFIX = 'gear_dyn: bad parameters: '
# Every start-up example is a process start: no shrinking (a failure is reported as found).
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)
STARTUP_BOUND_S = 5.0
LIVE_BOUND_S = 1.0


def _popen(domain, args, tmp: Path) -> subprocess.Popen:
    """The installed node as the kit finds it, in the test's domain (``gear_dyn_domain``),
    stdout and stderr piped apart."""
    return subprocess.Popen(sim_command(*args), env=domain.env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp)


def _start(domain, args, tmp: Path) -> subprocess.Popen:
    return _popen(domain, [*args, '-p', 'stop_time:=0.001'], tmp)


def _beside_plain(domain, proc: subprocess.Popen, tmp: Path, timeout: float = 120.0):
    """(stderr, wall seconds, bound) of ``proc``, run beside a start with a plain bad
    scenario (refused after one line of validation) begun at the same moment.

    The bound is 5 s, or, on a machine so busy that the plain start already takes longer,
    the plain start's own time plus the reader's deadline: imports and rcl's start-up are not
    the reader's to bound, and the load on a shared 2-core machine changes minute by minute.
    """
    plain = tmp / 'plain.yaml'
    plain.write_text('duration: 1\ntimeline:\n  omega_x: []\n')
    start = time.monotonic()
    procs = [proc, _start(domain, ['-p', f'scenario:={plain}'], tmp)]
    seconds, errs = [], []
    for p in procs:
        errs.append(p.communicate(timeout=timeout)[1])
        seconds.append(time.monotonic() - start)
    assert procs[1].returncode == 2, errs[1][-2000:]
    return errs[0], seconds[0], max(STARTUP_BOUND_S, seconds[1] + STARTUP_TIMEOUT_S + 1.0)


def _refusals(stderr: str):
    lines = [x for x in stderr.splitlines() if x.strip()]
    assert all(x.startswith(PREFIX) for x in lines), stderr
    assert 'Traceback' not in stderr, stderr
    return [x[len(PREFIX):] for x in lines]


@settings(max_examples=4, deadline=None, suppress_health_check=SLOW_OK,
          phases=NO_SHRINK)
@given(case=cases(SCENARIO_HEAD))
def test_a_hostile_scenario_at_start_up_exits_2_naming_the_file(tmp_path_factory,
                                                                gear_dyn_domain, case):
    tmp = tmp_path_factory.mktemp('startup')
    path = materialize(tmp, case)
    proc = _start(gear_dyn_domain, ['-p', f'scenario:={path}'], tmp)
    stderr, seconds, bound = _beside_plain(gear_dyn_domain, proc, tmp)
    assert proc.returncode == 2, stderr[-2000:]
    assert seconds < bound, (seconds, bound)
    (message,) = _refusals(stderr)
    check_refusal(message, path, case)


@settings(max_examples=2, deadline=None, suppress_health_check=SLOW_OK,
          phases=NO_SHRINK)
@given(st.lists(cases(PARAMS_HEAD), min_size=1, max_size=4))
def test_hostile_parameter_files_at_start_up_exit_2_naming_each(tmp_path_factory,
                                                                gear_dyn_domain, many):
    tmp = tmp_path_factory.mktemp('params')
    paths = [materialize(tmp, case, f'p{i}.yaml') for i, case in enumerate(many)]
    proc = _start(gear_dyn_domain, [x for p in paths for x in ('--params-file', p)], tmp)
    stderr, seconds, bound = _beside_plain(gear_dyn_domain, proc, tmp)
    assert proc.returncode == 2, stderr[-2000:]
    assert seconds < bound, (seconds, bound)
    messages = _refusals(stderr)
    assert len(messages) == len(paths), messages
    for message, path, case in zip(messages, paths, many):
        check_refusal(message[len('parameter file '):], path, case)


def _main_started(pid: int) -> bool:
    """Has ``main()`` installed its SIGTERM handler (the kernel's caught-signal mask)?"""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return True                         # already gone
    mask = int(next(x for x in status.splitlines() if x.startswith('SigCgt:')).split()[1], 16)
    return bool(mask & (1 << (signal.SIGTERM - 1)))


GOOD = 'duration: 5.0\ntimeline:\n  omega_h:\n    - {t: 0.0, ramp_to: 0.6, over: 5.0}\n'


@settings(max_examples=3, deadline=None, suppress_health_check=SLOW_OK,
          phases=NO_SHRINK)
@given(st.one_of(cases(SCENARIO_HEAD), st.just(('good', GOOD.encode(), None))),
       st.sampled_from([signal.SIGINT, signal.SIGTERM]), st.floats(0.0, 1.5))
def test_a_signal_during_start_up_is_answered(tmp_path_factory, gear_dyn_domain, case, sig,
                                              delay):
    tmp = tmp_path_factory.mktemp('signal')
    path = materialize(tmp, case)
    proc = _popen(gear_dyn_domain, ['-p', f'scenario:={path}'], tmp)
    try:
        deadline = time.monotonic() + 60.0
        while proc.poll() is None and not _main_started(proc.pid) \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(sig)
        # what a whole start and refusal costs right now bounds the way out after a signal
        err, answered, bound = _beside_plain(gear_dyn_domain, proc, tmp, timeout=30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert answered < bound, (answered, bound)
    # 0: stopped by the signal; 2: refused first; -sig: the signal came while the
    # interpreter was already tearing down (its handlers restored to the default)
    assert proc.returncode in (0, 2, -sig), (proc.returncode, err[-2000:])
    assert 'Traceback' not in err, err[-3000:]
    if proc.returncode != 0 and err.strip():    # refused before the signal came
        assert case[0] != 'good'
        (message,) = _refusals(err)
        check_refusal(message, path, case)


# -- live ------------------------------------------------------------------------------------
RUNNING = ('name: running\nduration: 1000.0\nupdate_interval: 0.01\ntimeline:\n  omega_h:\n'
           '    - {t: 0.0, ramp_to: 0.7, over: 1000.0}\n')


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('live')
    running = tmp / 'running.yaml'
    running.write_text(RUNNING)
    rclpy.init()
    h = Harness('gear_dyn_hostile_test', keys=('clock',))
    proc = None
    try:
        proc = SimProcess(['-p', 'omega_h:=0.5', '-p', 'real_time_factor:=0.2',
                           '-p', f'scenario:={running}'], tmp / 'node')
        h.wait_ready()
        yield proc, h, tmp, str(running)
    finally:
        h.destroy()
        rclpy.shutdown()
        if proc is not None:
            proc.stop(signal.SIGINT)


def _ticks(h: Harness) -> int:
    return len(h.received['clock'])


def _bound(h: Harness) -> float:
    """1 s, or on a machine so busy that a plain refusal (a value out of its range) already
    takes a noticeable part of that, the reader's wait plus three times that round trip."""
    start = time.monotonic()
    assert not h.set(omega_h=1e9)[0].successful
    plain = time.monotonic() - start
    return max(LIVE_BOUND_S, LIVE_WAIT_S + 3.0 * plain + 0.25)


@settings(max_examples=15, deadline=None, suppress_health_check=SLOW_OK,
          phases=NO_SHRINK)
@given(case=cases(SCENARIO_HEAD))
def test_a_hostile_scenario_set_live_is_refused_at_once_while_clock_ticks(live, case):
    proc, h, tmp, running = live
    directory = Path(tmp) / f'case{time.monotonic_ns()}'
    directory.mkdir()
    path = materialize(directory, case)
    bound = _bound(h)
    before = _ticks(h)
    start = time.monotonic()
    (result,) = h.set(scenario=path)
    seconds = time.monotonic() - start
    assert not result.successful
    assert seconds < bound, (seconds, bound, result.reason)
    check_refusal(result.reason, path, case)
    assert h.spin_until(lambda: _ticks(h) > before + 2, HANG_TIMEOUT), 'clock stopped'
    assert h.get(['scenario']) == {'scenario': running}
    assert proc.proc.poll() is None


def test_a_file_too_slow_to_read_live_is_refused_within_the_wait(live):
    """Valid rows up to about the size limit and a bad one at the end: refused (for the bad
    row, or for taking longer than the wait), never holding the node longer."""
    proc, h, tmp, running = live
    path = Path(tmp) / 'slow.yaml'
    rows = ''.join(f'    - {{t: {i * 0.01:.2f}, set: 1.{i % 9}}}\n' for i in range(3500))
    path.write_text('duration: 100.0\ntimeline:\n  omega_h:\n' + rows +
                    '    - {t: 99.0, set: fast}\n')
    bound = _bound(h)
    before = _ticks(h)
    start = time.monotonic()
    (result,) = h.set(scenario=str(path))
    seconds = time.monotonic() - start
    assert not result.successful and result.reason.startswith(f'{path}:'), result.reason
    assert seconds < bound, (seconds, result.reason)
    assert h.spin_until(lambda: _ticks(h) > before + 2, HANG_TIMEOUT), 'clock stopped'
    assert h.get(['scenario']) == {'scenario': running}
