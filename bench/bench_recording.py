"""Recording benchmark: recorder cost, file size per simulated second, node overhead, reading.

    ./run shell -c 'python bench/bench_recording.py [--sim-seconds 1] [--window 4]'
    (or: eval "$(./run env)"; python bench/bench_recording.py)

Every number is printed next to a baseline measured in the same run (shared 2-core machine):
  A. the byte stream of the real sim node (default parameters, 51.2 kHz) for N simulated
     seconds, captured through a sink, then written by McapRecorder per compression: CPU
     seconds per simulated second (= fraction of one core at real time), messages and MB per
     CPU second, file MB per simulated second; baseline = the node's own CPU per simulated
     second.  Every rate is per CPU second of this process (load-robust on a shared machine)
     except the sim s / wall s of B.
  B. the node at real_time_factor 0: simulated seconds per wall second, recording off vs on.
  C. the node at real_time_factor 1: process CPU, off vs on (CPU s per simulated s).
  D. reading the RTF 0 zstd file back: RunReader.samples(), poincare(), events(), daq()
     (items per CPU second, chunk reading and decompression included); then the ~/samples
     PointCloud2 blocks in memory through recording/cloud_decode.decode (what RunReader uses)
     vs our generic schema-driven CDR decoder (recording/cdr.py, the fallback) and rclpy
     deserialize_message, each followed by cloud_decode.from_message (the same columns).
The CPU model, the load average and the ROS_DOMAIN_ID (bench/ros_env.py) are printed first.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from typing import Any, Dict, List, Tuple

import rclpy
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2

from gear_dyn_ros.recording import cdr, cloud_decode, schemas
from gear_dyn_ros.recording import reader as rreader
from gear_dyn_ros.recording.writer import COMPRESSIONS, McapRecorder
from gear_dyn_ros.cli.sim import with_default_params_file
from gear_dyn_ros.ros.node.sim_node import SimNode
from machine import cpu_model
from ros_env import ros_on_loopback


def _node(rtf: float) -> SimNode:
    return SimNode(parameter_overrides=[Parameter('real_time_factor', value=rtf)])


class _Capture:
    """A sink (ros/sinks.py) keeping one (topic, type, qos, data, stamp) per message."""

    def __init__(self, calls: List[tuple]) -> None:
        self.calls = calls

    def write_many(self, topic, type_name, qos, datas, stamps_ns) -> None:
        self.calls.extend((topic, type_name, qos, d, s) for d, s in zip(datas, stamps_ns))

    def close(self) -> None:
        pass


def capture(sim_seconds: float) -> Tuple[List[tuple], float, float]:
    """(sink calls, node CPU s, wall s) for ``sim_seconds`` at real_time_factor 0."""
    node = _node(0.0)
    calls: List[tuple] = []
    node.add_sink(_Capture(calls))
    c0, w0 = time.process_time(), time.perf_counter()
    while node.simulator.t < sim_seconds:
        rclpy.spin_once(node, timeout_sec=0.01)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    sim_t = node.simulator.t
    node.destroy_node()
    return calls, cpu / sim_t, sim_t / wall


def _batches(calls: List[tuple]) -> List[tuple]:
    """Consecutive calls of one topic as one write_many batch (as the node emits them)."""
    from itertools import groupby
    out = []
    for topic, group in groupby(calls, key=lambda c: c[0]):
        group = list(group)
        out.append((topic, group[0][1], group[0][2], [g[3] for g in group],
                    [g[4] for g in group]))
    return out


def bench_writer(calls: List[tuple], sim_t: float, folder: str) -> List[dict]:
    rows = []
    nbytes = sum(len(c[3]) for c in calls)
    batches = _batches(calls)
    for comp, many in [(c, False) for c in COMPRESSIONS] + [('zstd', True), ('none', True)]:
        path = os.path.join(folder, f'w_{comp}_{many}.mcap')
        c0, w0 = time.process_time(), time.perf_counter()
        rec = McapRecorder(path, compression=comp, flush_interval=1.0)
        if many:
            for b in batches:
                rec.write_many(*b)
        else:
            for topic, type_name, qos, data, stamp in calls:
                rec(topic, type_name, qos, data, stamp)
        rec.close()
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        size = os.path.getsize(path)
        rows.append(dict(compression=comp + (' (write_many)' if many else ''),
                         cpu_per_sim_s=cpu / sim_t, wall=wall,
                         msgs_per_s=len(calls) / cpu, mb_per_s=nbytes / cpu / 1e6,
                         file_mb_per_sim_s=size / sim_t / 1e6, ratio=nbytes / size))
    return rows


def run_node(rtf: float, window: float, record: str, folder: str) -> Tuple[float, float]:
    """(simulated s per wall s, process CPU fraction) over ``window`` wall seconds."""
    node = _node(rtf)
    ctl = node.recording
    if record:
        node.set_parameters([Parameter('record_compression', value=record)])
        ok, msg = ctl.start(os.path.join(folder, f'node_{record}_{rtf:g}.mcap'))
        assert ok, msg
    t_end = time.perf_counter() + 0.5        # warm-up
    while time.perf_counter() < t_end:
        rclpy.spin_once(node, timeout_sec=0.01)
    s0, c0, w0 = node.simulator.t, time.process_time(), time.perf_counter()
    while time.perf_counter() - w0 < window:
        rclpy.spin_once(node, timeout_sec=0.01)
    sim, cpu, wall = node.simulator.t - s0, time.process_time() - c0, time.perf_counter() - w0
    ctl.close()
    node.destroy_node()
    return sim / wall, cpu / wall


def bench_reader(path: str) -> Dict[str, Any]:
    """Items per second of each RunReader view, and of three decoders on the same blocks."""
    out: Dict[str, Any] = {}
    with rreader.RunReader(path) as run:
        for name in ('samples', 'poincare', 'events', 'daq'):
            c0 = time.process_time()
            n = len(getattr(run, name)())
            out[name] = (n, n / (time.process_time() - c0))
        raw = [m.data for _, _, m in run.raw_messages([rreader.SAMPLES_TOPIC])]
    decoder = cdr.decoder_for(rreader.POINTCLOUD2,
                              schemas.message_definition(rreader.POINTCLOUD2))
    ways = {'cloud_decode': lambda d: cloud_decode.decode(d).columns(),
            'generic': lambda d: cloud_decode.from_message(decoder.decode(d)).columns(),
            'rclpy': lambda d: cloud_decode.from_message(
                deserialize_message(d, PointCloud2)).columns()}
    n = sum(len(cloud_decode.decode(d)) for d in raw)
    for name, way in ways.items():
        rounds = []
        for _ in range(3):              # CPU time, best of 3: the machine is shared
            c0 = time.process_time()
            for data in raw:
                way(data)
            rounds.append(time.process_time() - c0)
        out[name] = n / min(rounds)
    out['blocks'] = len(raw)
    return out


def main(argv: Any = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--sim-seconds', type=float, default=1.0)
    ap.add_argument('--window', type=float, default=4.0, help='wall s per node measurement')
    args = ap.parse_args(argv)
    domain = ros_on_loopback()
    load = os.getloadavg()
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical; load average {load[0]:.2f} '
          f'{load[1]:.2f} {load[2]:.2f}; ROS_DOMAIN_ID {domain}; '
          f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}', flush=True)
    rclpy.init(args=with_default_params_file(['bench_recording', '--ros-args',
                                              '--log-level', 'warn']))
    with tempfile.TemporaryDirectory() as folder:
        calls, node_cpu, node_speed = capture(args.sim_seconds)
        sim_t = max(c[4] for c in calls) * 1e-9
        nbytes = sum(len(c[3]) for c in calls)
        print(f'A. workload: {len(calls)} messages, {nbytes / 1e6:.1f} MB in {sim_t:.3f} '
              f'simulated s (51.2 kHz default parameters); node alone: '
              f'{node_cpu:.3f} CPU s per sim s, {node_speed:.2f}x real time')
        print('| compression | recorder CPU s / sim s (= share of one core at RTF 1) | '
              'vs node CPU | messages / CPU s | MB / CPU s in | file MB / sim s | ratio |')
        print('|---|---|---|---|---|---|---|')
        for r in bench_writer(calls, sim_t, folder):
            print(f"| {r['compression']} | {r['cpu_per_sim_s']:.3f} "
                  f"({100 * r['cpu_per_sim_s']:.1f} %) | "
                  f"{r['cpu_per_sim_s'] / node_cpu:.2f}x | {r['msgs_per_s']:.0f} | "
                  f"{r['mb_per_s']:.0f} | {r['file_mb_per_sim_s']:.2f} | {r['ratio']:.2f} |")
        del calls
        print('B/C. node with recording off vs on (CPU s per simulated s is load-robust; at RTF 1 '
              'it is the share of one core)')
        print('| mode | recording | sim s / wall s | process CPU / wall | CPU s per sim s | '
              'recording adds |')
        print('|---|---|---|---|---|---|')
        base = {}
        for rtf in (0.0, 1.0):
            for record in ('', 'zstd', 'lz4'):
                speed, cpu = run_node(rtf, args.window, record, folder)
                key = 'RTF 0' if rtf == 0 else 'RTF 1'
                per_sim = cpu / speed
                if not record:
                    base[key] = (speed, per_sim)
                    rel = '-'
                else:
                    rel = (f'{speed / base[key][0]:.2f}x speed, '
                           f'+{per_sim - base[key][1]:.3f} CPU s / sim s')
                print(f"| {key} | {record or 'off'} | {speed:.3f} | {100 * cpu:.1f} % | "
                      f'{per_sim:.3f} | {rel} |')
        path = os.path.join(folder, 'node_zstd_0.mcap')
        r = bench_reader(path)
        views = ', '.join(f'{name}() {r[name][0]} in {r[name][0] / max(r[name][1], 1e-9):.3f}'
                          ' CPU s'
                          f' ({r[name][1] / 1e6:.2f} M / CPU s)'
                          for name in ('samples', 'poincare', 'events', 'daq'))
        fast = r['cloud_decode']
        print(f'D. RunReader on the RTF 0 zstd file ({os.path.getsize(path) / 1e6:.1f} MB): '
              f'{views}')
        print(f'   ~/samples, {r["blocks"]} PointCloud2 blocks in memory, M samples / CPU s: '
              f'cloud_decode.decode {fast / 1e6:.2f}; generic CDR decoder '
              f'{r["generic"] / 1e6:.2f} ({fast / r["generic"]:.1f}x slower); rclpy deserialize '
              f'{r["rclpy"] / 1e6:.2f} ({fast / r["rclpy"]:.1f}x)')
    load = os.getloadavg()
    print(f'load average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}')
    rclpy.shutdown()


if __name__ == '__main__':
    main()
