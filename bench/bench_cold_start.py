#!/usr/bin/env python3
"""The node's first start on a machine: how long numba takes to compile the kernel.

Run: ``./run shell`` then ``python bench/bench_cold_start.py``.  A first start (a new machine,
a changed kernel source) compiles every jitted function the node's warm-up reaches; later
starts load them from the cache.  Both are measured in this run, each in a child process of
its own: ``Simulator().advance(0.002)`` (what the node's warm-up does before it publishes)
with ``NUMBA_CACHE_DIR`` pointed at a new, empty folder (cold), then the same again on the
cache the cold run filled (warm).  Printed: wall and CPU seconds of each, the cold/warm ratio,
and the functions that took longest to compile (numba's compile events, inclusive of the
functions compiled inside them).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from typing import Dict, List

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from machine import cpu_model  # noqa: E402

CHILD = r'''
import collections, json, resource, sys, time
from numba.core import event
listener = event.RecordingListener()
t0, c0 = time.perf_counter(), time.process_time()
with event.install_listener('numba:compile', listener):
    from gear_dyn_ros.model import Simulator
    Simulator().advance(0.002)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
open_at, took = {}, collections.Counter()
for ts, ev in listener.buffer:
    d = ev.data['dispatcher']
    key = (id(d), str(ev.data['args']))
    if ev.is_start:
        open_at[key] = ts
    elif key in open_at:
        took[f'{d.py_func.__module__}.{d.py_func.__qualname__}'] += ts - open_at.pop(key)
json.dump({'wall': wall, 'cpu': cpu, 'top': took.most_common(int(sys.argv[1]))}, sys.stdout)
'''


def run_child(cache_dir: str, top: int) -> Dict:
    """One child process's figures (its environment the same but for NUMBA_CACHE_DIR)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, '-c', CHILD, str(top)], env=env, check=True,
                         stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out)


def main(argv: List[str] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--top', type=int, default=8, help='functions to list (default 8)')
    args = ap.parse_args(argv)
    print(f'CPU: {cpu_model()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}')
    with tempfile.TemporaryDirectory(prefix='gear_dyn_cold_') as cache:
        cold = run_child(cache, args.top)
        warm = run_child(cache, args.top)
    for name, r in (('cold (empty cache)', cold), ('warm (same cache)', warm)):
        print(f'{name:20s} wall {r["wall"]:8.1f} s   CPU {r["cpu"]:8.1f} s')
    print(f'cold / warm wall: {cold["wall"] / warm["wall"]:.0f}x')
    print('longest compilations (cold run, inclusive):')
    for fn, s in cold['top']:
        print(f'  {s:8.1f} s  {fn}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
