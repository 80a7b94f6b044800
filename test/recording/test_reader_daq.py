"""RunReader.daq: the one ~/daq cloud, and the per-sensor clouds of files recorded before it."""

from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.recording.writer import McapRecorder
from gear_dyn_ros.ros.encoders import cloud
import numpy as np
import pytest

RATE = 51200.0
NAMES = tuple(f'{b}_accel_{a}' for b in ('pinion', 'gear') for a in 'xyz') + ('mesh_force',)


def _blocks(n_blocks=4, n=64):
    rng = np.random.default_rng(7)
    out = []
    for k in range(n_blocks):
        t = (k * n + np.arange(n)) / RATE
        out.append((int(k * n / RATE * 1e9), t, rng.normal(size=(n, 7)).astype(np.float32)))
    return out


def test_one_cloud_and_the_per_sensor_clouds_read_the_same(tmp_path):
    blocks = _blocks()
    new, old = tmp_path / 'new.mcap', tmp_path / 'old.mcap'
    enc = cloud.CloudEncoder('gear_pair', cloud.daq_layout([(n, '') for n in NAMES]))
    with McapRecorder(str(new)) as rec:
        for st, t, v in blocks:
            rec.write('/gear_dyn/daq', 'sensor_msgs/msg/PointCloud2', None,
                      enc.encode(st, {'t': t, **{n: v[:, j] for j, n in enumerate(NAMES)}}), st)
    acc = [('accel_x', ''), ('accel_y', ''), ('accel_z', '')]
    per_sensor = {'/gear_dyn/daq/pinion_accel': (acc, (0, 1, 2)),
                  '/gear_dyn/daq/gear_accel': (acc, (3, 4, 5)),
                  '/gear_dyn/daq/mesh_force': ([('mesh_force', 'N')], (6,))}
    with McapRecorder(str(old)) as rec:
        for st, t, v in blocks:
            for topic, (fields, cols) in per_sensor.items():
                e = cloud.CloudEncoder('gear_pair', cloud.daq_layout(fields))
                rec.write(topic, 'sensor_msgs/msg/PointCloud2', None, e.encode(
                    st, {'t': t, **{f[0]: v[:, j] for f, j in zip(fields, cols)}}), st)
    t_all = np.concatenate([b[1] for b in blocks])
    v_all = np.concatenate([b[2] for b in blocks])
    for path in (new, old):
        with RunReader(str(path)) as run:
            q = run.daq()
        assert sorted(q.channels) == sorted(NAMES), path
        np.testing.assert_array_equal(q.t, t_all)
        for j, name in enumerate(NAMES):
            np.testing.assert_array_equal(q.channels[name], v_all[:, j])
        assert q.rate == pytest.approx(RATE)


def test_no_daq_recorded_gives_empty_arrays(tmp_path):
    path = tmp_path / 'none.mcap'
    with McapRecorder(str(path)) as rec:
        rec.write('/clock', 'rosgraph_msgs/msg/Clock', None, b'\x00\x01\x00\x00' + bytes(8), 0)
    with RunReader(str(path)) as run:
        q = run.daq()
    assert len(q) == 0 and q.channels == {}
