"""The stream as a consumer gets it: node CPU per simulated second and message loss (issue 12).

    eval "$(./run env)"; python bench/bench_stream.py [--seconds 60] [--quick]

Runs the installed ``sim`` node (a real process, real DDS on loopback) at the default
(impacting) operating point, 51.2 kHz, real time, and measures, per case, the node's CPU
seconds per simulated second (psutil, between 1 s of simulation time and the hold at
stop_time) and the messages a plain Python rclpy subscriber with default QoS (reliable, keep
last 10) received on every topic, against the node's own totals in /diagnostics
(``messages_<key>``).  Cases:

* ``baseline``: no subscriber at all (the node's own work: simulate, filter, encode);
* ``subscriber``: one subscriber on every topic (the issue's target: < 0.5 core, 100 %);
* ``omega_h 2.3``: the top of the paper's range (17 kHz mesh), subscriber on every topic;
* ``20 stuck readers``: 20 extra reliable readers on every topic that never spin, plus the
  well-behaved subscriber (issue 9, node robustness item 6).

Ratios are against ``baseline`` of the same run.  The machine is shared: the load average is
printed next to the numbers.  Never asserted anywhere.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from typing import Dict, List, Optional

import psutil

from machine import cpu_model
from ros_env import ros_on_loopback

ros_on_loopback()       # DDS on loopback and a domain no test session holds, before rclpy

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from gear_dyn_ros import contract  # noqa: E402
from gear_dyn_ros.ros.node.sim_node import message_class  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

STUCK_SCRIPT = r'''
import os, sys, time, rclpy
from gear_dyn_ros import contract
from gear_dyn_ros.ros.node.sim_node import message_class
from rclpy.qos import QoSProfile, ReliabilityPolicy
rclpy.init()
nodes = []
for i in range(int(sys.argv[1])):
    n = rclpy.create_node(f'stuck_reader_{i}')
    for key, (topic, type_name, _) in contract.TOPICS.items():
        n.create_subscription(message_class(type_name), contract.resolve(topic),
                              lambda m: None, QoSProfile(depth=10,
                              reliability=ReliabilityPolicy.RELIABLE), raw=True)
    nodes.append(n)
print('ready', flush=True)
time.sleep(float(sys.argv[2]))            # never spins
'''


class Counter:
    """A plain rclpy subscriber with default QoS (depth 10, reliable) on every topic."""

    def __init__(self) -> None:
        self.node = rclpy.create_node('bench_stream_subscriber')
        self.counts: Dict[str, int] = {k: 0 for k in contract.TOPICS}
        self.last_diag: Optional[bytes] = None
        for key, (topic, type_name, _) in contract.TOPICS.items():
            self.node.create_subscription(message_class(type_name), contract.resolve(topic),
                                          self._cb(key), 10, raw=True)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _cb(self, key: str):
        def cb(data: bytes) -> None:
            self.counts[key] += 1
            if key == 'diagnostics':
                self.last_diag = data
        return cb

    def _spin(self) -> None:
        while not self._stop:
            self.ex.spin_once(timeout_sec=0.05)

    def totals(self) -> Dict[str, int]:
        """The node's messages_<key> counters from the last /diagnostics received."""
        if self.last_diag is None:
            return {}
        msg = deserialize_message(self.last_diag, DiagnosticArray)
        out = {}
        for st in msg.status:
            for kv in st.values:
                if kv.key.startswith('messages_'):
                    out[kv.key[len('messages_'):]] = int(kv.value)
                if kv.key == 'sim_time_s':
                    out['_sim_time'] = float(kv.value)
        return out

    def start_when_matched(self, timeout: float = 120.0) -> None:
        """Unpause the node once every topic is matched (nothing is sent before that)."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        topics = [contract.resolve(t) for t, _, _ in contract.TOPICS.values()]
        end = time.monotonic() + timeout
        while time.monotonic() < end and not all(
                self.node.count_publishers(t) for t in topics):
            time.sleep(0.1)
        time.sleep(1.0)
        client = self.node.create_client(SetParameters, contract.NODE + '/set_parameters')
        assert client.wait_for_service(timeout_sec=60.0)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter('paused', value=False).to_parameter_msg()]))
        while not future.done() and time.monotonic() < end:
            time.sleep(0.05)

    def close(self) -> None:
        self._stop = True
        self.thread.join()
        self.ex.shutdown()
        self.node.destroy_node()


def run_case(name: str, seconds: float, extra: List[str], subscriber: bool,
             stuck: int = 0) -> dict:
    stop = seconds + 1.0
    cmd = [sys.executable, '-m', 'gear_dyn_ros.cli.sim', '--ros-args',
           '-p', f'stop_time:={stop}', '-p', 'status_period:=0.0', '-p', 'paused:=true',
           *extra,
           '--log-level', 'warn']
    stuck_proc = None
    if stuck:
        stuck_proc = subprocess.Popen([sys.executable, '-c', STUCK_SCRIPT, str(stuck),
                                       str(stop + 60)], stdout=subprocess.PIPE, text=True)
        stuck_proc.stdout.readline()
    counter = Counter() if subscriber else None
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ps = psutil.Process(proc.pid)
    watcher = Counter() if counter is None else counter       # to read /diagnostics
    try:
        watcher.start_when_matched()
        # wait until 1 s of simulation time, then measure CPU until the node holds
        cpu0 = wall0 = sim0 = None
        deadline = time.monotonic() + stop * 4 + 120
        while time.monotonic() < deadline:
            time.sleep(0.2)
            tot = watcher.totals()
            sim = tot.get('_sim_time', 0.0)
            if cpu0 is None and sim >= 1.0:
                c = ps.cpu_times()
                cpu0, wall0, sim0 = c.user + c.system, time.monotonic(), sim
            if sim >= stop - 1e-6:
                break
        c = ps.cpu_times()
        cpu1, wall1 = c.user + c.system, time.monotonic()
        time.sleep(2.5)                          # holding: deliveries drain, diag refreshes
        tot = watcher.totals()
        sim1 = tot.get('_sim_time', stop)
        out = {'case': name, 'cpu_per_sim_s': (cpu1 - cpu0) / max(sim1 - sim0, 1e-9),
               'rtf': (sim1 - sim0) / max(wall1 - wall0, 1e-9), 'sim_s': sim1}
        if counter is not None:
            got, sent = dict(counter.counts), tot
            keys = [k for k in contract.TOPICS if k not in ('diagnostics',)]
            out['received'] = sum(got[k] for k in keys)
            out['sent'] = sum(sent.get(k, 0) for k in keys)
            out['lost_by_topic'] = {k: sent.get(k, 0) - got[k] for k in keys
                                    if sent.get(k, 0) != got[k]}
        return out
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
        if counter is not None:
            counter.close()
        elif watcher is not None:
            watcher.close()
        if stuck_proc is not None:
            stuck_proc.kill()           # never spins: SIGTERM is not acted on
            stuck_proc.wait(timeout=30)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=60.0,
                    help='simulated seconds of the subscriber case (the others: a third)')
    ap.add_argument('--cases', type=int, nargs='*', default=None,
                    help='indices of the cases to run after the baseline (default: all)')
    args = ap.parse_args(argv)
    rclpy.init()
    short = max(5.0, args.seconds / 3)
    print(f'CPU: {cpu_model()}, {psutil.cpu_count()} logical; load average before: '
          f'{os.getloadavg()}; {time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}')
    cases = [
        ('baseline (no subscriber)', short, [], False, 0),
        ('subscriber on every topic', args.seconds, [], True, 0),
        ('omega_h 2.3, subscriber on every topic', short, ['-p', 'omega_h:=2.3'], True, 0),
        ('20 stuck readers + subscriber', short, [], True, 20),
    ]
    if args.cases is not None:
        cases = [cases[0]] + [cases[i] for i in args.cases]
    results = []
    for name, seconds, extra, sub, stuck in cases:
        r = run_case(name, seconds, extra, sub, stuck)
        r['load'] = os.getloadavg()[0]
        results.append(r)
        base = results[0]['cpu_per_sim_s']
        line = (f'{name:40s} sim {r["sim_s"]:6.1f} s  RTF {r["rtf"]:.3f}  node CPU '
                f'{r["cpu_per_sim_s"]:.3f} s/sim s ({r["cpu_per_sim_s"] / base:.2f}x baseline)'
                f'  load {r["load"]:.1f}')
        if 'received' in r:
            pct = 100.0 * r['received'] / max(r['sent'], 1)
            line += f'  received {r["received"]}/{r["sent"]} ({pct:.3f} %)'
            if r['lost_by_topic']:
                line += f' short: {r["lost_by_topic"]}'
        print(line, flush=True)
    rclpy.shutdown()


if __name__ == '__main__':
    main()
