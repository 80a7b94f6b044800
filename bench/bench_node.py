"""Benchmark of the ``sim`` node (issue 3, Performance).

Run from the repository root with the package environment::

    eval "$(./run env)" && python bench/bench_node.py [--quick]

What it measures, all in this one run so the ratios compare like with like:

1. baseline: ``Simulator.advance`` alone (CPU seconds per simulated second), in process, at
   51.2 kHz, and at the node's fine grid (daq_oversampling x daq_rate, 204.8 kHz by default,
   from which the node takes ``~/samples`` and feeds the DAQ chain);
2. block encoding (CPU time per message, best of 5 rounds): an rclpy
   ``sensor_msgs/PointCloud2`` (fields, data array) + ``serialize_message`` vs the node's
   numpy cloud encoder (ros/cloud.py), for one 10 ms
   ``~/samples`` block at 51.2 kHz; both are decoded back (recording/cloud_decode.py) and
   checked to be the same cloud;
3. the installed node as a process, with a listener process subscribed to every topic of
   ``contract.TOPICS`` (its DDS readers receive everything; its Python wakes every 0.5 s and
   takes what is queued, KEEP_LAST 10), and this process on ``~/samples`` (the end of each
   block, decoded with recording/cloud_decode.py) and ``/diagnostics``:
   - real_time_factor 0: simulated seconds per wall second and node CPU per simulated
     second;
   - real_time_factor 1: node CPU share and achieved factor for a ladder of sample rates
     and live rates (changed live through SetParameters), the largest sustained one
     (achieved >= 0.98 of real time, no lag reset) is reported.
Node CPU comes from /proc/<pid>/stat (user + system, all threads, DDS included).  The CPU model,
the load average (start and end) and the ROS_DOMAIN_ID (bench/ros_env.py) are printed.
"""

from __future__ import annotations

import argparse
import array
import json
import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import time
from typing import Dict, List

from machine import cpu_model
from ros_env import ros_on_loopback

ROOT = Path(__file__).resolve().parents[1]
SIM_EXE = ROOT / 'install' / 'gear_dyn_ros' / 'lib' / 'gear_dyn_ros' / 'sim'
TICK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    fields = open(f'/proc/{pid}/stat').read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def listen() -> None:
    """Listener process: a subscriber on every topic, KEEP_LAST 10, Python mostly asleep.

    Runs until a line or EOF on stdin (so it outlives any node start-up, and dies with its
    parent); then prints the messages its Python took per topic as JSON.
    """
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from gear_dyn_ros import contract
    from gear_dyn_ros.ros.typed_reading import message_class
    rclpy.init()
    node = rclpy.create_node('gear_dyn_bench_listener')
    counts = {k: 0 for k in contract.TOPICS}
    for key, (topic, type_name, spec) in contract.TOPICS.items():
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=(ReliabilityPolicy.RELIABLE if spec[0] == 'reliable'
                                      else ReliabilityPolicy.BEST_EFFORT))

        def cb(_data, key=key):
            counts[key] += 1
        node.create_subscription(message_class(type_name), contract.resolve(topic), cb, qos,
                                 raw=True)
    print('ready', flush=True)
    while not select.select([sys.stdin], [], [], 0.5)[0]:
        for _ in range(10 * len(counts)):           # at most every queue's depth
            rclpy.spin_once(node, timeout_sec=0.0)
    print(json.dumps(counts), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def bench_baseline(seconds: float, sample_rate: float) -> float:
    from gear_dyn_ros.model import GearParams, Simulator
    sim = Simulator(GearParams(), sample_rate=sample_rate)
    sim.advance(0.01)
    c0 = time.process_time()
    for _ in range(int(seconds / 0.01)):
        sim.advance(0.01)
    return (time.process_time() - c0) / seconds


class _NullSink:
    """A sink (ros/sinks.py: Sink) that takes every message and keeps none."""

    def write_many(self, topic, type_name, qos, datas, stamps_ns) -> None:
        pass

    def close(self) -> None:
        pass


def bench_inprocess(seconds: float) -> Dict[str, float]:
    """SimNode's chunk work (advance + encode + publish) with no subscriber, and with a sink."""
    import rclpy
    from gear_dyn_ros.cli.sim import with_default_params_file
    from gear_dyn_ros.ros.node.sim_node import SimNode
    rclpy.init(args=with_default_params_file(['bench', '--ros-args', '-p', 'paused:=true',
                                              '--log-level', 'warn']))
    node = SimNode()
    out = {'fine_rate': node.settings.fine_rate}      # what the baseline compares
    for name in ('no_subscriber', 'one_sink'):
        if name == 'one_sink':
            node.add_sink(_NullSink())
        c0 = time.process_time()
        for _ in range(int(seconds / 0.01)):
            node.pacing.advance(0.01)     # the node's chunk step, without pacing
        out[name] = (time.process_time() - c0) / seconds
    node.destroy_node()
    rclpy.shutdown()
    return out


def bench_encoding(reps: int) -> Dict[str, float]:
    import numpy as np
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import PointCloud2, PointField
    from gear_dyn_ros import contract
    from gear_dyn_ros.model import GearParams, Simulator
    from gear_dyn_ros.ros.encoders import cloud, messages
    s = Simulator(GearParams(), sample_rate=51200.0).advance(0.01).samples
    stamp = int(messages.to_ns(s.t[:1])[0])
    cols = cloud.block_columns(s)
    layout = cloud.BLOCK_LAYOUT
    enc = cloud.CloudEncoder(contract.FRAME_GEAR_PAIR, layout)

    def ours():
        return enc.encode(stamp, cols)

    def rclpy_way():
        pts = np.zeros(len(s), dtype=layout.dtype)
        for name in layout.names:
            pts[name] = cols[name]
        msg = PointCloud2()
        msg.header.frame_id = contract.FRAME_GEAR_PAIR
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10**9)
        msg.height, msg.width = 1, len(pts)
        msg.fields = [PointField(name=n, offset=o, datatype=cloud.POINT_FIELD_TYPES[k], count=1)
                      for n, k, o in zip(layout.names, layout.kinds, layout.offsets)]
        msg.is_bigendian = False
        msg.point_step = layout.point_step
        msg.row_step = layout.point_step * len(pts)
        msg.data = array.array('B', pts.tobytes())
        msg.is_dense = True
        return serialize_message(msg)

    out = {}
    for name, fn in (('cdr', ours), ('rclpy', rclpy_way)):
        fn()
        rounds = []
        for _ in range(5):              # CPU time, best of 5: the machine is shared
            c0 = time.process_time()
            for _ in range(reps):
                fn()
            rounds.append((time.process_time() - c0) / reps)
        out[name] = min(rounds)
    out['points'] = len(s)
    out['identical'] = same_cloud(ours(), rclpy_way())
    return out


def same_cloud(a: bytes, b: bytes) -> bool:
    """The same PointCloud2 (header, fields, every point), read back by the package's
    decoder; raw bytes differ in CDR padding, which rclpy leaves uninitialised."""
    from gear_dyn_ros.recording import cloud_decode
    x, y = cloud_decode.decode(a), cloud_decode.decode(b)
    keys = ('stamp_ns', 'frame_id', 'height', 'width', 'fields', 'is_bigendian', 'point_step',
            'row_step', 'is_dense')
    return (all(getattr(x, k) == getattr(y, k) for k in keys)
            and x.points.tobytes() == y.points.tobytes())


class NodeUnderTest:
    def __init__(self, args: List[str]) -> None:
        self.proc = subprocess.Popen([str(SIM_EXE), '--ros-args'] + args,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        import rclpy
        from rcl_interfaces.srv import SetParameters
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import PointCloud2
        from gear_dyn_ros import contract
        self.samples_topic = contract.absolute('samples')
        self.node = rclpy.create_node('gear_dyn_bench')
        self.client = self.node.create_client(SetParameters,
                                              contract.NODE + '/set_parameters')
        self.last_stamp = 0.0
        self.diags: List = []
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(PointCloud2, self.samples_topic, self._block, qos,
                                      raw=True)
        self.node.create_subscription(DiagnosticArray, contract.TOPICS['diagnostics'][0],
                                      lambda m: self.diags.append((time.monotonic(), m)), qos)
        assert self.client.wait_for_service(timeout_sec=180.0), 'node did not start'

    def _block(self, data: bytes) -> None:
        from gear_dyn_ros.recording import cloud_decode
        t = cloud_decode.decode(data).points['t']     # the block's sample times [s]
        if len(t):
            self.last_stamp = float(t[-1])

    def wait_subscribers(self, n: int, timeout: float = 120.0) -> None:
        """Until ``n`` readers (this one and the listener) are matched on ~/samples."""
        end = time.monotonic() + timeout
        while self.node.count_subscribers(self.samples_topic) < n:
            assert time.monotonic() < end, f'fewer than {n} subscribers on ~/samples'
            self.spin(0.2)

    def spin(self, seconds: float) -> None:
        import rclpy
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def set(self, **values) -> None:
        import rclpy
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                for k, v in values.items()])
        fut = self.client.call_async(req)
        rclpy.spin_until_future_complete(self.node, fut, timeout_sec=30.0)
        assert fut.done(), f'no answer to setting {values}'
        bad = [r.reason for r in fut.result().results if not r.successful]
        assert not bad, bad

    def timing(self, since: float) -> List[Dict[str, str]]:
        out = []
        for t, msg in self.diags:
            if t < since:
                continue
            for st in msg.status:
                if st.name.endswith(': timing'):
                    out.append({kv.key: kv.value for kv in st.values})
        return out

    def stop(self) -> None:
        self.node.destroy_node()
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def measure_rt(nut: NodeUnderTest, seconds: float, **values) -> Dict[str, float]:
    if values:
        nut.set(**values)
    nut.spin(1.5)                       # settle, and a diagnostics window with the new rate
    c0, w0, s0 = cpu_seconds(nut.proc.pid), time.monotonic(), nut.last_stamp
    nut.spin(seconds)
    c1, w1, s1 = cpu_seconds(nut.proc.pid), time.monotonic(), nut.last_stamp
    windows = nut.timing(w0 + 1.0)
    resets = sum(int(w.get('lag_resets_in_window', '0')) for w in windows)
    reported = [float(w['real_time_factor_achieved']) for w in windows]
    achieved = (s1 - s0) / (w1 - w0)
    return {'cpu_share': (c1 - c0) / (w1 - w0), 'achieved': achieved,
            'reported_min': min(reported) if reported else float('nan'),
            'lag_resets': resets,
            'sustained': achieved >= 0.98 and resets == 0}


def stop_listener(listener: subprocess.Popen) -> Dict[str, int]:
    """The listener's per-topic counts ({} if it had died)."""
    try:
        out, _ = listener.communicate('stop\n', timeout=30)
        return json.loads(out.strip().splitlines()[-1])
    except (subprocess.TimeoutExpired, ValueError, IndexError, BrokenPipeError, OSError):
        listener.kill()
        listener.wait()
        return {}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='shorter windows, fewer rates')
    ap.add_argument('--listen', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    domain = ros_on_loopback()
    if args.listen:
        listen()
        return
    import rclpy
    window = 3.0 if args.quick else 5.0
    # sample_rate tops out at 204.8 kHz (the default DAQ's fine grid), live_rate at 3.2 kHz
    rates = [51200.0, 204800.0] if args.quick else [51200.0, 102400.0, 204800.0]
    live_rates = [400.0, 3200.0] if args.quick else [400.0, 1600.0, 3200.0]
    load0 = os.getloadavg()
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical; load average {load0[0]:.2f} '
          f'{load0[1]:.2f} {load0[2]:.2f}; ROS_DOMAIN_ID {domain}; '
          f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}', flush=True)

    base = bench_baseline(2.0, 51200.0)
    inproc = bench_inprocess(2.0)
    fine = bench_baseline(2.0, inproc['fine_rate'])
    print(f'baseline Simulator.advance (default params, 51.2 kHz, events on): '
          f'{base:.3f} CPU s per simulated s; at the node\'s fine grid '
          f'({inproc["fine_rate"] / 1e3:g} kHz): {fine:.3f} = {fine / base:.2f} x')
    print(f'node chunk work in process, no DDS subscriber: {inproc["no_subscriber"]:.3f} CPU s '
          f'per simulated s = {inproc["no_subscriber"] / base:.2f} x baseline; with one '
          f'in-process sink (recorder path): {inproc["one_sink"]:.3f} = '
          f'{inproc["one_sink"] / base:.2f} x')
    enc = bench_encoding(100)
    print(f'PointCloud2 block of {enc["points"]} points: rclpy construct+serialize '
          f'{enc["rclpy"] * 1e3:.3f} ms, numpy cloud encoder {enc["cdr"] * 1e3:.3f} ms -> '
          f'{enc["rclpy"] / enc["cdr"]:.1f}x faster; same cloud: {enc["identical"]}', flush=True)

    rclpy.init()
    listener = subprocess.Popen([sys.executable, __file__, '--listen'], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True)
    assert listener.stdout.readline().strip() == 'ready', 'listener did not start'
    results = {}
    heard: Dict[str, int] = {}
    # -- real_time_factor 0 --------------------------------------------------------------
    sim_s = 2.0 if args.quick else 4.0
    nut = NodeUnderTest(['-p', 'real_time_factor:=0.0', '-p', 'paused:=true',
                         '-p', f'stop_time:={sim_s}', '-p', 'status_period:=0.0'])
    try:
        nut.wait_subscribers(2)
        nut.spin(1.0)
        c0, w0 = cpu_seconds(nut.proc.pid), time.monotonic()
        nut.set(paused=False)
        while nut.last_stamp < sim_s - 0.011:
            nut.spin(0.05)
            assert nut.proc.poll() is None, 'the node exited'
            assert time.monotonic() - w0 < 600, 'rtf 0 run did not finish'
        wall, cpu = time.monotonic() - w0, cpu_seconds(nut.proc.pid) - c0
        results['rtf0'] = {'sim_per_wall': sim_s / wall, 'cpu_per_sim_s': cpu / sim_s}
        print(f'real_time_factor 0: {sim_s / wall:.2f} simulated s per wall s, node '
              f'{cpu / sim_s:.3f} CPU s per simulated s = {cpu / sim_s / base:.2f} x baseline',
              flush=True)
        # -- real_time_factor 1: sample rates, then live rates -------------------------------
        nut.set(real_time_factor=1.0, stop_time=0.0)
        nut.spin(2.0)                   # out of the hold, pacing anchored
        print('\nreal_time_factor 1, default parameters (omega_h 1, single-sided impacts):')
        print(f'{"sample_rate Hz":>20} {"live_rate Hz":>13} {"node CPU":>9} {"achieved":>9} '
              f'{"lag resets":>10} {"sustained":>9}', flush=True)
        rows = []
        for rate in rates:
            r = measure_rt(nut, window, sample_rate=rate, live_rate=400.0)
            rows.append((rate, 400.0, r))
        for live in live_rates:
            if live == 400.0:
                continue
            r = measure_rt(nut, window, sample_rate=51200.0, live_rate=live)
            rows.append((51200.0, live, r))
        nut.set(sample_rate=51200.0, live_rate=400.0)
        nut.set(lambda_e=0.05)
        r = measure_rt(nut, window)
        rows.append(('51200 (lambda 0.05)', 400.0, r))
        for rate, live, r in rows:
            print(f'{rate!s:>20} {live:>13.0f} {r["cpu_share"]:>9.3f} {r["achieved"]:>9.3f} '
                  f'{r["lag_resets"]:>10d} {str(r["sustained"]):>9}')
        ok = [rate for rate, live, r in rows
              if isinstance(rate, float) and live == 400.0 and r['sustained']]
        ok_live = [live for rate, live, r in rows if rate == 51200.0 and r['sustained']]
        print(f'\nlargest sustained sample_rate at live 400 Hz: {max(ok) if ok else "none"} Hz; '
              f'largest sustained live_rate at 51.2 kHz: {max(ok_live) if ok_live else "none"}'
              ' Hz')
        r51 = rows[0][2]
        print(f'51.2 kHz at real time: node {r51["cpu_share"]:.3f} core = '
              f'{r51["cpu_share"] / base:.2f} x the baseline advance cost')
        results['rt'] = [(str(a), b, c) for a, b, c in rows]
    finally:
        nut.stop()
        heard = stop_listener(listener)
        rclpy.shutdown()
    silent = sorted(k for k, n in heard.items() if n == 0)
    print(f'listener took messages on {sum(1 for n in heard.values() if n)} of {len(heard)} '
          f'topics' + (f' (none on {silent})' if silent else ''))
    load1 = os.getloadavg()
    print(f'load average at the end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}')
    summary = {'cpu': cpu_model(), 'load_start': load0, 'load_end': load1,
               'baseline_cpu_per_sim_s': base, 'baseline_fine_grid_cpu_per_sim_s': fine,
               'in_process': inproc, 'encoding': enc, 'listener_taken': heard, **results}
    print('\nJSON ' + json.dumps(summary))


if __name__ == '__main__':
    main()
