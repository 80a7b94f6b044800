"""MB per simulated second of every record_topics choice, recorded by the real node.

    eval "$(./run env)"; python bench/bench_record_sizes.py [--sim-seconds 2] [--daq-layouts]

A. For each choice: the sim node in this process (default parameters from the installed
   config/gear_params.yaml, real_time_factor 0, status line off) records ``--sim-seconds``
   with ``record_topics`` = the choice through its own in-process recorder (zstd, as a user's
   recording); then the file size / simulated seconds, per topic the share of the messages'
   raw bytes, and the file validated by reading it back with RunReader.
B. (``--daq-layouts``) Evidence for the DAQ container (docs/stream.md section 13): the same
   DAQ blocks (a direct Simulator run through sensors.Daq, the node's defaults) encoded as one
   cloud per sensor (each with its float64 t, the layout before 2026-12-14) and as one cloud
   with all channels sharing one t, with and without t, at zstd levels 1 and 3; each written
   alone by McapRecorder.  Baseline of the ratios: the per-sensor clouds at level 1.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from typing import Dict, List, Tuple

import rclpy
from rclpy.parameter import Parameter

from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.recording.writer import McapRecorder
from gear_dyn_ros.ros.encoders import cloud
from gear_dyn_ros.cli.sim import with_default_params_file
from gear_dyn_ros.ros.node.publishing import daq_config
from gear_dyn_ros.ros.node.sim_node import SimNode
from gear_dyn_ros.ros.settings import NodeSettings
from machine import cpu_model

CHOICES = ('all', 'lossless', 'compact', 'daq', 'events,poincare', 'samples')


def record(choice: str, sim_seconds: float, folder: str) -> Tuple[str, float, float]:
    """(file, simulated s, wall s) of one recording of ``choice`` by the node."""
    path = os.path.join(folder, choice.replace(',', '_') + '.mcap')
    node = SimNode(parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('stop_time', value=sim_seconds),
        Parameter('status_period', value=0.0), Parameter('record_topics', value=choice),
        Parameter('record_path', value=path)])
    w0 = time.perf_counter()
    try:
        while node.simulator.t < sim_seconds - 1e-9:
            rclpy.spin_once(node, timeout_sec=0.01)
        sim_t = node.simulator.t
    finally:
        node.destroy_node()
    return path, sim_t, time.perf_counter() - w0


def topic_bytes(path: str) -> Dict[str, int]:
    """Raw (uncompressed) message bytes per topic of a recording."""
    out: Dict[str, int] = {}
    with RunReader(path) as run:
        for _, channel, msg in run.raw_messages():
            out[channel.topic] = out.get(channel.topic, 0) + len(msg.data)
    return out


def bench_choices(sim_seconds: float, folder: str) -> None:
    print(f'A. record_topics choices, default point, {sim_seconds:g} simulated s each, zstd '
          '(the node\'s recorder):')
    print('| record_topics | file MB / sim s | raw MB / sim s | largest topics (raw MB / sim s) '
          '| messages read back |')
    print('|---|---|---|---|---|')
    for choice in CHOICES:
        path, sim_t, _ = record(choice, sim_seconds, folder)
        size = os.path.getsize(path) / sim_t / 1e6
        per = topic_bytes(path)
        raw = sum(per.values()) / sim_t / 1e6
        top = sorted(per.items(), key=lambda kv: -kv[1])[:3]
        with RunReader(path) as run:
            n = sum(run.count(t) for t in run.topics)
        tops = ', '.join(f'{t} {b / sim_t / 1e6:.2f}' for t, b in top)
        print(f'| `{choice}` | {size:.3f} | {raw:.3f} | {tops} | {n} |', flush=True)
        os.remove(path)


def _size(datas: List[bytes], stamps: List[int], level: int, folder: str, sim_s: float) -> float:
    path = os.path.join(folder, f'layout{len(os.listdir(folder))}.mcap')
    with McapRecorder(path, compression='zstd', zstd_level=level) as rec:
        rec.write_many('/x', 'sensor_msgs/msg/PointCloud2', None, datas, stamps)
    size = os.path.getsize(path)
    os.remove(path)
    return size / sim_s / 1e6


def bench_daq_layouts(sim_seconds: float, folder: str) -> None:
    from gear_dyn_ros.model import GearParams, Simulator
    from gear_dyn_ros.sensors.daq import channel_inputs, Daq
    cfg = daq_config(NodeSettings())
    sim = Simulator(GearParams(), sample_rate=cfg.fine_rate)
    daq = Daq(cfg)
    chunks = [sim.advance(0.01) for _ in range(int(round(sim_seconds / 0.01)))]
    blocks = [daq.push(float(c.samples.t[0]), channel_inputs(c.samples, cfg.channels))
              for c in chunks]
    stamps = [int(round(c.t_start * 1e9)) for c in chunks]
    names = daq.channel_names
    groups = {'one cloud per sensor (3)': (names[0:3], names[3:6], names[6:]),
              'one cloud, all channels': (names,)}

    def encoded(group: Tuple[str, ...], with_t: bool) -> List[bytes]:
        fields = ([('t', 'f8', 's')] if with_t else []) + [(n, 'f4', '') for n in group]
        enc = cloud.CloudEncoder('gear_pair', cloud.CloudLayout(fields))
        out = []
        for b, st in zip(blocks, stamps):
            cols = {'t': b.t} if with_t else {}
            cols.update({n: b.values[:, names.index(n)] for n in group})
            out.append(enc.encode(st, cols))
        return out

    print(f'B. DAQ layouts ({cfg.rate:g} Hz, {len(names)} float32 channels, '
          f'{sim_seconds:g} simulated s), zstd MB / sim s:')
    print('| layout | per-sample t | raw MB / sim s | level 1 | level 3 | vs baseline (level 1) |')
    print('|---|---|---|---|---|---|')
    base = None
    for label, group in groups.items():
        for with_t in (True, False):
            parts = [encoded(g, with_t) for g in group]
            raw = sum(len(x) for p in parts for x in p) / sim_seconds / 1e6
            z1 = sum(_size(p, stamps, 1, folder, sim_seconds) for p in parts)
            z3 = sum(_size(p, stamps, 3, folder, sim_seconds) for p in parts)
            base = base or z1
            print(f"| {label} | {'float64' if with_t else 'none'} | {raw:.3f} | {z1:.3f} | "
                  f'{z3:.3f} | {z1 / base:.2f}x |', flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--sim-seconds', type=float, default=2.0)
    ap.add_argument('--daq-layouts', action='store_true')
    args = ap.parse_args(argv)
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs; load average '
          f'{os.getloadavg()[0]:.1f}; {time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}')
    rclpy.init(args=with_default_params_file(['bench_record_sizes']))
    try:
        with tempfile.TemporaryDirectory() as folder:
            bench_choices(args.sim_seconds, folder)
            if args.daq_layouts:
                bench_daq_layouts(args.sim_seconds, folder)
    finally:
        rclpy.shutdown()


if __name__ == '__main__':
    main()
