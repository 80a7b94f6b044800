#!/usr/bin/env python3
"""Cost of the housing transfer path and the vibration levels, against the node's baseline.

Run: ``./run shell`` then ``python bench/bench_housing_levels.py``.  Every number is measured in
this run, in one process: the node's per-chunk work on the default fine grid (204.8 kHz,
10 ms chunks) for SECONDS simulated, as CPU seconds per simulated second (= cores at real
time): the simulator, the DAQ chain alone (the baseline: ``housing_transfer`` false, levels
off, no noise floor), and the DAQ with the transfer path, the noise floor and the levels (the
defaults).  The fine samples are integrated once and reused, so both DAQ variants see the same
input; the variants alternate round by round and the medians are printed with the ratios.
"""

import argparse
import os
import statistics
import sys
import time
from typing import List, Optional

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from machine import cpu_model  # noqa: E402

from gear_dyn_ros.model import GearParams, Simulator  # noqa: E402
from gear_dyn_ros.ros.node.publishing import daq_config, daq_inputs, housing_path  # noqa: E402
from gear_dyn_ros.ros.settings import NodeSettings  # noqa: E402
from gear_dyn_ros.sensors.daq import Daq  # noqa: E402
from gear_dyn_ros.sensors.levels import VibrationLevels  # noqa: E402


def _daq_cost(chunks, sim, cfg: NodeSettings) -> float:
    """CPU s of the node's DAQ work (and levels when on) over the chunks."""
    dc = daq_config(cfg)
    daq, path = Daq(dc), housing_path(cfg)
    accel = [j for j, c in enumerate(dc.channels) if c.integrated_input]
    levels = (VibrationLevels(dc.rate, cfg.levels_window, len(accel))
              if cfg.levels_window > 0 else None)
    t0 = time.process_time()
    for s in chunks:
        out = daq.push(float(s.t[0]), daq_inputs(s, dc, path, sim))
        if levels is not None and len(out):
            levels.push(out.index0, out.values[:, accel])
    return time.process_time() - t0


def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=1.0, help='simulated')
    ap.add_argument('--rounds', type=int, default=5)
    args = ap.parse_args(argv)
    on = NodeSettings()
    off = on.with_changes(housing_transfer=False, levels_window=0.0, accel_noise_density=0.0)
    sim = Simulator(GearParams(), sample_rate=on.fine_rate)
    _daq_cost([sim.advance(0.01).samples], sim, on)        # compile / load the kernels
    t0 = time.process_time()
    chunks = [sim.advance(0.01).samples for _ in range(int(round(args.seconds / 0.01)))]
    sim_cost = (time.process_time() - t0) / args.seconds
    base: List[float] = []
    full: List[float] = []
    for _ in range(args.rounds):
        base.append(_daq_cost(chunks, sim, off) / args.seconds)
        full.append(_daq_cost(chunks, sim, on) / args.seconds)
    b, f = statistics.median(base), statistics.median(full)
    extra = [x - y for x, y in zip(full, base)]
    print(f'CPU: {cpu_model()}; {args.rounds} rounds of {args.seconds:g} s simulated, '
          f'load average {os.getloadavg()[0]:.1f}')
    print(f'simulator (fine grid {on.fine_rate:g} Hz): {sim_cost:.3f} core')
    print(f'DAQ, baseline (no path, no levels, no noise): {b:.4f} core')
    print(f'DAQ + housing path + noise + levels: {f:.4f} core, ratio {f / b:.3f} to the DAQ '
          f'baseline')
    print(f'extra: {statistics.median(extra):+.4f} core (rounds: '
          f'{", ".join(f"{x:+.4f}" for x in extra)}); node (simulator + DAQ) ratio '
          f'{(sim_cost + f) / (sim_cost + b):.3f}')
    return 0 if np.isfinite(f) else 1


if __name__ == '__main__':
    sys.exit(main())
