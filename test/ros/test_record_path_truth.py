"""record_path tells the truth (in-process node, real rclpy and DDS, real files).

A folder, given at start-up or live, reads as the file being written once the recording has
started; a symbolic link whose target does not exist is refused with the reason (nothing could
be recorded through it); another node with the same fully qualified name in the domain is named
in a WARN shortly after start.
"""

import os
import time

from gear_dyn_ros.recording.reader import RunReader
import pytest
import rclpy
from rcl_interfaces.msg import Log
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sim_harness import fast_node, spin_to

WAIT_S = 60.0                   # a bound for a busy machine, not a timing


@pytest.fixture
def ros():
    rclpy.init()
    nodes = []
    yield nodes
    for n in nodes:
        n.destroy_node()
    rclpy.shutdown()


def _spin_until(node, predicate, timeout: float = WAIT_S) -> bool:
    end = time.monotonic() + timeout
    while not predicate() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    return predicate()


def _record_path(node) -> str:
    return node.get_parameter('record_path').value


def test_a_folder_reads_as_the_file_being_written(ros, tmp_path):
    folder = tmp_path / 'runs'
    node = fast_node(record_path=str(folder) + os.sep)          # at start-up
    ros.append(node)
    first = node.recording.recorder.path
    assert _spin_until(node, lambda: _record_path(node) == first), _record_path(node)
    assert os.path.dirname(first) == str(folder) and os.path.isfile(first)
    spin_to(node, node.simulator.t + 0.05)
    live = tmp_path / 'live'
    live.mkdir()
    [result] = node.set_parameters([Parameter('record_path', value=str(live))])   # live
    assert result.successful, result.reason
    second = node.recording.recorder.path
    assert second != first and os.path.dirname(second) == str(live)
    assert _spin_until(node, lambda: _record_path(node) == second), _record_path(node)
    spin_to(node, node.simulator.t + 0.05)
    assert node.recording.recorder.path == second          # showing it did not restart it
    [result] = node.set_parameters([Parameter('record_path', value='')])
    assert result.successful
    with RunReader(second) as run:
        assert run.statistics.message_count > 0
    with RunReader(first) as run:
        assert run.statistics.message_count > 0


@pytest.mark.parametrize('form', ['link', 'link/', 'link/sub/x.mcap'])
def test_a_dangling_symlink_is_refused_with_the_reason(ros, tmp_path, form):
    link = tmp_path / 'link'
    os.symlink(tmp_path / 'nowhere', link)
    node = fast_node()
    ros.append(node)
    value = str(tmp_path / form)
    [result] = node.set_parameters([Parameter('record_path', value=value)])
    assert not result.successful
    assert 'symbolic link' in result.reason and 'does not exist' in result.reason, result.reason
    assert _record_path(node) == '' and not node.recording.recording
    assert not (tmp_path / 'nowhere').exists()


def test_a_symlink_to_a_folder_is_followed(ros, tmp_path):
    real = tmp_path / 'real'
    real.mkdir()
    os.symlink(real, tmp_path / 'link')
    node = fast_node()
    ros.append(node)
    [result] = node.set_parameters([Parameter('record_path', value=str(tmp_path / 'link'))])
    assert result.successful, result.reason
    name = os.path.basename(node.recording.recorder.path)
    assert (real / name).is_file()


def _warnings(ros_nodes, other_name: str):
    """Start the in-process node beside a plain node named ``other_name`` (its own context,
    as another process would be); the WARN lines the node sent to /rosout."""
    ctx = Context()
    rclpy.init(context=ctx)
    other = rclpy.create_node(other_name, context=ctx)
    listener = rclpy.create_node('rosout_listener', context=ctx)
    logs = []
    listener.create_subscription(Log, '/rosout', logs.append, 100)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(other)
    ex.add_node(listener)
    try:
        node = fast_node(paused=True)
        ros_nodes.append(node)
        names = node.recording._names
        end = time.monotonic() + WAIT_S
        while names._timer is not None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
            ex.spin_once(timeout_sec=0.01)
        for _ in range(50):                   # let /rosout deliver what was sent
            ex.spin_once(timeout_sec=0.01)
        return [m for m in logs if m.name == 'gear_dyn' and m.level == Log.WARN], names
    finally:
        ex.shutdown()
        other.destroy_node()
        listener.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_second_node_of_the_same_name_is_named_in_a_warning(ros):
    warns, names = _warnings(ros, 'gear_dyn')
    assert names.duplicates == 1
    assert len(warns) == 1 and 'also named /gear_dyn' in warns[0].msg, [m.msg for m in warns]


def test_no_warning_without_a_duplicate(ros):
    warns, names = _warnings(ros, 'gear_dyn_other')
    assert names.duplicates == 0 and names._timer is None
    assert not [m for m in warns if 'also named' in m.msg]
