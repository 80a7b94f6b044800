"""Recorded files follow rosbag2's MCAP layout and hold exactly the published bytes.

Independent reader: the ``mcap`` library's reader with ``mcap_ros2``'s decoder (shares no code
with gear_dyn_ros.recording).  Source: a real rclpy node publishing real serialized messages.
"""

import os
import re

from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from recording_fake_source import DT_NS, FakeGearSource, POINTS, STEP_NS
import yaml

from gear_dyn_ros import contract
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.ros.encoders import cloud
from gear_dyn_ros.ros.node.recording_control import RecordingControl
from gear_dyn_ros.recording.reader import McapReadError, RunReader
from gear_dyn_ros.ros.typed_reading import message_class

STEPS = 40
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string'}


@pytest.fixture(scope='module')
def recorded(context, tmp_path_factory):
    """One recording made through RecordingControl, with a live parameter change half way."""
    folder = tmp_path_factory.mktemp('rec')
    node = FakeGearSource(context=context)
    ctl = RecordingControl(node, snapshot=node.parameter_snapshot)
    node.set_parameters([Parameter('record_path', value=str(folder) + os.sep)])
    assert ctl.recording, ctl.status()
    for i in range(STEPS):
        if i == STEPS // 2:
            node.set_parameters([Parameter('omega_h', value=1.6)])
        node.step()
    node.set_parameters([Parameter('record_path', value='')])    # live stop
    assert not ctl.recording
    files = sorted(folder.glob('*.mcap'))
    assert len(files) == 1 and re.match(r'gear_dyn_\d{8}_\d{6}_\d+\.mcap', files[0].name)
    published = list(node.published)
    ctl.close()
    ctl.close()                                    # idempotent
    node.destroy_node()
    return files[0], published


def _same(decoded, original, path='msg'):
    """Field-by-field equality of an mcap_ros2 decoded object and an rclpy message."""
    if hasattr(original, 'get_fields_and_field_types'):
        for name in original.get_fields_and_field_types():
            _same(getattr(decoded, name), getattr(original, name), f'{path}.{name}')
    elif isinstance(original, (list, tuple)) or hasattr(original, 'tolist'):
        original = list(original)
        decoded = list(decoded)
        assert len(decoded) == len(original), path
        for i, (d, o) in enumerate(zip(decoded, original)):
            _same(d, o, f'{path}[{i}]')
    elif isinstance(original, bytes):         # rclpy 'byte' fields; mcap_ros2 gives ints
        want = original[0] if isinstance(decoded, int) else original
        assert (decoded if isinstance(decoded, int) else bytes(decoded)) == want, path
    else:
        assert decoded == original, (path, decoded, original)


def test_every_message_decodes_with_embedded_schema_and_equals_published(recorded):
    path, published = recorded
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        got = [(ch.topic, m.log_time, m.data, dec)
               for _, ch, m, dec in reader.iter_decoded_messages(log_time_order=False)]
    got = [g for g in got if g[0] != '/parameter_events']
    assert len(got) == len(published) > 0
    for (topic, t, data, dec), (p_topic, p_t, p_data) in zip(got, published):
        assert (topic, t) == (p_topic, p_t)
        assert data == p_data                    # the exact published CDR bytes
        cls = message_class(contract.TOPICS[_key(topic)][1])
        _same(dec, deserialize_message(p_data, cls))


def _key(topic):
    for key, (name, _, _) in contract.TOPICS.items():
        if contract.resolve(name) == topic:
            return key
    raise KeyError(topic)


def test_schema_text_is_installed_msg_files_byte_for_byte(recorded):
    path, _ = recorded
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary.schemas
    for schema in summary.schemas.values():
        assert schema.encoding == 'ros2msg'
        pkg, ns, name = schema.name.split('/')
        assert ns == 'msg'
        sections = schema.data.decode('utf-8').split('\n' + '=' * 80 + '\n')
        share = get_package_share_directory(pkg)
        with open(os.path.join(share, 'msg', name + '.msg'), 'rb') as f:
            assert sections[0].encode('utf-8') == f.read()
        seen = set()
        for section in sections[1:]:
            head, body = section.split('\n', 1)
            assert head.startswith('MSG: ')
            dep = head[5:]
            assert dep not in seen
            seen.add(dep)
            dpkg, dname = dep.split('/')
            with open(os.path.join(get_package_share_directory(dpkg), 'msg', dname + '.msg'),
                      'rb') as f:
                assert body.encode('utf-8') == f.read(), dep
        # every non-primitive field type of every section has a section of its own
        owners = [pkg] + [d.split('/')[0] for d in (s.split('\n', 1)[0][5:]
                                                    for s in sections[1:])]
        bodies = [sections[0]] + [s.split('\n', 1)[1] for s in sections[1:]]
        for owner, section in zip(owners, bodies):
            for line in section.splitlines():
                words = line.split('#')[0].split()
                if len(words) < 2 or '=' in words[1]:
                    continue
                t = re.sub(r'(\[.*\]|<=\d+)$', '', words[0])
                if t in PRIMITIVES:
                    continue
                assert (t if '/' in t else f'{owner}/{t}') in seen, (schema.name, t)


def test_channels_follow_rosbag2_profile(recorded):
    path, _ = recorded
    with open(path, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        names = [m.name for m in reader.iter_metadata()]
    assert header.profile == 'ros2'
    assert 'rosbag2' not in names
    topics = {c.topic: c for c in summary.channels.values()}
    expected = {contract.resolve(t) for t, _, _ in contract.TOPICS.values()}
    assert expected | {'/parameter_events'} <= set(topics)
    for topic, ch in topics.items():
        assert ch.message_encoding == 'cdr'
        schema = summary.schemas[ch.schema_id]
        profiles = yaml.safe_load(ch.metadata['offered_qos_profiles'])
        assert isinstance(profiles, list) and len(profiles) == 1
        q = profiles[0]
        assert list(q) == ['history', 'depth', 'reliability', 'durability', 'deadline',
                           'lifespan', 'liveliness', 'liveliness_lease_duration',
                           'avoid_ros_namespace_conventions']
        assert q['history'] == 'keep_last'
        assert q['reliability'] in ('reliable', 'best_effort')
        assert q['durability'] in ('volatile', 'transient_local')
        assert set(q['deadline']) == {'sec', 'nsec'}
        pkg, ns, name = schema.name.split('/')
        import json
        with open(os.path.join(get_package_share_directory(pkg), ns, name + '.json')) as f:
            want_hash = json.load(f)['type_hashes'][0]['hash_string']
        assert ch.metadata['topic_type_hash'] == want_hash
        if topic in expected:
            rel, dur, depth = contract.TOPICS[_key(topic)][2]
            assert (q['reliability'], q['durability'], q['depth']) == (rel, dur, depth)
    assert summary.statistics.message_count == sum(
        summary.statistics.channel_message_counts.values())
    assert summary.chunk_indexes and all(ci.message_index_offsets
                                         for ci in summary.chunk_indexes)


def test_indexed_reading_matches_mcap_library_order(recorded):
    path, _ = recorded
    with open(path, 'rb') as f:
        ref = [(ch.topic, m.log_time, m.data)
               for _, ch, m in make_reader(f).iter_messages(log_time_order=True)]
    with RunReader(path) as run:
        mine = [(ch.topic, m.log_time, m.data) for _, ch, m in run.raw_messages()]
        only = [m.data for _, _, m in run.raw_messages(['/gear_dyn/poincare'])]
    assert mine == ref
    assert only == [d for t, _, d in ref if t == '/gear_dyn/poincare']


def test_reader_api_arrays_match_published(recorded):
    path, published = recorded
    with RunReader(path) as run:
        assert run.topics['/gear_dyn/samples'] == 'sensor_msgs/msg/PointCloud2'
        assert run.parameters['force_sign'] == 'consistent'
        assert run.parameters['bearing_half_clearance'] == [1e-5] * 6
        assert run.parameters['omega_h'] == 1.0
        assert run.metadata['gear_dyn_recording']['node'] == '/gear_dyn'
        changes = run.parameter_changes()
        assert changes == [(pytest.approx(STEPS // 2 * STEP_NS * 1e-9), {'omega_h': 1.6})]
        s = run.samples()
        p = run.poincare()
        e = run.events()
        typed = list(run.messages(['/gear_dyn/poincare']))
    assert len(s) == STEPS * POINTS
    k = np.arange(STEPS * POINTS)
    names = cloud.BLOCK_LAYOUT.names          # the fake source puts 1e-6 (k + field index)
    col = (lambda *fs: 1e-6 * (k[:, None] + np.array([names.index(f) for f in fs])[None, :]))
    axes = ('x1', 'y1', 'z1', 'x2', 'y2', 'z2')
    np.testing.assert_array_equal(s.positions, col('delta', *axes))
    np.testing.assert_array_equal(s.velocities, col('delta_dot', *(a + '_dot' for a in axes)))
    np.testing.assert_array_equal(s.accelerations,
                                  col('delta_ddot', *(a + '_ddot' for a in axes)))
    np.testing.assert_array_equal(s.effort[:, 0], col('mesh_force')[:, 0])
    assert np.isnan(s.effort[:, 1:]).all()      # the block carries F_n only (gear_force derived)
    np.testing.assert_array_equal(s.delta, col('delta')[:, 0])
    np.testing.assert_array_equal(s.mesh_force, col('mesh_force')[:, 0])
    t_ns = (k // POINTS) * STEP_NS + (k % POINTS) * DT_NS
    np.testing.assert_array_equal(s.t, t_ns * 1e-9)
    assert s.joint_names == contract.JOINT_NAMES
    steps = np.arange(STEPS)
    np.testing.assert_array_equal(p.delta, 1e-6 * steps)
    np.testing.assert_array_equal(p.delta_dot, -1e-3 * steps)
    np.testing.assert_array_equal(p.mesh_force, 10.0 * steps)
    np.testing.assert_array_equal(p.t, steps * STEP_NS * 1e-9)
    ev_steps = steps[steps % 3 == 0]
    assert list(e.kind) == ['drive_impact'] * len(ev_steps)
    assert list(e.channel) == ['mesh'] * len(ev_steps)
    np.testing.assert_array_equal(e.velocity, -0.01 * ev_steps)
    np.testing.assert_array_equal(e.t, ev_steps * STEP_NS * 1e-9)
    assert [cloud_decode.from_message(m).column('delta')[0] for _, _, m in typed] == \
        list(1e-6 * steps)
    # the published stream itself agrees with the generator the test uses
    assert sum(1 for t, _, _ in published if t == '/gear_dyn/samples') == STEPS
    # ... and with what rclpy makes of the bytes that were published (not the generator).
    from sensor_msgs.msg import PointCloud2
    msgs = [cloud_decode.from_message(deserialize_message(d, PointCloud2))
            for t, _, d in published if t == '/gear_dyn/samples']
    np.testing.assert_array_equal(s.velocities[:, 1], np.concatenate(
        [m.column('x1_dot') for m in msgs]))
    np.testing.assert_array_equal(s.t, np.concatenate([m.column('t') for m in msgs]))


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_compressions_read_back(context, tmp_path, compression):
    node = FakeGearSource(context=context)
    ctl = RecordingControl(node, snapshot=node.parameter_snapshot)
    node.set_parameters([Parameter('record_compression', value=compression)])
    ok, path = ctl.start(str(tmp_path / 'c.mcap'))
    assert ok, path
    for _ in range(5):
        node.step()
    ctl.close()
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        chunks = reader.get_summary().chunk_indexes
        n = sum(1 for _ in reader.iter_decoded_messages())
    assert {c.compression for c in chunks} == {'' if compression == 'none' else compression}
    assert n == len(node.published)
    node.destroy_node()


def test_invalid_compression_rejected_and_bad_path_reported(context, tmp_path):
    node = FakeGearSource(context=context)
    ctl = RecordingControl(node, snapshot=node.parameter_snapshot)
    res = node.set_parameters([Parameter('record_compression', value='gzip')])[0]
    assert not res.successful and 'zstd' in res.reason
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    ok, msg = ctl.start(str(blocker / 'sub' / 'x.mcap'))      # parent is a regular file
    assert not ok and 'cannot' in msg
    level, text, _ = ctl.status()
    assert level == 2 and 'cannot' in text
    assert not (blocker / 'sub').exists()
    node.step()                                  # streaming goes on without a recorder
    # The rejected compression left the valid one in force: the next file is zstd.
    ok, path = ctl.start(str(tmp_path / 'good.mcap'))
    assert ok, path
    node.step()
    ctl.close()
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        assert {c.compression for c in reader.get_summary().chunk_indexes} == {'zstd'}
        assert sum(1 for _ in reader.iter_messages()) > 0
    node.destroy_node()


def test_services_start_and_stop(context, tmp_path):
    from std_srvs.srv import Trigger
    node = FakeGearSource(context=context)
    ctl = RecordingControl(node, snapshot=node.parameter_snapshot)
    node.set_parameters([Parameter('record_path', value=str(tmp_path))])
    ctl.stop()                                   # started by the parameter; restart by service
    client_node = rclpy.create_node('recording_client', context=context)
    start = client_node.create_client(Trigger, '/gear_dyn/start_recording')
    stop = client_node.create_client(Trigger, '/gear_dyn/stop_recording')
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    ex.add_node(client_node)

    def call(client):
        assert client.wait_for_service(timeout_sec=10.0)
        fut = client.call_async(Trigger.Request())
        ex.spin_until_future_complete(fut, timeout_sec=10.0)
        return fut.result()

    r = call(start)
    assert r.success and r.message.endswith('.mcap'), r.message
    assert not call(start).success               # already recording
    for _ in range(3):
        node.step()
    r = call(stop)
    assert r.success and 'messages' in r.message
    assert not call(stop).success
    with RunReader(ctl.last_file) as run:
        assert run.count('/gear_dyn/samples') == 3
    ex.shutdown()
    client_node.destroy_node()
    node.destroy_node()                          # runs close() through the hook
    assert not ctl.recording


def test_damaged_files_raise_clear_errors(tmp_path):
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(b'not an mcap file at all')
    with pytest.raises(McapReadError, match='not an MCAP'):
        RunReader(bad)
    with pytest.raises(McapReadError, match='cannot open'):
        RunReader(tmp_path / 'missing.mcap')


def test_indexed_reading_with_overlapping_chunks(tmp_path):
    """Small chunks whose time ranges overlap (stamps not monotonic across topics)."""
    from geometry_msgs.msg import PointStamped
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message
    from gear_dyn_ros.recording.writer import McapRecorder
    path = tmp_path / 'overlap.mcap'
    rng = np.random.default_rng(1)
    with McapRecorder(str(path), chunk_size=600, compression='lz4') as rec:
        for i in range(300):
            m = PointStamped()
            m.point.x = float(i)
            t = int(i * 1000 + rng.integers(-5000, 5000) + 10_000)
            rec('/a' if i % 3 else '/b', 'geometry_msgs/msg/PointStamped', QoSProfile(depth=1),
                serialize_message(m), t)
    with open(path, 'rb') as f:
        reader = make_reader(f)
        assert len(reader.get_summary().chunk_indexes) > 10
        ref = [(ch.topic, m.log_time, m.data)
               for _, ch, m in reader.iter_messages(log_time_order=True)]
    with RunReader(path) as run:
        mine = [(ch.topic, m.log_time, m.data) for _, ch, m in run.raw_messages()]
        b = [m.log_time for _, _, m in run.raw_messages(['/b'])]
    assert mine == ref and len(mine) == 300
    assert b == sorted(b) and len(b) == 100


def test_fast_decoders_agree_with_rclpy(recorded):
    from diagnostic_msgs.msg import DiagnosticArray
    from gear_dyn_ros.recording.fast_cdr import decode_diagnostic_array
    from sensor_msgs.msg import PointCloud2
    path, published = recorded
    checked = 0
    for topic, _, data in published:
        if topic == '/diagnostics':
            stamp, statuses = decode_diagnostic_array(data)
            m = deserialize_message(data, DiagnosticArray)
            assert stamp == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            assert statuses == [(s.name, {v.key: v.value for v in s.values}) for s in m.status]
            checked += 1
        elif topic in ('/gear_dyn/samples', '/gear_dyn/poincare', '/gear_dyn/events'):
            fast = cloud_decode.decode(data)
            m = deserialize_message(data, PointCloud2)
            slow = cloud_decode.from_message(m)
            assert fast.names == tuple(f.name for f in m.fields)
            assert fast.stamp_ns == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            for name in fast.names:
                np.testing.assert_array_equal(fast.column(name), slow.column(name))
            checked += 1
    assert checked > STEPS


def test_write_many_equals_single_writes(recorded, tmp_path):
    """The batch entry point writes the same records, across chunk boundaries too."""
    from itertools import groupby
    from rclpy.qos import QoSProfile
    from gear_dyn_ros.recording.writer import McapRecorder
    _, published = recorded
    types = {contract.resolve(t): ty for t, ty, _ in contract.TOPICS.values()}
    paths = []
    for mode in ('single', 'many'):
        path = tmp_path / f'{mode}.mcap'
        with McapRecorder(str(path), chunk_size=20_000) as rec:
            for topic, group in groupby(published, key=lambda p: p[0]):
                group = list(group)
                if mode == 'single':
                    for _, t, data in group:
                        rec(topic, types[topic], QoSProfile(depth=1), data, t)
                else:
                    rec.write_many(topic, types[topic], QoSProfile(depth=1),
                                   [g[2] for g in group], [g[1] for g in group])
        paths.append(path)
    got = []
    for path in paths:
        with open(path, 'rb') as f:
            reader = make_reader(f, validate_crcs=True)
            got.append([(ch.topic, m.log_time, m.sequence, m.data)
                        for _, ch, m in reader.iter_messages(log_time_order=False)])
            assert len(reader.get_summary().chunk_indexes) > 3
    assert got[0] == got[1] and len(got[0]) == len(published)
