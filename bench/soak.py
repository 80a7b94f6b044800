"""Soak benchmark (issue 9): the node at real time for an hour, recording, every topic heard.

Run from the repository root with the package environment::

    eval "$(./run env)" && python bench/soak.py [--minutes 60] [--out DIR] [--json FILE]
    eval "$(./run env)" && python bench/soak.py --recorder-hours 1     # the writer alone

Node mode (default): the installed ``sim`` node runs with its default settings (51.2 kHz,
real time) and ``record_path`` set, so the recorder runs in the node at default settings; this
process subscribes to every topic of ``contract.TOPICS`` (raw CDR, the publishers' QoS) and
checks the ``~/samples`` stream block by block.  Reported:

- node RSS over time (psutil, every ``--sample-every`` s) and its slope after a warm-up
  (least squares, MB per hour) - the recorder's memory target is <= 10 MB per hour;
- gaps: a block whose first sample is not one sample period after the previous block's last
  (heard live, and again in the file), with the samples missing;
- drops: blocks in the file that the live subscriber never received;
- the real-time factor (simulated seconds per wall second) and the node's CPU share;
- the file's validity: our reader and the independent ``mcap`` reader (every chunk's CRC, the
  summary's statistics against a full count).

Recorder mode (``--recorder-hours``): ``McapRecorder`` alone, at default settings, fed the
node's traffic at full speed (full-rate blocks of about the default size every 10 ms of
simulation time plus the live streams) into a stream that only counts bytes; RSS and Python
heap growth per simulated hour, without the node's own allocations in the measurement.

Both modes print the CPU model (``lscpu``) and a baseline measured in the same run: the RSS of
the first sample, against which growth is given.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import tempfile
import time
import tracemalloc
from typing import Any, Dict, List, Optional

import numpy as np
import psutil

from gear_dyn_ros import contract
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.recording.reader import RunReader, SAMPLES_TOPIC
from gear_dyn_ros.recording.writer import McapRecorder
from machine import cpu_model
from ros_env import claim_domain

ROOT = Path(__file__).resolve().parents[1]
SIM_EXE = ROOT / 'install' / 'gear_dyn_ros' / 'lib' / 'gear_dyn_ros' / 'sim'
MB = 1 << 20


def slope_mb_per_hour(t_s: List[float], rss: List[int], warmup_s: float) -> float:
    """Least-squares RSS slope after the warm-up [MB/h] (nan with fewer than 3 points)."""
    t = np.array(t_s)
    r = np.array(rss, dtype=float) / MB
    keep = t >= warmup_s
    if keep.sum() < 3:
        return float('nan')
    return float(np.polyfit(t[keep], r[keep], 1)[0] * 3600.0)


class BlockChecker:
    """Continuity of the ~/samples blocks (one PointCloud2 per chunk, a float64 ``t`` column
    [s]): gaps between consecutive blocks, in samples."""

    def __init__(self, sample_rate: float) -> None:
        self.dt_ns = 1e9 / sample_rate
        self.last_ns: Optional[int] = None
        self.blocks = 0
        self.samples = 0
        self.gaps = 0
        self.missing = 0
        self.first_ns: Dict[int, int] = {}        # block start -> points (to match the file)

    def add(self, data: bytes) -> int:
        t_ns = np.rint(cloud_decode.decode(data).column('t') * 1e9).astype(np.int64)
        if not t_ns.size:
            return -1
        first = int(t_ns[0])
        if self.last_ns is not None:
            step = (first - self.last_ns) / self.dt_ns
            if step > 1.5:
                self.gaps += 1
                self.missing += int(round(step)) - 1
        self.last_ns = int(t_ns[-1])
        self.blocks += 1
        self.samples += int(t_ns.size)
        return first


# -- node mode -------------------------------------------------------------------------------

class Listener:
    """A subscriber on every topic (raw bytes, the publishers' QoS); samples are checked."""

    def __init__(self, sample_rate: float) -> None:
        import rclpy
        from rclpy.qos import QoSProfile
        from gear_dyn_ros.ros.typed_reading import message_class, qos_profile
        self.node = rclpy.create_node('gear_dyn_soak_listener')
        self.counts = {key: 0 for key in contract.TOPICS}
        self.check = BlockChecker(sample_rate)
        self.heard_blocks: set = set()
        for key, (topic, type_name, spec) in contract.TOPICS.items():
            qos: QoSProfile = qos_profile(spec)
            self.node.create_subscription(message_class(type_name), contract.resolve(topic),
                                          lambda data, key=key: self._got(key, data), qos,
                                          raw=True)

    def _got(self, key: str, data: bytes) -> None:
        self.counts[key] += 1
        if key == 'samples':
            self.heard_blocks.add(self.check.add(data))

    def spin(self, seconds: float) -> None:
        import rclpy
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)


def check_file(path: str, sample_rate: float, heard: set) -> Dict[str, Any]:
    """Our reader and the mcap reader over the whole file, streaming (bounded memory)."""
    from mcap.reader import make_reader
    from mcap.records import Message as McapMessage
    from mcap.stream_reader import StreamReader
    out: Dict[str, Any] = {'path': path, 'bytes': os.path.getsize(path)}
    check = BlockChecker(sample_rate)
    dropped = outside = 0
    heard_ns = [h for h in heard if h >= 0]
    lo, hi = (min(heard_ns), max(heard_ns)) if heard_ns else (0, -1)
    with RunReader(path) as run:
        out['statistics_messages'] = int(run.statistics.message_count)
        out['chunks'] = int(run.statistics.chunk_count)
        for _, _, msg in run.raw_messages([SAMPLES_TOPIC]):
            first = check.add(msg.data)
            if lo <= first <= hi:        # the live window: the listener was subscribed
                dropped += first not in heard
            else:
                outside += 1
    out.update(file_blocks=check.blocks, file_samples=check.samples, file_gaps=check.gaps,
               file_missing_samples=check.missing, live_drops_blocks=dropped,
               file_blocks_outside_live_window=outside)
    # The independent reader linearly (mcap's StreamReader: one chunk at a time); its seeking
    # reader's iter_messages keeps every message index and was OOM-killed at 23.8 GB RSS on a
    # one-hour (33 GB) recording.
    with open(path, 'rb') as f:
        n = sum(1 for rec in StreamReader(f, validate_crcs=True).records
                if isinstance(rec, McapMessage))
    with open(path, 'rb') as f:
        stats = make_reader(f).get_summary().statistics.message_count
    out['mcap_reader_messages'] = n
    out['valid'] = bool(n == stats == out['statistics_messages'])
    return out


def soak_node(args: argparse.Namespace) -> Dict[str, Any]:
    import rclpy
    folder = Path(args.out or tempfile.mkdtemp(prefix='gear_dyn_soak_'))
    folder.mkdir(parents=True, exist_ok=True)
    record = folder / 'soak.mcap'
    if record.exists():
        record.unlink()
    log = open(folder / 'node.log', 'w')
    ros_args = [] if args.no_record else ['-p', f'record_path:={record}']
    proc = subprocess.Popen([str(SIM_EXE), '--ros-args'] + ros_args,
                            stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    listener = Listener(args.sample_rate)
    node = psutil.Process(proc.pid)
    samples: List[Dict[str, float]] = []
    t_end = args.minutes * 60.0
    try:
        deadline = time.monotonic() + 180.0
        while listener.check.blocks == 0:         # numba warm-up, discovery
            listener.spin(0.5)
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f'the node did not stream; see {folder / "node.log"}')
        t0, c0, s0 = time.monotonic(), node.cpu_times(), listener.check.last_ns
        while True:
            now = time.monotonic() - t0
            cpu = node.cpu_times()
            samples.append({'t_s': now, 'rss': node.memory_info().rss,
                            'cpu_s': cpu.user + cpu.system - c0.user - c0.system,
                            'sim_s': (listener.check.last_ns - s0) * 1e-9,
                            'file_bytes': record.stat().st_size if record.exists() else 0})
            if not args.quiet:
                s = samples[-1]
                print(f'{now / 60:6.1f} min  RSS {s["rss"] / MB:7.1f} MB  sim {s["sim_s"]:8.1f} s'
                      f'  file {s["file_bytes"] / MB:8.1f} MB  gaps {listener.check.gaps}',
                      flush=True)
            if now >= t_end:
                break
            listener.spin(min(args.sample_every, t_end - now + 0.01))
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(120)
        except subprocess.TimeoutExpired:
            proc.kill()
        listener.spin(0.5)
        listener.node.destroy_node()
        rclpy.try_shutdown()
        log.close()
    wall = samples[-1]['t_s']
    t_s = [s['t_s'] for s in samples]
    rss = [int(s['rss']) for s in samples]
    result = {
        'mode': 'node', 'cpu': cpu_model(),
        'date': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()),
        'minutes': wall / 60.0, 'node_exit_code': proc.returncode,
        'rss_first_mb': rss[0] / MB, 'rss_last_mb': rss[-1] / MB,
        'rss_max_mb': max(rss) / MB,
        'rss_slope_mb_per_hour': slope_mb_per_hour(t_s, rss, args.warmup * 60.0),
        'real_time_factor': samples[-1]['sim_s'] / wall,
        'node_cpu_share': samples[-1]['cpu_s'] / wall,
        'live_counts': listener.counts, 'live_blocks': listener.check.blocks,
        'live_gaps': listener.check.gaps, 'live_missing_samples': listener.check.missing,
        'rss_over_time': [(round(t / 60.0, 2), round(r / MB, 1)) for t, r in zip(t_s, rss)],
    }
    result['recording'] = not args.no_record
    if not args.no_record:
        result['file'] = check_file(str(record), args.sample_rate, listener.heard_blocks)
        if not args.keep:
            record.unlink()
    return result


# -- recorder mode ---------------------------------------------------------------------------

class CountingSink:
    """A write-only binary stream that keeps nothing (the recorder's memory is measured)."""

    def __init__(self) -> None:
        self.n = 0

    def write(self, data: Any) -> int:
        self.n += len(data)
        return len(data)

    def flush(self) -> None:
        pass


def node_like_traffic(sample_rate: float, chunk_s: float) -> List[tuple]:
    """One chunk of the node's topics at default settings: (topic, type, qos, datas, dt)."""
    from gear_dyn_ros.recording import schemas
    n = int(round(sample_rate * chunk_s))
    header = 8 + 4 + len(contract.FRAME_GEAR_PAIR) + 1
    names = sum(4 + len(j) + 1 for j in contract.JOINT_NAMES)
    block = 4 + header + 8 + names + 4 + n * (4 * (8 + 7 * 8) + 8)
    live = int(round(400.0 * chunk_s))
    # Realistic content, so compression output and allocation sizes are the node's: smooth
    # float64 signals with noise (zeros would compress to nothing).
    rng = np.random.default_rng(9)
    t = np.arange(block // 8)
    blocks = [(1e-5 * np.sin(0.01 * t + k) + 1e-9 * rng.standard_normal(t.size)).tobytes()
              + bytes(block % 8) for k in range(8)]
    out = [('samples', blocks)]
    for key, size in (('mesh_state', 120), ('mesh_force', 100), ('pinion_accel', 330),
                      ('gear_accel', 330)):
        out.append((key, [bytes(size)] * live))
    out.append(('poincare', [bytes(60)] * max(1, int(round(chunk_s * 2000)))))
    out.append(('clock', [bytes(12)]))
    return [(contract.resolve(contract.TOPICS[k][0]), contract.TOPICS[k][1],
             schemas.qos_from_tuple(contract.TOPICS[k][2]), datas) for k, datas in out]


def soak_recorder(args: argparse.Namespace) -> Dict[str, Any]:
    chunk_s = 0.01
    traffic = node_like_traffic(args.sample_rate, chunk_s)
    sink = CountingSink()
    rec = McapRecorder(sink, compression='zstd', fsync=False)     # defaults otherwise
    proc = psutil.Process()
    steps = int(args.recorder_hours * 3600.0 / chunk_s) // 8     # 8 blocks per step
    every = max(1, steps // 60)
    points: List[tuple] = []
    tracemalloc.start()
    w0 = time.monotonic()
    for k in range(steps):
        for j in range(8):
            t_ns = int((8 * k + j) * chunk_s * 1e9)
            for topic, type_name, qos, datas in traffic:
                batch = datas[j:j + 1] if topic == SAMPLES_TOPIC else datas
                rec.write_many(topic, type_name, qos, batch, [t_ns] * len(batch))
        if k % every == 0:
            points.append((8 * k * chunk_s, proc.memory_info().rss,
                           tracemalloc.get_traced_memory()[0]))
    rec.close()
    tracemalloc.stop()
    t_s = [p[0] for p in points]
    return {
        'mode': 'recorder', 'cpu': cpu_model(),
        'date': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()),
        'simulated_hours': args.recorder_hours, 'wall_s': time.monotonic() - w0,
        'messages': rec.message_count, 'bytes_written': sink.n,
        'chunks': rec.chunk_count,
        'rss_first_mb': points[0][1] / MB, 'rss_last_mb': points[-1][1] / MB,
        'rss_slope_mb_per_hour': slope_mb_per_hour(t_s, [p[1] for p in points], 60.0),
        'heap_growth_mb': (points[-1][2] - points[0][2]) / MB,
        'heap_slope_mb_per_hour': slope_mb_per_hour(t_s, [p[2] for p in points], 60.0),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--minutes', type=float, default=60.0, help='soak length (default 60)')
    ap.add_argument('--warmup', type=float, default=2.0,
                    help='minutes left out of the RSS slope (default 2)')
    ap.add_argument('--sample-every', type=float, default=10.0, help='s between RSS samples')
    ap.add_argument('--sample-rate', type=float, default=51200.0,
                    help="the node's sample_rate (default: its default, 51200 Hz)")
    ap.add_argument('--out', default=None, help='folder for the recording and the node log')
    ap.add_argument('--keep', action='store_true', help='keep the recording')
    ap.add_argument('--no-record', action='store_true',
                    help='control run: the same node and subscribers, recording off')
    ap.add_argument('--json', default=None, help='write the result here as JSON')
    ap.add_argument('--quiet', action='store_true')
    ap.add_argument('--recorder-hours', type=float, default=0.0,
                    help='recorder mode: simulated hours of node traffic into McapRecorder')
    args = ap.parse_args()
    # DDS stays on this machine (the node inherits these).
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_STATIC_PEERS', '127.0.0.1')
    if not args.recorder_hours:
        claim_domain()
    result = soak_recorder(args) if args.recorder_hours else soak_node(args)
    text = json.dumps(result, indent=1)
    if args.json:
        Path(args.json).write_text(text)
    summary = {k: v for k, v in result.items() if k != 'rss_over_time'}
    print(json.dumps(summary, indent=1))


if __name__ == '__main__':
    main()
