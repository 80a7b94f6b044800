"""The pieces of this branch put together the way docs/explanation/stream.md ("In the node") wires
them into the node: one Simulator at M x 51.2 kHz, the lossless block as every M-th sample, DAQ
clouds, section and event clouds, live streams, /tf_static, all into the project's recorder and
read back with mcap and the rclpy-free decoder."""

from gear_dyn_ros.model import GearParams, Samples, Simulator
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.recording.writer import McapRecorder
from gear_dyn_ros.ros.encoders import cloud, frames
from gear_dyn_ros.ros.encoders.messages import to_ns
from gear_dyn_ros.sensors.daq import channel_inputs, Daq, DaqConfig
from gear_dyn_ros.sensors.live import LiveStreams
from mcap.reader import make_reader
import numpy as np

PC2 = 'sensor_msgs/msg/PointCloud2'


def test_reference_wiring_into_a_recording(tmp_path):
    p = GearParams()
    rate, m, chunk_s, n_chunks = 51200.0, 4, 0.01, 12
    cfg = DaqConfig(rate=rate, oversampling=m)
    sim = Simulator(p, sample_rate=cfg.fine_rate)
    d = sim.derived
    daq, live = Daq(cfg), LiveStreams(rate, 400.0)
    pair, pinion, gear = frames.frame_names('rig/')
    enc = {
        '/samples': cloud.CloudEncoder(pair, cloud.BLOCK_LAYOUT),
        '/poincare': cloud.CloudEncoder(pair, cloud.POINCARE_LAYOUT),
        '/events': cloud.CloudEncoder(pair, cloud.EVENT_LAYOUT),
        '/daq/pinion_accel': cloud.CloudEncoder(pinion, cloud.daq_layout(
            [(a, 'm/s^2') for a in ('accel_x', 'accel_y', 'accel_z')])),
        '/daq/gear_accel': cloud.CloudEncoder(gear, cloud.daq_layout(
            [(a, 'm/s^2') for a in ('accel_x', 'accel_y', 'accel_z')])),
        '/daq/mesh_force': cloud.CloudEncoder(pair, cloud.daq_layout([('mesh_force', 'N')])),
    }
    path = str(tmp_path / 'run.mcap')
    index = 0
    live_t = []
    with McapRecorder(path) as rec:
        rec.write(frames.TF_STATIC_TOPIC, frames.TF_MESSAGE_TYPE, None,
                  frames.encode_tf_message(frames.static_transforms(p, 'rig/')), 0)
        for _ in range(n_chunks):
            c = sim.advance(chunk_s)
            fine = c.samples
            sel = slice((-index) % m, None, m)
            index += len(fine)
            block = Samples.from_rows(fine.raw[sel], p, d)
            stamp = int(to_ns([c.t_start])[0])
            out = {'/samples': cloud.block_columns(block),
                   '/poincare': cloud.poincare_columns(c.poincare, d.b_c, d.omega_n),
                   '/events': cloud.event_columns(c.events, c.events.position)}
            b = daq.push(float(fine.t[0]), channel_inputs(fine, cfg.channels))
            names = ('accel_x', 'accel_y', 'accel_z')
            out['/daq/pinion_accel'] = dict(t=b.t, **{n: b.values[:, i]
                                                      for i, n in enumerate(names)})
            out['/daq/gear_accel'] = dict(t=b.t, **{n: b.values[:, 3 + i]
                                                    for i, n in enumerate(names)})
            out['/daq/mesh_force'] = {'t': b.t, 'mesh_force': b.values[:, 6]}
            for topic, cols in out.items():
                rec.write(topic, PC2, None, enc[topic].encode(stamp, cols), stamp)
            live_t.append(live.push(block).t)

    got = {}
    with open(path, 'rb') as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic == frames.TF_STATIC_TOPIC:
                got.setdefault(channel.topic, []).append(message.data)
                continue
            got.setdefault(channel.topic, []).append(cloud_decode.decode(message.data))
    assert len(got[frames.TF_STATIC_TOPIC]) == 1
    for topic in enc:
        assert len(got[topic]) == n_chunks                  # one cloud per chunk, always
        stamps = [c.stamp_ns for c in got[topic]]
        assert stamps == sorted(stamps) and len(set(stamps)) == n_chunks
    # the block is a direct 51.2 kHz run, bit for bit
    direct = Simulator(p, sample_rate=rate).advance(n_chunks * chunk_s).samples
    t = np.concatenate([c.column('t') for c in got['/samples']])
    acc = np.concatenate([c.column('x1_ddot') for c in got['/samples']])
    k = min(len(t), len(direct))
    assert k > 0.99 * n_chunks * chunk_s * rate
    assert np.array_equal(t[:k], direct.t[:k]) and np.array_equal(acc[:k], direct.acc[:k, 0])
    # the DAQ output is on its own grid k / rate from t0 = 0, in the sensors' frames
    td = np.concatenate([c.column('t') for c in got['/daq/gear_accel']])
    np.testing.assert_array_equal(td, np.arange(len(td)) / rate)
    assert {c.frame_id for c in got['/daq/gear_accel']} == {'rig/gear_bearing'}
    assert td[-1] > n_chunks * chunk_s - 2 * daq.latency_s
    lt = np.concatenate(live_t)
    np.testing.assert_array_equal(lt, np.arange(len(lt)) / 400.0)
