#!/usr/bin/env python3
"""Benchmark of the bearing defects and unbalance: healthy kernel against a baseline tree.

Run: ``./run shell`` then ``python bench/bench_bearings.py --baseline-src DIR`` with DIR a
source tree without the bearing model (``git archive <commit> gear_dyn_ros | tar -x -C DIR``).
Every number is measured in this run: RK4 steps per CPU second of ``Simulator.advance`` in
subprocesses (each tree with its own numba cache), this tree and the baseline alternating
round by round, for the node's load (omega_h = 1, 51.2 kHz samples, events) and the sweeps'
(omega_h = 1.6, no samples, no events).  The ratio "now / before" of each round is printed
and its median; then the cost of each bearing case in this tree against its healthy run.
"""

import argparse
import os
import statistics
import sys
from typing import Dict, List, Optional

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_faults import steps_per_second_in  # noqa: E402
from machine import cpu_model  # noqa: E402

CASES = {
    'healthy': {},
    'bearing sizes set, severities 0': dict(pinion_bearing_outer_size=1e-3, bearing_slip=0.02),
    'outer race (pinion)': dict(pinion_bearing_outer_severity=100.0),
    'every bearing defect': {f'{s}_bearing_{p}_severity': 50.0 for s in ('pinion', 'gear')
                             for p in ('outer', 'inner', 'element', 'cage')},
    'unbalance (both)': dict(pinion_unbalance=1e-5, gear_unbalance=1e-5),
}


def main(argv: Optional[list] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baseline-src', required=True)
    parser.add_argument('--rounds', type=int, default=5)
    parser.add_argument('--seconds', type=float, default=0.5, help='simulated per case')
    args = parser.parse_args(argv)
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    print(f'CPU: {cpu_model()}; {args.rounds} rounds of {args.seconds} s simulated per case')
    loads = {'node load, omega_h = 1': ({}, False), 'bare kernel, omega_h = 1.6':
             ({'omega_h': 1.6}, True)}
    now: Dict[str, List[float]] = {k: [] for k in loads}
    before: Dict[str, List[float]] = {k: [] for k in loads}
    rates: Dict[str, List[float]] = {k: [] for k in CASES}
    for _ in range(args.rounds):
        for label, (kw, bare) in loads.items():
            before[label].append(steps_per_second_in(args.baseline_src, kw, args.seconds, bare))
            now[label].append(steps_per_second_in(here, kw, args.seconds, bare))
        for name, kw in CASES.items():
            rates[name].append(steps_per_second_in(here, kw, args.seconds))
    for label in loads:
        ratios = [n / b for n, b in zip(now[label], before[label])]
        print(f'healthy, {label}: this tree {statistics.median(now[label]):.4g} steps/s, '
              f'baseline {statistics.median(before[label]):.4g} steps/s, ratio now/before '
              f'{statistics.median(ratios):.3f} (rounds: {", ".join(f"{r:.3f}" for r in ratios)})')
    print(f'{"case (node load)":<34} {"steps/s (median)":>17} {"ratio to healthy":>17}')
    for name in CASES:
        ratios = [r / h for r, h in zip(rates[name], rates['healthy'])]
        print(f'{name:<34} {statistics.median(rates[name]):17.4g} '
              f'{statistics.median(ratios):17.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
