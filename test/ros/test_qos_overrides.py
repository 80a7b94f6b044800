"""``qos_overrides.<topic>.publisher.<policy>`` at start-up: bad values are one line and exit 2,
good ones apply without a false warning, and ``durability`` really reaches the publisher.

The applied QoS is read as a subscriber sees it: the offered profile of the node's publisher in
the ROS graph (``get_publishers_info_by_topic``), from another process.
"""

from pathlib import Path
import signal
import time

from gear_dyn_ros import contract
from gear_dyn_ros.ros import qos_overrides
from gear_dyn_ros.ros.node import sim_node, startup
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sim_harness import HANG_TIMEOUT, Harness, run_sim, SimProcess

NODE = '/' + contract.NODE_NAME
Q = 'qos_overrides.' + NODE


def _check(*args: str, files=()):
    argv = ['sim', '--ros-args'] + [x for f in files for x in ('--params-file', str(f))]
    for a in args:
        argv += ['-p', a]
    return startup.check(argv, contract.NODE_NAME, sim_node.SETTINGS, ('use_sim_time',))


@pytest.mark.parametrize('arg, words', [
    (f'{Q}/samples.publisher.reliability:=bogus', ['reliability', "'bogus'", 'best_effort']),
    (f'{Q}/samples.publisher.depth:=-5', ['depth', '-5', 'outside']),
    (f'{Q}/samples.publisher.depth:=0', ['depth', 'outside']),
    (f'{Q}/samples.publisher.depth:=1e12', ['depth', 'not an integer']),
    (f'{Q}/samples.publisher.depth:=200.0', ['write 200']),
    (f'{Q}/samples.publisher.depth:=true', ['not an integer']),
    ('qos_overrides./clock.publisher.durability:=unknown', ['durability', 'transient_local']),
    (f'{Q}/spectrum.publisher.history:=7', ['history', 'keep_last']),
])
def test_bad_values_are_errors_naming_the_parameter(arg, words):
    out = _check(arg)
    assert len(out.errors) == 1 and not out.unknown, (out.errors, out.unknown)
    assert arg.split(':=')[0] in out.errors[0] and '-p ' in out.errors[0]
    assert all(w in out.errors[0] for w in words), out.errors[0]


def test_good_values_are_neither_errors_nor_unknown():
    out = _check(f'{Q}/samples.publisher.depth:=200',
                 f'{Q}/mesh_state.publisher.durability:=transient_local',
                 f'{Q}/spectrum.publisher.reliability:=Best_Effort',
                 'qos_overrides./diagnostics.publisher.history:=keep_all')
    assert not out.errors and not out.unknown, (out.errors, out.unknown)


def test_other_topics_and_policies_are_named_as_ignored(tmp_path):
    nested = tmp_path / 'qos.yaml'
    nested.write_text('gear_dyn:\n  ros__parameters:\n    qos_overrides:\n'
                      f'      {NODE}/samples:\n        publisher:\n          depth: 300\n'
                      '          lifespan: 5\n      /nope:\n        publisher:\n'
                      '          depth: -1\n')
    out = _check('qos_overrides./parameter_events.publisher.depth:=5', files=[nested])
    assert not out.errors, out.errors
    assert sorted(out.unknown) == [f'{Q}/samples.publisher.lifespan',
                                   'qos_overrides./nope.publisher.depth',
                                   'qos_overrides./parameter_events.publisher.depth']
    assert all(out.sources[name] for name in out.unknown)
    bad = tmp_path / 'bad.yaml'
    bad.write_text(nested.read_text().replace('depth: 300', 'depth: -300'))
    out = _check(files=[bad])
    assert len(out.errors) == 1 and '-300' in out.errors[0] and str(bad) in out.errors[0]


def test_namespace_remap_moves_the_topics():
    assert qos_overrides.namespace(['-r', '__ns:=/left']) == '/left'
    topics = qos_overrides.publisher_topics('gear_dyn', '/left')
    assert '/left/gear_dyn/samples' in topics and '/clock' in topics
    argv = ['sim', '--ros-args', '-r', '__ns:=/left', '-p',
            'qos_overrides./left/gear_dyn/samples.publisher.depth:=9']
    out = startup.check(argv, 'gear_dyn', sim_node.SETTINGS, ('use_sim_time',))
    assert not out.errors and not out.unknown


@pytest.mark.parametrize('arg', [f'{Q}/samples.publisher.reliability:=bogus',
                                 f'{Q}/samples.publisher.depth:=-5',
                                 f'{Q}/samples.publisher.depth:=1e12'])
def test_the_node_exits_2_with_one_line(tmp_path: Path, gear_dyn_domain, arg):
    res = run_sim(gear_dyn_domain, '-p', arg, '-p', 'stop_time:=0.001', timeout=120,
                  cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and arg.split(':=')[0] in lines[0], res.stderr
    assert 'Traceback' not in res.stderr


def test_overrides_reach_the_publishers_without_a_false_warning(tmp_path: Path):
    rclpy.init()
    h = Harness('gear_dyn_qos_test', keys=('diagnostics',))
    proc = code = None
    try:
        proc = SimProcess(['-p', f'{Q}/samples.publisher.depth:=200',
                           '-p', f'{Q}/mesh_state.publisher.durability:=transient_local',
                           '-p', f'{Q}/mesh_force.publisher.reliability:=best_effort',
                           '-p', 'qos_overrides./nope.publisher.depth:=5',
                           '-p', 'real_time_factor:=0.0', '-p', 'paused:=true'],
                          tmp_path / 'node')
        h.wait_ready()

        def offered(topic):
            infos = h.node.get_publishers_info_by_topic(topic)
            return infos[0].qos_profile if infos else None
        assert h.spin_until(lambda: offered(NODE + '/mesh_state') is not None, HANG_TIMEOUT)
        assert offered(NODE + '/mesh_state').durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert offered(NODE + '/mesh_force').reliability == ReliabilityPolicy.BEST_EFFORT
        assert offered(NODE + '/samples').durability == DurabilityPolicy.VOLATILE
        assert offered(NODE + '/samples').reliability == ReliabilityPolicy.RELIABLE
        values = h.get([f'{Q}/samples.publisher.depth',
                        f'{Q}/mesh_state.publisher.durability'])
        assert values == {f'{Q}/samples.publisher.depth': 200,
                          f'{Q}/mesh_state.publisher.durability': 'transient_local'}
        deadline = time.monotonic() + HANG_TIMEOUT
        while 'unknown parameter(s)' not in proc.log() and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        h.destroy()
        if proc is not None:
            code = proc.stop(signal.SIGINT)
        rclpy.shutdown()
    assert code == 0, proc.log()[-2000:]
    warning = next(line for line in proc.log().splitlines() if 'unknown parameter(s)' in line)
    assert 'qos_overrides./nope.publisher.depth' in warning
    assert 'samples' not in warning and 'mesh_state' not in warning, warning
