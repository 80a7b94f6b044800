"""``encoders.objects.serialize``: CDR of rclpy message objects with zero padding, exact length.

Two independent references: rosbags (decode, re-serialise: the same bytes, so every pad byte is
zero and nothing follows the last field) and rclpy (``deserialize_message`` of our bytes is the
message; where rclpy's length is exact, every byte but its uninitialised padding is ours).
rclpy's own bytes are shown to carry the memory this replaces.
"""

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gear_dyn_ros.ros.encoders import messages, objects
from gear_dyn_ros.ros.foxglove.spectrum import SpectrumStream
from gear_dyn_ros.ros.node import diagnostics
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState, PointCloud2, PointField
from std_msgs.msg import ByteMultiArray, Float64MultiArray, Header, MultiArrayDimension
from std_msgs.msg import MultiArrayLayout
from std_srvs.srv import Trigger
from cdr_check import assert_exact_cdr, assert_same_encoding


def _type_name(msg) -> str:
    module = type(msg).__module__.split('.')
    return f'{module[0]}/{module[1].lstrip("_")}/{type(msg).__name__}'


def _status(level: int, name: str, values) -> DiagnosticStatus:
    return DiagnosticStatus(level=bytes([level]), name=name, message=name[::-1],
                            hardware_id='gear_dyn',
                            values=[KeyValue(key=k, value=v) for k, v in values])


EXAMPLES = [
    DiagnosticArray(header=Header(stamp=Time(sec=3, nanosec=7), frame_id='x'),
                    status=[_status(2, 'gear_dyn: timing', [('a', '1'), ('bé', '')]),
                            _status(0, '', [])]),
    DiagnosticArray(),
    Float64MultiArray(layout=MultiArrayLayout(dim=[
        MultiArrayDimension(label='rows', size=2, stride=6),
        MultiArrayDimension(label='frequency_bin', size=3, stride=3)], data_offset=1),
        data=[0.5 * k for k in range(6)]),
    Float64MultiArray(),
    Trigger.Response(success=True, message='recording to /tmp/a.mcap'),
    Trigger.Response(),
    Imu(header=Header(frame_id='pinion_bearing')),
    PointCloud2(fields=[PointField(name='t', offset=0, datatype=8, count=1)], data=bytes(16),
                width=2, height=1, point_step=8, row_step=16, is_dense=True),
    JointState(name=['pinion', 'gear'], position=[1.0, 2.0], velocity=[3.0, 4.0]),
    ByteMultiArray(data=[b'a', b'\x00', b'\xff']),
    ParameterEvent(node='/gear_dyn', changed_parameters=[
        Parameter(name='omega_h', value=ParameterValue(type=3, double_value=1.6)),
        Parameter(name='b', value=ParameterValue(type=5, byte_array_value=[b'\x01'],
                                                 bool_array_value=[True, False]))]),
]


@pytest.mark.parametrize('msg', EXAMPLES, ids=lambda m: type(m).__name__)
def test_exact_against_rosbags_and_read_back_by_rclpy(msg):
    ours = objects.serialize(msg)
    assert_exact_cdr(ours, _type_name(msg))
    assert deserialize_message(ours, type(msg)) == msg
    ref = serialize_message(msg)
    if len(ref) == len(ours):          # rclpy sometimes returns trailing bytes as well
        assert_same_encoding(ours, msg)


def test_parameter_event_equals_the_hand_written_encoder():
    changed = [('omega_h', 3, 1.6), ('paused', 1, True), ('names', 9, ['a', 'bc'])]
    hand = messages.encode_parameter_event(12_000_000_007, '/gear_dyn', changed=changed)
    msg = ParameterEvent(stamp=Time(sec=12, nanosec=7), node='/gear_dyn', changed_parameters=[
        Parameter(name='omega_h', value=ParameterValue(type=3, double_value=1.6)),
        Parameter(name='paused', value=ParameterValue(type=1, bool_value=True)),
        Parameter(name='names', value=ParameterValue(type=9, string_array_value=['a', 'bc']))])
    assert objects.serialize(msg) == hand


def test_rclpy_serialization_leaves_padding_uninitialised():
    """Why this module exists: the same message, rclpy bytes vs ours.  rclpy writes the
    alignment gaps (here after the one-byte level) from memory it did not clear."""
    dirty = 0
    for n in list(range(1, 40)) * 5:
        msg = DiagnosticArray(status=[_status(1, 'n', [('k', 'v')]) for _ in range(n)])
        ours = np.frombuffer(objects.serialize(msg), dtype=np.uint8)
        ref = np.frombuffer(serialize_message(msg)[:len(ours)], dtype=np.uint8)
        dirty += int(np.any(ref != ours))
    assert dirty > 0, 'rclpy wrote clean padding 195 times: the reason for objects.py is gone'


text = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\0'),
               max_size=12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), text,
                          st.lists(st.tuples(text, text), max_size=4)), max_size=5),
       text, st.integers(0, 2**31 - 1), st.integers(0, 999_999_999))
def test_any_diagnostic_array_is_exact(statuses, frame, sec, nsec):
    msg = DiagnosticArray(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame),
                          status=[_status(level, name, values)
                                  for level, name, values in statuses])
    ours = objects.serialize(msg)
    assert_exact_cdr(ours, 'diagnostic_msgs/msg/DiagnosticArray')
    assert deserialize_message(ours, DiagnosticArray) == msg


def test_the_nodes_diagnostics_message_is_exact():
    """What the node builds each second (diagnostics.build + extra statuses)."""
    window = diagnostics.Window()
    msg = diagnostics.build(Time(sec=5, nanosec=1), window, 1.0, 1.0, False, False,
                            {'samples_published': 3, 'messages_samples': 7},
                            {'omega_h': 1.6, 'f_m': 0.1}, 1e-4, 'gear_dyn')
    msg.status.append(diagnostics.extra_status('recording', 'gear_dyn', 0, 'not recording',
                                               {'file': ''}))
    ours = objects.serialize(msg)
    assert_exact_cdr(ours, 'diagnostic_msgs/msg/DiagnosticArray')
    assert deserialize_message(ours, DiagnosticArray) == msg


@pytest.fixture
def node():
    rclpy.init()
    n = rclpy.create_node('gear_dyn_object_cdr_test')
    yield n
    n.destroy_node()
    rclpy.shutdown()


def test_spectrum_messages_are_exact(node):
    stream = SpectrumStream(node, rate_hz=4.0)
    rng = np.random.default_rng(5)
    out = []
    for k in range(60):
        got = stream.feed(0.01 * (k + 1), rng.standard_normal((512, 6)), 51200.0)
        if got is not None:
            out.append(got[1])
    assert out
    for data in out:
        assert_exact_cdr(data, 'std_msgs/msg/Float64MultiArray')
