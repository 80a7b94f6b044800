"""What the time-sized histories cost: node RSS while a reliable reader's process is frozen.

    eval "$(./run env)"; python bench/bench_history_memory.py [--seconds 30]

The installed node at the default parameters (chunk_duration 10 ms, real time) with a reliable
subscriber process on every topic; the subscriber is SIGSTOPped (its DDS threads too: nothing
is acknowledged), and the node's RSS is sampled once per wall second.  Each KEEP_LAST history
then fills to its depth and stays there.  Cases: the depths of contract.py (2 s at the
highest allowed rates: 2 000 per-chunk clouds = 20 s at the default chunk) against the
depths before (200, by qos_overrides).  The ratio is to the no-subscriber baseline of the
same run.  Prints the CPU model.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import textwrap
import time

import psutil

from gear_dyn_ros import contract
from machine import cpu_model

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / 'install' / 'gear_dyn_ros' / 'lib' / 'gear_dyn_ros' / 'sim'
CHUNK_TOPICS = ('samples', 'poincare', 'events', 'daq')

SUBSCRIBER = textwrap.dedent('''
    import rclpy, sys, time
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from gear_dyn_ros import contract
    from gear_dyn_ros.ros.typed_reading import message_class
    rclpy.init()
    node = rclpy.create_node('frozen_reader')
    for topic, type_name, _ in contract.TOPICS.values():
        node.create_subscription(message_class(type_name), contract.resolve(topic),
                                 lambda m: None, QoSProfile(
                                     depth=10, reliability=ReliabilityPolicy.RELIABLE),
                                 raw=True)
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print('ready', flush=True)
    rclpy.spin(node)
''')


def run_case(label: str, extra, seconds: float, frozen: bool, folder: str) -> dict:
    log = open(os.path.join(folder, label.replace(' ', '_') + '.log'), 'wb')
    node = subprocess.Popen([str(SIM), '--ros-args', '-p', 'status_period:=0.0', *extra],
                            stdout=log, stderr=subprocess.STDOUT)
    sub = None
    try:
        proc = psutil.Process(node.pid)
        time.sleep(8.0)                             # start-up, kernels loaded
        if frozen:
            sub = subprocess.Popen([sys.executable, '-c', SUBSCRIBER], stdout=subprocess.PIPE,
                                   text=True)
            assert sub.stdout.readline().strip() == 'ready'
            os.kill(sub.pid, signal.SIGSTOP)
        rss0 = proc.memory_info().rss
        peak = rss0
        for _ in range(int(seconds)):
            time.sleep(1.0)
            peak = max(peak, proc.memory_info().rss)
        return {'label': label, 'rss0': rss0, 'peak': peak, 'growth': peak - rss0}
    finally:
        if sub is not None:
            os.kill(sub.pid, signal.SIGCONT)
            sub.terminate()
            sub.wait()
        node.send_signal(signal.SIGINT)
        node.wait(30)
        log.close()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=30.0)
    args = ap.parse_args(argv)
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs, load average '
          f'{os.getloadavg()[0]:.1f}, {time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}')
    old = []
    for key in CHUNK_TOPICS:
        old += ['-p', f'qos_overrides.{contract.absolute(key)}.publisher.depth:=200']
    with tempfile.TemporaryDirectory() as folder:
        rows = [run_case('no subscriber', [], args.seconds, False, folder),
                run_case('frozen reader, depths of contract.py', [], args.seconds, True,
                         folder),
                run_case('frozen reader, per-chunk depth 200 (before)', old, args.seconds,
                         True, folder)]
    base = rows[0]['growth']
    print(f'| case | RSS at freeze [MB] | peak over {args.seconds:g} s [MB] | growth [MB] | '
          'growth - baseline growth [MB] |')
    print('|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['label']} | {r['rss0'] / 1e6:.0f} | {r['peak'] / 1e6:.0f} | "
              f"{r['growth'] / 1e6:.1f} | {(r['growth'] - base) / 1e6:.1f} |")


if __name__ == '__main__':
    main()
