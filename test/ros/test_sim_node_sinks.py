"""The in-process API the recorder uses: sinks get the published bytes and parameter events.

A real SimNode in this process (real rclpy, real DDS): a raw subscription on the same
topics checks that a sink receives exactly the bytes that went over DDS.
"""

from gear_dyn_ros import contract
from gear_dyn_ros.model import PARAM_NAMES
from gear_dyn_ros.ros import parameters as node_parameters
from gear_dyn_ros.ros.node.sim_node import message_class, SimNode
from gear_dyn_ros.ros.node.sinks import Sink
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rcl_interfaces.msg import ParameterEvent


class RecordingSink:
    """A Sink (gear_dyn_ros.ros.node.sinks): keeps every message; parameter events decoded."""

    def __init__(self) -> None:
        self.messages = []
        self.parameter_calls = []
        self.closed = 0

    def write_many(self, topic, type_name, qos, datas, stamps_ns):
        for data, stamp_ns in zip(datas, stamps_ns):
            self.messages.append((topic, type_name, qos, data, stamp_ns))
            if topic == contract.PARAMETER_EVENTS:
                event = deserialize_message(data, ParameterEvent)
                self.parameter_calls.append((stamp_ns, [
                    Parameter.from_parameter_msg(p) for p in event.changed_parameters]))

    def close(self):
        self.closed += 1


class BrokenSink:
    def __init__(self) -> None:
        self.calls = 0
        self.closed = 0

    def write_many(self, *args):
        self.calls += 1
        raise RuntimeError('disk full')

    def close(self):
        self.closed += 1


@pytest.fixture(scope='module')
def setup():
    rclpy.init()
    node = SimNode(parameter_overrides=[Parameter('real_time_factor', value=0.0),
                                        Parameter('paused', value=True)])
    listener = rclpy.create_node('gear_dyn_sink_test')
    got = {'samples': [], 'events': []}
    for key in got:
        topic, type_name, _ = contract.TOPICS[key]
        listener.create_subscription(
            message_class(type_name), contract.resolve(topic),
            lambda data, key=key: got[key].append(data),
            QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE), raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(listener)
    yield node, listener, ex, got
    ex.shutdown()
    listener.destroy_node()
    node.destroy_node()
    rclpy.shutdown()


def unpadded(data: bytes, length: int) -> bytes:
    """``data`` without the up to 3 zero bytes of CDR end padding beyond ``length``."""
    if len(data) - length in (1, 2, 3) and not any(data[length:]):
        return data[:length]
    return data


def spin_until(ex, predicate, timeout=600.0):
    """Spin until ``predicate()``; the time-out only ends a hang."""
    import time
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        ex.spin_once(timeout_sec=0.05)
    return predicate()


def test_sinks_get_the_published_bytes_and_parameter_changes(setup):
    node, listener, ex, got = setup
    sink, broken = RecordingSink(), BrokenSink()
    node.add_sink(broken)
    node.add_sink(sink)
    spin_until(ex, lambda: listener.count_publishers('/gear_dyn/samples') > 0)
    # Every reader of the listener matched with its writer (counts, not a 1 s settle).
    assert spin_until(ex, lambda: all(sub.get_publisher_count() >= 1
                                      for sub in listener.subscriptions))
    result = node.set_parameters([Parameter('stop_time', value=0.05),
                                  Parameter('paused', value=False)])
    assert all(r.successful for r in result)
    sample_topic = node.topic_name('samples')
    assert sample_topic == '/gear_dyn/samples'
    ok = spin_until(ex, lambda: len(got['samples']) >= 5
                    and len(got['samples']) == sum(m[0] == sample_topic for m in sink.messages))
    assert ok
    # Held at stop_time, then every block the sinks got has come over DDS too (counts: the
    # node streamed on while the first ones were checked, and DDS lags on a busy machine).
    assert spin_until(ex, lambda: node.simulator.t >= 0.05 - 1e-9)
    assert spin_until(ex, lambda: len(got['samples'])
                      == sum(m[0] == sample_topic for m in sink.messages))
    # The broken sink was called once, then dropped and closed; streaming went on.
    assert broken.calls == 1 and broken.closed == 1
    by_topic = {}
    assert isinstance(sink, Sink)
    for topic, type_name, qos, data, stamp in sink.messages:
        by_topic.setdefault(topic, []).append((type_name, qos, data, stamp))
    blocks = by_topic[sample_topic]
    # the very bytes sent over DDS (which pads a payload to 4 bytes: PointCloud2 ends in a bool)
    sent = [b[2] for b in blocks]
    assert sent == [unpadded(d, len(b)) for d, b in zip(got['samples'], sent)]
    assert all(b[0] == 'sensor_msgs/msg/PointCloud2' for b in blocks)
    assert blocks[0][1].reliability == ReliabilityPolicy.RELIABLE
    assert blocks[0][1].depth == contract.CHUNK_DEPTH
    assert node.publisher_qos('samples') == blocks[0][1]
    for type_name, _, data, stamp in blocks:
        msg = deserialize_message(data, message_class(type_name))
        assert stamp == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    events = [b[2] for b in by_topic[node.topic_name('events')]]
    # Delivery over DDS may still be under way on a loaded machine: wait for the count.
    spin_until(ex, lambda: len(got['events']) >= len(events))
    assert events and events == [unpadded(d, len(e)) for d, e in zip(got['events'], events)]
    # /tf_static reached the sinks once, first of all (latched), with the three frames
    (tf,) = by_topic['/tf_static']
    assert tf[0] == 'tf2_msgs/msg/TFMessage' and tf[1].durability == \
        DurabilityPolicy.TRANSIENT_LOCAL and tf[3] == 0
    assert sink.messages[0][0] == '/tf_static'
    from rosbags.typesys import get_typestore, Stores
    msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(tf[2], 'tf2_msgs/msg/TFMessage')
    assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == \
        [('gear_pair', 'pinion_bearing'), ('gear_pair', 'gear_bearing')]
    assert node.topic_name('clock') in by_topic
    # Parameter hook: called after a successful change, with the sim time and the change.
    n_calls = len(sink.parameter_calls)
    assert node.set_parameters([Parameter('omega_h', value=1.2)])[0].successful
    stamp, changed = sink.parameter_calls[-1]
    assert len(sink.parameter_calls) == n_calls + 1
    assert [(p.name, p.value) for p in changed] == [('omega_h', 1.2)]
    assert stamp == round(node.simulator.t * 1e9)
    assert not node.set_parameters([Parameter('omega_h', value=-3.0)])[0].successful
    assert len(sink.parameter_calls) == n_calls + 1          # not for a rejected change
    assert node.simulator.params.omega_h == 1.2
    node.remove_sink(sink)
    n, n_dds = len(sink.messages), len(got['samples'])
    node.set_parameters([Parameter('stop_time', value=0.08)])
    # The node went on streaming (over DDS), the removed sink got none of it.
    assert spin_until(ex, lambda: node.simulator.t >= 0.08 - 1e-9)
    spin_until(ex, lambda: len(got['samples']) > n_dds)
    assert len(got['samples']) > n_dds
    assert len(sink.messages) == n


def test_parameter_snapshot_has_every_parameter(setup):
    node = setup[0]
    snap = node.parameter_snapshot()
    for name in list(PARAM_NAMES) + list(node_parameters.NODE_PARAM_NAMES):
        assert name in snap, name
    assert snap['bearing_damping_ratios'] == []
    assert snap['bearing_stiffness'] == list(node.simulator.params.bearing_stiffness)
    assert snap['omega_h'] == node.simulator.params.omega_h
    assert snap['real_time_factor'] == 0.0
    assert 'use_sim_time' in snap
