"""Which container for the lossless full-rate block?  Evidence for docs/stream.md.

    eval "$(./run env)"; python bench/bench_containers.py [--sim-seconds 1] [--repeat 3]

Workload: a direct ``Simulator`` run at the default (impacting) operating point, 51.2 kHz,
in chunks of the node's chunk_duration (0.01 s = 512 samples per block).  Candidates, each
with its numpy encoder (the node's hot path) and decoder:

  JT    trajectory_msgs/JointTrajectory, today's block (messages.TrajectoryEncoder)
  PC2   sensor_msgs/PointCloud2, one per chunk, named float64 fields (ros/cloud.BLOCK_LAYOUT)
  MA    std_msgs/Float64MultiArray, labelled layout, sample-major (row = sample)
  MA-T  the same, field-major (row = field): the best case for a general compressor

Per candidate: bytes per sample; encode and decode CPU per sample (process time, best of
--repeat, ratio to JT measured in the same run); zstd file size per simulated second written
by the project's McapRecorder (zstd level 1, its chunking); per-message decode time of
rosbags (typestore.deserialize_cdr) and mcap_ros2 (DecoderFactory); bit-exactness of every
field against the Simulator's own SI arrays.  The CPU model is printed (lscpu).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from typing import Callable, Dict, List, Tuple

import numpy as np

from gear_dyn_ros import contract
from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.recording.fast_cdr import decode_joint_trajectory
from gear_dyn_ros.recording.writer import McapRecorder
from gear_dyn_ros.ros.encoders import cloud, messages
from machine import cpu_model

CHUNK = 0.01
RATE = 51200.0
FIELDS = cloud.BLOCK_LAYOUT.names


def reference_columns(s) -> Dict[str, np.ndarray]:
    return cloud.block_columns(s)


# -- Float64MultiArray --------------------------------------------------------------------
class MultiArrayEncoder:
    """std_msgs/Float64MultiArray with dims (sample, field) or (field, sample), names in the
    field dimension's label ('field:t,delta,...').  No header: the stamp is only the t field."""

    def __init__(self, field_major: bool) -> None:
        self.field_major = field_major
        self.label = 'field:' + ','.join(FIELDS)

    def encode(self, cols: Dict[str, np.ndarray]) -> bytes:
        n, k = len(cols['t']), len(FIELDS)
        lay = messages.Layout()
        lay.u32(2)
        dims = [('field', k), ('sample', n)] if self.field_major else [('sample', n),
                                                                       ('field', k)]
        for i, (name, size) in enumerate(dims):
            lay.string(self.label if name == 'field' else 'sample')
            lay.u32(size)
            lay.u32(size * (dims[1][1] if i == 0 else 1))
        lay.u32(0)                                  # data_offset
        lay.u32(n * k)
        lay._align(8)
        head = messages.ENCAPSULATION + bytes(lay.buf)
        arr = np.empty((k, n) if self.field_major else (n, k), dtype='<f8')
        for j, f in enumerate(FIELDS):
            if self.field_major:
                arr[j] = cols[f]
            else:
                arr[:, j] = cols[f]
        return head + arr.tobytes()

    @staticmethod
    def decode(data: bytes) -> Dict[str, np.ndarray]:
        body = memoryview(data)[4:]
        o = 0
        (ndim,) = np.frombuffer(body, '<u4', 1, o)
        o += 4
        dims = []
        for _ in range(int(ndim)):
            (ln,) = np.frombuffer(body, '<u4', 1, o)
            label = bytes(body[o + 4:o + 4 + int(ln) - 1]).decode()
            o += 4 + int(ln)
            o += (-o) % 4
            size, _stride = np.frombuffer(body, '<u4', 2, o)
            o += 8
            dims.append((label, int(size)))
        o += 4                                      # data_offset
        (count,) = np.frombuffer(body, '<u4', 1, o)
        o += 4
        o += (-o) % 8
        data_arr = np.frombuffer(body, '<f8', int(count), o)
        names = next(lab for lab, _ in dims if lab.startswith('field:'))[6:].split(',')
        arr = data_arr.reshape(dims[0][1], dims[1][1])
        if dims[0][0].startswith('field:'):
            return {n: arr[j] for j, n in enumerate(names)}
        return {n: arr[:, j] for j, n in enumerate(names)}


# -- the candidates -----------------------------------------------------------------------
def make_candidates() -> List[Tuple[str, str, Callable, Callable]]:
    jt = messages.TrajectoryEncoder(contract.FRAME_GEAR_PAIR, contract.JOINT_NAMES)
    pc = cloud.CloudEncoder(contract.FRAME_GEAR_PAIR, cloud.BLOCK_LAYOUT)
    ma, mat = MultiArrayEncoder(False), MultiArrayEncoder(True)

    def jt_encode(s, stamp):
        ns = messages.to_ns(s.t)
        gf = s.gear_force
        return jt.encode(int(ns[0]), ns - ns[0], np.column_stack((s.delta, s.disp)),
                         np.column_stack((s.delta_dot, s.vel)),
                         np.column_stack((s.delta_ddot, s.acc)),
                         np.column_stack((s.mesh_force, -gf, gf)))

    def jt_decode(data):
        _, t_ns, v = decode_joint_trajectory(data)
        cols = {'t': t_ns * 1e-9, 'delta': v[0, :, 0], 'delta_dot': v[1, :, 0],
                'delta_ddot': v[2, :, 0], 'mesh_force': v[3, :, 0]}
        for i, a in enumerate(cloud.BEARING_AXES):
            cols[a], cols[a + '_dot'], cols[a + '_ddot'] = (v[0, :, i + 1], v[1, :, i + 1],
                                                            v[2, :, i + 1])
        return cols

    def pc_decode(data):
        return cloud_decode.decode(data).columns()

    return [
        ('JT', 'trajectory_msgs/msg/JointTrajectory', jt_encode, jt_decode),
        ('PC2', 'sensor_msgs/msg/PointCloud2',
         lambda s, stamp: pc.encode(stamp, cloud.block_columns(s)), pc_decode),
        ('MA', 'std_msgs/msg/Float64MultiArray', lambda s, stamp: ma.encode(
            cloud.block_columns(s)), MultiArrayEncoder.decode),
        ('MA-T', 'std_msgs/msg/Float64MultiArray', lambda s, stamp: mat.encode(
            cloud.block_columns(s)), MultiArrayEncoder.decode),
    ]


def best_cpu(fn: Callable[[], None], repeat: int) -> float:
    best = float('inf')
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def exactness(decoded: List[Dict[str, np.ndarray]], whole) -> str:
    ref = reference_columns(whole)
    got = {k: np.concatenate([d[k] for d in decoded]) for k in decoded[0]}
    # the chunked run may end a few steps later than the single advance: common samples only
    m = min(len(ref['t']), len(got['t']))
    ref = {k: v[:m] for k, v in ref.items()}
    got = {k: v[:m] for k, v in got.items()}
    exact, lossy = [], []
    for name in FIELDS:
        if name not in got:
            continue
        (exact if np.array_equal(got[name], ref[name]) else lossy).append(name)
    missing = [f for f in FIELDS if f not in got]
    parts = [f'{len(exact)}/{len(FIELDS)} exact']
    if lossy:
        err = max(float(np.max(np.abs(got[n] - ref[n]))) for n in lossy)
        parts.append(f'lossy: {",".join(lossy)} (max err {err:.2g})')
    if missing:
        parts.append(f'missing: {",".join(missing)}')
    return '; '.join(parts)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--sim-seconds', type=float, default=1.0)
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--skip-containers', action='store_true')
    args = ap.parse_args(argv)
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)

    print(f'CPU: {cpu_model()} ({os.cpu_count()} logical CPUs), '
          f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}')
    p = GearParams()
    sim = Simulator(p, sample_rate=RATE)
    n_chunks = int(round(args.sim_seconds / CHUNK))
    chunks = [sim.advance(CHUNK).samples for _ in range(n_chunks)]
    whole = Simulator(p, sample_rate=RATE).advance(n_chunks * CHUNK).samples
    n = sum(len(c) for c in chunks)
    sim_t = n / RATE
    stamps = [int(messages.to_ns(c.t[:1])[0]) for c in chunks]
    print(f'workload: {n} samples in {len(chunks)} blocks, {sim_t:.3f} simulated s, default '
          f'parameters (omega_h {p.omega_h}, f_m {p.f_m}), {RATE:g} Hz')
    with tempfile.TemporaryDirectory() as folder:
        if not args.skip_containers:
            bench_containers(chunks, stamps, whole, n, sim_t, args.repeat, folder, store)
        bench_streams(args.sim_seconds, folder)
    bench_fine_grid(min(args.sim_seconds, 0.2))


def bench_containers(chunks, stamps, whole, n, sim_t, repeat, folder, store) -> list:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    rows = []
    for name, type_name, enc, dec in make_candidates():
        datas = [enc(c, st) for c, st in zip(chunks, stamps)]
        t_enc = best_cpu(lambda: [enc(c, st) for c, st in zip(chunks, stamps)],
                         repeat)
        decoded = [dec(d) for d in datas]
        t_dec = best_cpu(lambda: [dec(d) for d in datas], repeat)
        nbytes = sum(len(d) for d in datas)
        path = os.path.join(folder, name + '.mcap')
        c0 = time.process_time()
        with McapRecorder(path, compression='zstd') as rec:
            rec.write_many('/gear_dyn/samples', type_name, None, datas, stamps)
        t_rec = time.process_time() - c0
        size = os.path.getsize(path)
        k = min(5, len(datas))
        t_rb = best_cpu(lambda: [store.deserialize_cdr(d, type_name) for d in datas[:k]],
                        repeat) / k
        with open(path, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            c0 = time.process_time()
            n_mc = 0
            for _ in reader.iter_decoded_messages():
                n_mc += 1
                if n_mc >= k:
                    break
            t_mc = (time.process_time() - c0) / max(n_mc, 1)
        rows.append(dict(name=name, bytes_per_sample=nbytes / n,
                         enc_ns=t_enc / n * 1e9, dec_ns=t_dec / n * 1e9,
                         rec_cpu=t_rec / sim_t, mb_per_s=size / sim_t / 1e6,
                         raw_mb_per_s=nbytes / sim_t / 1e6, rosbags_ms=t_rb * 1e3,
                         mcap_ros2_ms=t_mc * 1e3, exact=exactness(decoded, whole)))
    print('A. the full-rate block (lossless), one message per 0.01 s chunk:')
    base = rows[0]
    print('| container | bytes/sample | encode ns/sample (vs JT) | decode ns/sample (vs JT) | '
          'raw MB/sim s | zstd MB/sim s (vs JT) | recorder CPU s/sim s | rosbags ms/block | '
          'mcap_ros2 ms/block | vs direct Simulator |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['name']} | {r['bytes_per_sample']:.1f} | {r['enc_ns']:.0f} "
              f"({r['enc_ns'] / base['enc_ns']:.2f}x) | {r['dec_ns']:.0f} "
              f"({r['dec_ns'] / base['dec_ns']:.2f}x) | {r['raw_mb_per_s']:.2f} | "
              f"{r['mb_per_s']:.2f} ({r['mb_per_s'] / base['mb_per_s']:.2f}x) | "
              f"{r['rec_cpu']:.3f} | {r['rosbags_ms']:.2f} | {r['mcap_ros2_ms']:.1f} | "
              f"{r['exact']} |")
    return rows


# -- part B: the batched streams and the DAQ channels -------------------------------------
def bench_streams(sim_seconds: float, folder: str) -> None:
    """zstd size per simulated second of each batched stream; DAQ CPU against the simulator."""
    from gear_dyn_ros.sensors.daq import channel_inputs, Daq, DaqConfig
    p = GearParams()
    print('B. batched streams at the default operating point, one message per 0.01 s chunk, '
          'zstd (McapRecorder):')
    print('| stream | fine grid | messages/sim s | raw MB/sim s | zstd MB/sim s | '
          'CPU s/sim s (simulator at that grid = 1) |')
    print('|---|---|---|---|---|---|')
    for rate, m in ((51200.0, 8), (25600.0, 8), (51200.0, 4)):
        cfg = DaqConfig(rate=rate, oversampling=m)
        sim = Simulator(p, sample_rate=cfg.fine_rate)
        sim.advance(CHUNK)                                  # numba warm
        n_chunks = int(round(sim_seconds / CHUNK))
        c0 = time.process_time()
        chunks = [sim.advance(CHUNK) for _ in range(n_chunks)]
        t_sim = time.process_time() - c0
        Daq(cfg).push(0.0, np.zeros((4096, len(cfg.channels))))    # numba warm
        daq = Daq(cfg)
        c0 = time.process_time()
        blocks = [daq.push(float(c.samples.t[0]), channel_inputs(c.samples, cfg.channels))
                  for c in chunks]
        t_daq = time.process_time() - c0
        d = sim.derived
        streams: Dict[str, Tuple[List[bytes], List[int]]] = {}
        for kind in ('f4', 'f8'):
            lay = cloud.daq_layout([(c.name, c.unit) for c in cfg.channels], kind)
            enc = cloud.CloudEncoder(contract.FRAME_GEAR_PAIR, lay)
            datas, stamps = [], []
            for b in blocks:
                cols = {'t': b.t}
                cols.update({n: b.values[:, j] for j, n in enumerate(daq.channel_names)})
                st = int(messages.to_ns(b.t[:1])[0]) if len(b) else 0
                datas.append(enc.encode(st, cols))
                stamps.append(st)
            streams[f'DAQ {len(daq.channel_names)} ch {kind} at {rate / 1e3:g} kHz'] = (
                datas, stamps)
        if rate == 51200.0 and m == 8:
            enc_p = cloud.CloudEncoder(contract.FRAME_GEAR_PAIR, cloud.POINCARE_LAYOUT)
            enc_e = cloud.CloudEncoder(contract.FRAME_GEAR_PAIR, cloud.EVENT_LAYOUT)
            st = [int(round(c.t_start * 1e9)) for c in chunks]
            streams['section points'] = (
                [enc_p.encode(s, cloud.poincare_columns(c.poincare, d.b_c, d.omega_n))
                 for s, c in zip(st, chunks)], st)
            streams['contact events'] = (
                [enc_e.encode(s, cloud.event_columns(c.events, c.events.position))
                 for s, c in zip(st, chunks)], st)
        for name, (datas, stamps) in streams.items():
            path = os.path.join(folder, f'stream{len(os.listdir(folder))}.mcap')
            with McapRecorder(path, compression='zstd') as rec:
                rec.write_many('/x', 'sensor_msgs/msg/PointCloud2', None, datas, stamps)
            size = os.path.getsize(path)
            raw = sum(len(x) for x in datas)
            cpu = f'{t_daq / sim_seconds:.3f} ({t_daq / t_sim:.2f})' if 'DAQ' in name else '-'
            print(f'| {name} | {cfg.fine_rate / 1e3:g} kHz | {len(datas) / sim_seconds:.0f} | '
                  f'{raw / sim_seconds / 1e6:.3f} | {size / sim_seconds / 1e6:.3f} | {cpu} |')


def bench_fine_grid(sim_seconds: float) -> None:
    """How fine the simulator's grid must be: DAQ output at M = 4, 8, 16 against M = 32.

    Point-sampling the dense output at M * rate folds what lies above M * rate / 2 (contact
    kinks make the accelerations broadband) before any digital filter can act.  The
    accelerometers are shown both point-sampled and with the box-car of velocities (the
    default, ``integrated_input``); the mesh force is point-sampled.
    """
    import dataclasses
    from gear_dyn_ros.sensors.daq import channel_inputs, Daq, DaqConfig, default_channels
    p = GearParams()
    point = tuple(dataclasses.replace(c, integrated_input=False) for c in default_channels())
    out, cost = {}, {}
    for m in (4, 8, 16, 32):
        for label, channels in (('boxcar', default_channels()), ('point', point)):
            if m == 32 and label == 'point':
                continue
            cfg = DaqConfig(rate=RATE, oversampling=m, channels=channels)
            sim = Simulator(p, sample_rate=cfg.fine_rate)
            Daq(cfg).push(0.0, np.zeros((4096, len(cfg.channels))))    # numba warm
            daq = Daq(cfg)
            parts, t_sim, t_daq = [], 0.0, 0.0
            for _ in range(int(round(sim_seconds / CHUNK))):
                c0 = time.process_time()
                s = sim.advance(CHUNK).samples
                c1 = time.process_time()
                parts.append(daq.push(float(s.t[0]), channel_inputs(s, channels)).values)
                t_sim, t_daq = t_sim + c1 - c0, t_daq + time.process_time() - c1
            out[m, label] = np.concatenate(parts)
            if label == 'boxcar':
                cost[m] = (t_sim / sim_seconds, t_daq / sim_seconds)
    ref = out[32, 'boxcar']
    skip = int(0.005 * RATE)

    def rel_db(m, label, cols):
        y = out[m, label]
        k = min(len(ref), len(y))
        d = y[skip:k, cols] - ref[skip:k, cols]
        rel = np.std(d, axis=0) / np.std(ref[skip:k, cols], axis=0)
        return float(np.max(20 * np.log10(np.maximum(rel, 1e-300))))

    print(f'C. fine grid: DAQ at {RATE:g} Hz from Simulator(sample_rate = M x {RATE:g}), '
          f'{sim_seconds:g} simulated s, rms error / rms against M = 32 (box-car):')
    print('| M | simulator CPU s/sim s | DAQ CPU s/sim s | accelerometers, point samples | '
          'accelerometers, box-car of velocities | mesh force, point samples |')
    print('|---|---|---|---|---|---|')
    for m in (4, 8, 16):
        print(f'| {m} | {cost[m][0]:.3f} | {cost[m][1]:.3f} | '
              f'{rel_db(m, "point", slice(0, 6)):.1f} dB | '
              f'{rel_db(m, "boxcar", slice(0, 6)):.1f} dB | '
              f'{rel_db(m, "boxcar", slice(6, 7)):.1f} dB |')
    print(f'| 32 | {cost[32][0]:.3f} | {cost[32][1]:.3f} | | (reference) | (reference) |')


if __name__ == '__main__':
    main()
