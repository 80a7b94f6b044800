"""PointCloud2 encoders (ros/cloud.py) and the rclpy-free decoder (recording/cloud_decode.py).

Encoders: byte for byte against ``rclpy.serialization.serialize_message`` of the same message
built with rclpy, whose point data is packed independently here with ``struct``.  Decoder:
against rosbags' and mcap_ros2's decoding of a file written by the project's recorder.  And the
chunked clouds of a Simulator run hold its events and section points exactly, once each.
"""

import math
import struct

from builtin_interfaces.msg import Time
from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.recording.writer import McapRecorder
from gear_dyn_ros.ros.encoders import cloud
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header
from cdr_check import assert_same_encoding

STRUCT = {'f8': 'd', 'f4': 'f', 'u1': 'B', 'i1': 'b', 'u2': 'H', 'i2': 'h', 'u4': 'I',
          'i4': 'i'}
LAYOUTS = {'poincare': cloud.POINCARE_LAYOUT, 'events': cloud.EVENT_LAYOUT,
           'block': cloud.BLOCK_LAYOUT,
           'daq': cloud.daq_layout([('accel_x', 'm/s^2'), ('accel_y', 'm/s^2'),
                                    ('accel_z', 'm/s^2')])}


def _random_columns(layout, n, rng):
    cols = {}
    for name, kind in zip(layout.names, layout.kinds):
        if kind == 'u1':
            cols[name] = rng.integers(0, 7, size=n)
        elif kind == 'f4':
            cols[name] = rng.normal(size=n).astype(np.float32).astype(np.float64)
        else:
            cols[name] = rng.normal(size=n) * 10.0 ** rng.integers(-9, 4, size=n)
    return cols


def _reference(layout, frame, stamp_ns, cols, n) -> PointCloud2:
    """The same cloud built with rclpy; data packed point by point with struct."""
    fields = [PointField(name=name, offset=off, datatype=cloud.POINT_FIELD_TYPES[kind], count=1)
              for name, kind, off in zip(layout.names, layout.kinds, layout.offsets)]
    data = bytearray(n * layout.point_step)
    for i in range(n):
        for name, kind, off in zip(layout.names, layout.kinds, layout.offsets):
            value = cols[name][i]
            value = int(value) if kind[0] in 'iu' else float(value)
            struct.pack_into('<' + STRUCT[kind], data, i * layout.point_step + off, value)
    return PointCloud2(
        header=Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
                      frame_id=frame),
        height=1, width=n, fields=fields, is_bigendian=False, point_step=layout.point_step,
        row_step=n * layout.point_step, data=bytes(data), is_dense=True)


@pytest.mark.parametrize('which', sorted(LAYOUTS))
@pytest.mark.parametrize('frame', ['gear_pair', '', 'ab', 'ns1/gear_pair'])
@pytest.mark.parametrize('n', [0, 1, 3])
def test_encoder_matches_rclpy_serialization(which, frame, n):
    layout = LAYOUTS[which]
    rng = np.random.default_rng(n + len(frame))
    cols = _random_columns(layout, n, rng)
    stamp = 12 * 10**9 + 345_678_901
    ours = cloud.CloudEncoder(frame, layout).encode(stamp, cols)
    assert_same_encoding(ours, _reference(layout, frame, stamp, cols, n))


def test_layout_offsets_and_steps():
    assert cloud.POINCARE_LAYOUT.offsets == (0, 4, 8, 16, 24, 32, 40)
    assert cloud.POINCARE_LAYOUT.point_step == 48
    assert cloud.EVENT_LAYOUT.offsets == (0, 8, 16, 24, 32, 33)
    assert cloud.EVENT_LAYOUT.point_step == 40
    assert cloud.BLOCK_LAYOUT.point_step == 24 * 8
    assert all(u for n, u in cloud.BLOCK_LAYOUT.units.items())


def test_encoder_rejects_wrong_columns():
    enc = cloud.CloudEncoder('gear_pair', cloud.EVENT_LAYOUT)
    cols = _random_columns(cloud.EVENT_LAYOUT, 3, np.random.default_rng(0))
    with pytest.raises(ValueError, match='missing'):
        enc.encode(0, {k: v for k, v in cols.items() if k != 'kind'})
    cols['t'] = cols['t'][:2]
    with pytest.raises(ValueError, match='lengths'):
        enc.encode(0, cols)
    with pytest.raises(ValueError, match='duplicate'):
        cloud.CloudLayout([('a', 'f8', ''), ('a', 'f8', '')])


def _chunks(n=10, chunk=0.003):
    sim = Simulator(GearParams(), sample_rate=51200.0)
    return [sim.advance(chunk) for _ in range(n)]


def test_clouds_hold_every_event_and_section_point_exactly_once(tmp_path):
    p = GearParams()
    whole = Simulator(p, sample_rate=51200.0).advance(0.03)
    chunks = _chunks()
    d = Simulator(p).derived
    enc_p = cloud.CloudEncoder('gear_pair', cloud.POINCARE_LAYOUT)
    enc_e = cloud.CloudEncoder('gear_pair', cloud.EVENT_LAYOUT)
    path = str(tmp_path / 'clouds.mcap')
    datas_p, datas_e, stamps = [], [], []
    for c in chunks:
        stamp = int(round(c.t_start * 1e9))
        stamps.append(stamp)
        cols = cloud.poincare_columns(c.poincare, d.b_c, d.omega_n)
        datas_p.append(enc_p.encode(stamp, cols))
        ev = c.events
        datas_e.append(enc_e.encode(stamp, cloud.event_columns(ev, ev.position)))
    with McapRecorder(path) as rec:
        rec.write_many('/gear_dyn/poincare', 'sensor_msgs/msg/PointCloud2', None, datas_p,
                       stamps)
        rec.write_many('/gear_dyn/events', 'sensor_msgs/msg/PointCloud2', None, datas_e,
                       stamps)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    got = {'/gear_dyn/poincare': [], '/gear_dyn/events': []}
    with open(path, 'rb') as f:
        for schema, channel, message, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            ours = cloud_decode.decode(message.data)
            via_mcap = cloud_decode.from_message(decoded)
            via_rosbags = cloud_decode.from_message(
                typestore.deserialize_cdr(message.data, 'sensor_msgs/msg/PointCloud2'))
            for other in (via_mcap, via_rosbags):
                assert other.names == ours.names and other.stamp_ns == ours.stamp_ns
                assert other.frame_id == ours.frame_id == 'gear_pair'
                for name in ours.names:
                    assert np.array_equal(other.column(name), ours.column(name))
            assert ours.stamp_ns == message.log_time
            got[channel.topic].append(ours)
    assert [c.stamp_ns for c in got['/gear_dyn/events']] == stamps
    sec = {n: np.concatenate([c.column(n) for c in got['/gear_dyn/poincare']])
           for n in ('t', 'delta', 'delta_dot', 'mesh_force', 'x', 'y')}
    assert len(whole.poincare) > 10
    for name in ('t', 'delta', 'delta_dot', 'mesh_force'):
        assert np.array_equal(sec[name], getattr(whole.poincare, name))
    np.testing.assert_allclose(sec['x'], whole.poincare.delta / d.b_c, rtol=1e-7)
    np.testing.assert_allclose(sec['y'], whole.poincare.delta_dot / (d.b_c * d.omega_n),
                               rtol=1e-7, atol=1e-7)
    ev = {n: np.concatenate([c.column(n) for c in got['/gear_dyn/events']])
          for n in cloud.EVENT_LAYOUT.names}
    assert len(whole.events) > 50
    for name in ('t', 'velocity', 'position'):
        assert np.array_equal(ev[name], getattr(whole.events, name))
    assert np.array_equal(ev['kind'].astype(np.int64), whole.events.kind)
    assert np.array_equal(ev['channel'].astype(np.int64), whole.events.channel)
    assert len(ev['t']) == len(whole.events)     # none lost, none repeated


def test_block_cloud_is_lossless_against_the_simulator():
    s = Simulator(GearParams(), sample_rate=51200.0).advance(0.005).samples
    data = cloud.CloudEncoder('gear_pair', cloud.BLOCK_LAYOUT).encode(0, cloud.block_columns(s))
    back = cloud_decode.decode(data)
    for i, a in enumerate(cloud.BEARING_AXES):
        assert np.array_equal(back.column(a), s.disp[:, i])
        assert np.array_equal(back.column(a + '_dot'), s.vel[:, i])
        assert np.array_equal(back.column(a + '_ddot'), s.acc[:, i])
    for name in ('t', 'delta', 'delta_dot', 'delta_ddot', 'mesh_force', 'phi'):
        assert np.array_equal(back.column(name), getattr(s, name))


def test_decoder_reads_big_endian_organised_padded_clouds():
    """Not what we write, but what another producer may: both byte orders, row padding."""
    msg = PointCloud2(header=Header(frame_id='cam'), height=2, width=2, is_bigendian=True,
                      point_step=12, row_step=28, is_dense=False,
                      fields=[PointField(name='x', offset=0, datatype=7, count=1),
                              PointField(name='i', offset=4, datatype=6, count=1),
                              PointField(name='v', offset=8, datatype=3, count=2)])
    data = bytearray(56)
    values = [(1.5, 7, (-1, 2)), (-2.25, 8, (3, -4)), (math.pi, 9, (5, 6)), (0.0, 10, (7, 8))]
    for k, (x, i, v) in enumerate(values):
        base = (k // 2) * 28 + (k % 2) * 12
        struct.pack_into('>fIhh', data, base, x, i, *v)
    msg.data = bytes(data)
    c = cloud_decode.decode(serialize_message(msg))
    assert len(c) == 4 and c.frame_id == 'cam' and not c.is_dense
    np.testing.assert_array_equal(c.column('x'), np.float32([1.5, -2.25, math.pi, 0.0]))
    np.testing.assert_array_equal(c.column('i'), [7, 8, 9, 10])
    np.testing.assert_array_equal(c.column('v'), [[-1, 2], [3, -4], [5, 6], [7, 8]])
    back = cloud_decode.from_message(msg)
    np.testing.assert_array_equal(back.column('v'), c.column('v'))


def test_decoder_rejects_bad_bytes():
    good = cloud.CloudEncoder('gear_pair', cloud.EVENT_LAYOUT).encode(
        0, _random_columns(cloud.EVENT_LAYOUT, 4, np.random.default_rng(1)))
    for bad in (b'', good[:3], good[:40], good[:-20], b'\x07\x07' + good[2:]):
        with pytest.raises(cloud_decode.CloudDecodeError):
            cloud_decode.decode(bad)


def test_clouds_travel_over_dds_as_pointcloud2():
    """The bytes go out through a real rclpy publisher (``publish(bytes)``, as the node does)
    and a default-QoS subscriber on another node receives typed PointCloud2 messages."""
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        pub_node = rclpy.create_node('cloud_pub', context=ctx)
        sub_node = rclpy.create_node('cloud_sub', context=ctx)
        topic = '/test_cloud/events'
        pub = pub_node.create_publisher(PointCloud2, topic, 10)
        got = []
        sub_node.create_subscription(PointCloud2, topic, got.append, 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(pub_node)
        ex.add_node(sub_node)
        enc = cloud.CloudEncoder('gear_pair', cloud.EVENT_LAYOUT)
        sent = [_random_columns(cloud.EVENT_LAYOUT, n, np.random.default_rng(n))
                for n in (5, 0, 17)]
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() == 1
        for i, cols in enumerate(sent):
            pub.publish(enc.encode(10**9 * (i + 1), cols))
        while len(got) < len(sent) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert len(got) == len(sent)
        for msg, cols, i in zip(got, sent, range(len(sent))):
            back = cloud_decode.from_message(msg)
            assert back.stamp_ns == 10**9 * (i + 1) and back.frame_id == 'gear_pair'
            for name in cloud.EVENT_LAYOUT.names:
                assert np.array_equal(back.column(name).astype(np.float64),
                                      np.asarray(cols[name], dtype=np.float64))
        ex.shutdown()
        pub_node.destroy_node()
        sub_node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
