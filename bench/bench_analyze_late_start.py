"""``analyze`` wall time on the same recording started at sim t = 0, 100, 1,000 and 10,000 s.

    eval "$(./run env)"; python bench/bench_analyze_late_start.py [--sim-seconds 6]

The sim node in this process (default parameters, real_time_factor 0) records
``--sim-seconds`` at ``--sample-rate`` Hz with record_topics ``lossless`` through its own
recorder; test/cli/shift_time.py makes copies with the whole time base moved later; the
installed ``analyze`` runs on each (``--lyapunov-periods 100 --no-nvh``), and the table gives
its wall time, the motion class and which spectrum transform it took (``spectrum.TRANSFORMS``
counted in a second, in-process run of the same analysis).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Tuple

from machine import cpu_model
from ros_env import claim_domain

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test' / 'cli'))
OFFSETS = (0.0, 100.0, 1000.0, 10000.0)


def record(path: str, sim_seconds: float, sample_rate: float) -> float:
    """Record ``sim_seconds`` with the node; returns the wall seconds it took."""
    import rclpy
    from rclpy.parameter import Parameter
    from gear_dyn_ros.ros.node.sim_node import SimNode, with_default_params_file
    rclpy.init(args=with_default_params_file(['bench_analyze_late_start']))
    t0 = time.monotonic()
    try:
        node = SimNode(parameter_overrides=[
            Parameter('real_time_factor', value=0.0),
            Parameter('sample_rate', value=sample_rate),
            Parameter('stop_time', value=sim_seconds),
            Parameter('status_period', value=0.0),
            Parameter('record_topics', value='lossless'),
            Parameter('record_path', value=path)])
        while node.simulator.t < sim_seconds - 1e-9:
            rclpy.spin_once(node, timeout_sec=0.01)
        node.recording.close()
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return time.monotonic() - t0


def analyze(path: str, out: str) -> Tuple[float, str, Dict[str, int]]:
    """(wall s of the installed analyze, motion class, transforms of an in-process run)."""
    exe = ROOT / 'install' / 'gear_dyn_ros' / 'lib' / 'gear_dyn_ros' / 'analyze'
    args = [path, '--lyapunov-periods', '100', '--no-nvh', '--out', out]
    t0 = time.monotonic()
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True)
    wall = time.monotonic() - t0
    if proc.returncode:
        raise SystemExit(proc.stderr)
    doc = json.loads(Path(out, Path(path).stem + '_analysis.json').read_text())
    from gear_dyn_ros.analysis.run.analyze import analyze_recording
    from gear_dyn_ros.dynamics import spectrum
    before = dict(spectrum.TRANSFORMS)
    analyze_recording(path, transient_periods=300, lyapunov_periods=0)
    used = {k: v - before.get(k, 0) for k, v in spectrum.TRANSFORMS.items()
            if v != before.get(k, 0)}
    return wall, doc['segments'][0]['classification']['motion'], used


def main(argv: List[str] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--sim-seconds', type=float, default=6.0)
    ap.add_argument('--sample-rate', type=float, default=51200.0)
    args = ap.parse_args(argv)
    claim_domain()
    from shift_time import shifted_copy
    print(f'# {cpu_model()}, {os.cpu_count()} CPUs; load {os.getloadavg()[0]:.1f}')
    with tempfile.TemporaryDirectory() as tmp:
        base = os.path.join(tmp, 'run.mcap')
        wall = record(base, args.sim_seconds, args.sample_rate)
        print(f'recorded {args.sim_seconds:g} s at {args.sample_rate:g} Hz in {wall:.1f} s '
              f'({os.path.getsize(base) / 1e6:.1f} MB)')
        print('| start [s] | analyze wall [s] | class | spectrum transforms |')
        print('|---|---|---|---|')
        for offset in OFFSETS:
            path = os.path.join(tmp, f'run_{int(offset)}.mcap')
            shifted_copy(base, path, offset)
            wall, motion, used = analyze(path, os.path.join(tmp, f'a{int(offset)}'))
            print(f'| {offset:g} | {wall:.1f} | {motion} | '
                  + ', '.join(f'{k} {v}' for k, v in sorted(used.items())) + ' |', flush=True)


if __name__ == '__main__':
    main()
