"""Replay a recording into a real subscriber node: count, order, bytes, timing, /clock.

The replay runs as its own process (the installed ``replay`` entry point's module); the
subscriber lives in this process and takes the raw CDR bytes (``raw=True``).
"""

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from gear_dyn_ros.recording.writer import McapRecorder

T0 = 5_000_000_000                      # recording starts at 5 s of simulation time
SPAN = 2.0                              # seconds of recording
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def _messages():
    """(topic, type, qos, message, log_ns) sorted by time: 10 Hz samples, 20 Hz points, 50 Hz
    clock."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    out = []
    for i in range(int(SPAN * 50) + 1):
        t = T0 + i * 20_000_000
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(t, 10**9)
        out.append(('/clock', 'rosgraph_msgs/msg/Clock', RELIABLE, c, t))
        if i % 5 == 0:
            p = PointStamped()
            p.header.stamp = c.clock
            p.point.x = float(i)
            out.append(('/gear_dyn/poincare', 'geometry_msgs/msg/PointStamped', RELIABLE, p, t))
        if i % 10 == 0:
            j = JointTrajectory()
            j.header.stamp = c.clock
            j.joint_names = ['mesh']
            j.points = [JointTrajectoryPoint(positions=[float(i + k)], velocities=[0.0],
                                             accelerations=[0.0], effort=[1.0])
                        for k in range(8)]
            out.append(('/gear_dyn/samples', 'trajectory_msgs/msg/JointTrajectory',
                        QoSProfile(depth=200), j, t))
    return out


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp('replay') / 'run.mcap'
    rec = McapRecorder(str(path), flush_interval=0.5)
    expected = []
    for topic, type_name, qos, msg, t in _messages():
        data = serialize_message(msg)
        rec(topic, type_name, qos, data, t)
        expected.append((topic, data, t))
    rec.close()
    return path, expected


@pytest.fixture(scope='module')
def foreign_recording(tmp_path_factory):
    """Written by mcap_ros2's writer: its own schema text, no QoS metadata, no /clock."""
    from mcap_ros2.writer import Writer
    from gear_dyn_ros.recording.schemas import message_definition
    path = tmp_path_factory.mktemp('foreign') / 'foreign.mcap'
    with open(path, 'wb') as f:
        w = Writer(f)
        schema = w.register_msgdef('geometry_msgs/msg/PointStamped',
                                   message_definition('geometry_msgs/msg/PointStamped'))
        for i in range(20):
            w.write_message('/foreign/points', schema,
                            {'header': {'stamp': {'sec': 1, 'nanosec': i}, 'frame_id': 'f'},
                             'point': {'x': float(i), 'y': 0.0, 'z': 0.0}},
                            log_time=10**9 + i * 10_000_000)
        w.finish()
    return path


class Listener:
    """Subscriber node collecting (arrival monotonic time, raw bytes) per topic, and in
    ``sent`` the DDS source timestamp of each (the publisher's clock at its write, ns): the
    replay's own pace, whatever delays this process' executor thread adds to the arrivals."""

    def __init__(self, context, topics, types=None):
        from geometry_msgs.msg import PointStamped
        from rosgraph_msgs.msg import Clock
        from trajectory_msgs.msg import JointTrajectory
        types = {'/clock': Clock, '/gear_dyn/poincare': PointStamped,
                 '/gear_dyn/samples': JointTrajectory, '/foreign/points': PointStamped,
                 **(types or {})}
        self.node = rclpy.create_node('replay_listener', context=context)
        self.got = {t: [] for t in topics}
        self.sent = {t: [] for t in topics}
        self.subs = [self.node.create_subscription(
            types[t], t, (lambda data, info, t=t: self._take(t, data, info)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
            for t in topics]
        self.ex = SingleThreadedExecutor(context=context)
        self.ex.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _take(self, topic, data, info):
        self.sent[topic].append(info['source_timestamp'])
        self.got[topic].append((time.monotonic(), data))

    def _spin(self):
        while not self._stop:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self):
        self._stop = True
        self._thread.join()
        self.ex.shutdown()
        self.node.destroy_node()


def _replay(*args, wait=True):
    cmd = [sys.executable, '-m', 'gear_dyn_ros.cli.replay', *map(str, args),
           '--wait-subscribers', '15']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))
    if wait:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    return proc


def _settle(listener, want, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if all(len(listener.got[t]) >= n for t, n in want.items()):
            break
        time.sleep(0.05)
    time.sleep(0.2)


def test_rate_one_count_order_bytes_and_timing(context, recording):
    path, expected = recording
    topics = ['/clock', '/gear_dyn/poincare', '/gear_dyn/samples']
    listener = Listener(context, topics)
    try:
        _replay(path)
        want = {t: [(d, ts) for tt, d, ts in expected if tt == t] for t in topics}
        _settle(listener, {t: len(v) for t, v in want.items()})
        for t in topics:
            assert [d for _, d in listener.got[t]] == [d for d, _ in want[t]], t
        # Timing: replay never runs ahead of the recording (a lower bound: a loaded machine
        # only makes it later; the pace itself is measured in bench/, not asserted).  Read
        # on the publisher's write stamps: an arrival span shrinks when this process takes
        # the first message late (1.91 s for 2.0 s once, on 3 workers of 2 cores).
        sent = np.array(listener.sent['/clock']) * 1e-9
        log = np.array([ts for _, ts in want['/clock']]) * 1e-9
        assert sent[-1] - sent[0] >= (log[-1] - log[0]) - 0.05
    finally:
        listener.close()


def test_other_rate_start_offset_exact_order(context, recording):
    path, expected = recording
    topics = ['/clock', '/gear_dyn/poincare', '/gear_dyn/samples']
    listener = Listener(context, topics)
    try:
        _replay(path, '--rate', '8', '--start', '0.5')
        begin = T0 + 500_000_000
        want = {t: [d for tt, d, ts in expected if tt == t and ts >= begin] for t in topics}
        _settle(listener, {t: len(v) for t, v in want.items()})
        for t in topics:
            assert [d for _, d in listener.got[t]] == want[t], t
        from geometry_msgs.msg import PointStamped
        xs = [deserialize_message(d, PointStamped).point.x
              for _, d in listener.got['/gear_dyn/poincare']]
        assert xs == sorted(xs) and xs[0] == 25.0
    finally:
        listener.close()


def test_foreign_file_topic_filter_loop_and_synthesised_clock(context, foreign_recording,
                                                              recording):
    topics = ['/foreign/points', '/clock']
    listener = Listener(context, topics)
    proc = _replay(foreign_recording, '--rate', '4', '--loop', '--topics', '/foreign/points',
                   wait=False)
    try:
        _settle(listener, {'/foreign/points': 45}, timeout=30.0)
    finally:
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
        listener.close()
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    xs = [deserialize_message(d, PointStamped).point.x for _, d in listener.got['/foreign/points']]
    assert len(xs) >= 45
    assert xs[:40] == [float(i) for i in range(20)] * 2          # looped, in order
    clocks = [deserialize_message(d, Clock).clock for _, d in listener.got['/clock']]
    assert clocks and all(c.sec == 1 for c in clocks)              # from the log times
    assert proc.returncode == 0, err


def test_replay_reports_bad_file(tmp_path):
    bad = tmp_path / 'x.mcap'
    bad.write_bytes(b'garbage')
    proc = subprocess.run([sys.executable, '-m', 'gear_dyn_ros.cli.replay', str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and 'not an MCAP' in proc.stderr


def _cloud_types():
    from sensor_msgs.msg import PointCloud2
    return {'/gear_dyn/poincare': PointCloud2, '/gear_dyn/samples': PointCloud2}


CLOUD_TYPES = _cloud_types()
FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'fixtures')


@pytest.mark.parametrize('name', ['periodic_omega1.mcap', 'chaotic_omega1p6.mcap'])
def test_fixture_content(name):
    """The committed fixtures: real sim-node recordings (make_fixtures.py), < 1 MB."""
    from gear_dyn_ros import contract
    from gear_dyn_ros.recording.reader import RunReader
    path = os.path.join(FIXTURES, name)
    assert os.path.getsize(path) < 1_000_000
    with RunReader(path) as run:
        # (~/joint_states came after these recordings were made)
        assert {contract.resolve(t) for k, (t, _, _) in contract.TOPICS.items()
                if k != 'joint_states'} <= \
            set(run.topics)
        assert run.topics['/gear_dyn/samples'] == contract.POINTCLOUD2
        assert run.topics[contract.TF_STATIC] == contract.TF_MESSAGE_TYPE
        assert run.parameters['omega_h'] == (1.0 if 'omega1.' in name else 1.6)
        assert run.parameters['sample_rate'] == 16384.0
        assert run.parameters['real_time_factor'] == 0.0
        s, p, e = run.samples(), run.poincare(), run.events()
        assert run.count('/diagnostics') >= 1
        assert run.count(contract.TF_STATIC) == 1
    np.testing.assert_allclose(s.t, np.arange(len(s)) / 16384.0, rtol=0, atol=1e-15)  # no gap
    assert len(p) >= 1000 and len(s) >= 2400 and len(e) >= 1000
    assert set(e.kind) >= {'drive_contact_loss', 'drive_impact'}


def test_replay_fixture_exact_order_slow_rate(context):
    from gear_dyn_ros.recording.reader import RunReader
    path = os.path.join(FIXTURES, 'periodic_omega1.mcap')
    topics = ['/gear_dyn/poincare', '/gear_dyn/samples']
    with RunReader(path) as run:
        want = {t: [m.data for _, _, m in run.raw_messages([t])] for t in topics}
        span = (max(m.log_time for _, _, m in run.raw_messages(topics))
                - min(m.log_time for _, _, m in run.raw_messages(topics))) * 1e-9
    listener = Listener(context, topics, CLOUD_TYPES)
    try:
        _replay(path, '--rate', '0.1', '--topics', *topics, '--no-clock')
        _settle(listener, {t: len(v) for t, v in want.items()})
        for t in topics:
            # DDS pads a serialized payload to 4 bytes (PointCloud2 ends in one bool byte)
            assert [unpadded(d, len(w)) for (_, d), w in zip(listener.got[t], want[t])] \
                == want[t], t
            assert len(listener.got[t]) == len(want[t]), t
        # --rate 0.1 stretches the recording tenfold (a lower bound: never early; on the
        # publisher's write stamps, as above).
        sent = [s * 1e-9 for t in topics for s in listener.sent[t]]
        assert max(sent) - min(sent) >= 10 * span - 0.1, (max(sent) - min(sent), span)
    finally:
        listener.close()


def unpadded(data: bytes, length: int) -> bytes:
    """``data`` without the up to 3 zero bytes of CDR end padding beyond ``length``."""
    if len(data) - length in (1, 2, 3) and not any(data[length:]):
        return data[:length]
    return data


def test_legacy_fixture_still_reads():
    """A recording from before the PointCloud2 stream (JointTrajectory blocks, PointStamped
    section points, one DiagnosticArray per event on ~/impacts) reads through the same API."""
    from gear_dyn_ros.recording.reader import RunReader
    with RunReader(os.path.join(FIXTURES, 'legacy_periodic_omega1.mcap')) as run:
        assert run.topics['/gear_dyn/samples'] == 'trajectory_msgs/msg/JointTrajectory'
        assert run.topics['/gear_dyn/impacts'] == 'diagnostic_msgs/msg/DiagnosticArray'
        s, p, e = run.samples(), run.poincare(), run.events()
    np.testing.assert_allclose(np.diff(s.t), 1 / 8192.0, atol=1.5e-9)
    assert len(s) >= 1200 and len(p) >= 1000 and len(e) >= 1000
    assert set(e.kind) >= {'drive_contact_loss', 'drive_impact'} and set(e.channel) >= {'mesh'}
