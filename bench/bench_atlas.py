"""Benchmark: a 201 x 101 atlas (omega_h x f_m, 300 + 100 periods, 256 steps/period).

Measured in one run, on this machine:

1. the atlas on the embedded Dask cluster (``--workers`` processes, one tile per core):
   wall time and trajectory-steps per second per core;
2. the single-process sweep (``sweep()``, numba threads, lanes) over the same omega_h line at
   a few f_m values: steps per second per core, the baseline of the ratio;
3. scaling with workers, as a measured extrapolation: every tile reports the CPU time it took
   (one core each), the fixed cost (dispatch, results, an idle cluster's round trip) is the
   wall time of a one-tile atlas, and ``T(N) = t_fixed + makespan of the measured tile times
   on N workers`` (longest tiles first, as a greedy scheduler places them).  CPU times do not
   grow with other load on the machine, wall times do.

    eval "$(./run env)"; python bench/bench_atlas.py [--x-count 201 --y-count 101]
"""

import argparse
import os
import tempfile
import time

import numba
import numpy as np

from gear_dyn_ros.analysis.explore.atlas import AtlasSpec, Axis
from gear_dyn_ros.analysis.explore.tiles import connect, run_atlas
from gear_dyn_ros.analysis.explore.sweep import point_params, sweep
from gear_dyn_ros.model import GearParams
from machine import cpu_model


def timed_atlas(spec: AtlasSpec, workers: int):
    """(wall time, per-tile CPU times) of the atlas alone (cluster start-up and warm-up out)."""
    client, cluster = connect(None, workers)
    try:
        warm = AtlasSpec(spec.base, Axis(spec.x.name, spec.x.start, spec.x.stop, 2),
                         Axis(spec.y.name, spec.y.start, spec.y.stop, workers), True, 2, 4)
        with tempfile.TemporaryDirectory() as d:       # load the numba caches in every worker
            run_atlas(warm, client, os.path.join(d, 'tiles'))
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            res, _ = run_atlas(spec, client, os.path.join(d, 'tiles'))
            return time.perf_counter() - t0, [res.tile_cpu_s[k] for k in sorted(res.tile_cpu_s)]
    finally:
        client.close()
        cluster.close()


def makespan(times, n: int) -> float:
    """Longest-first greedy placement of the tile times on n workers."""
    load = [0.0] * n
    for t in sorted(times, reverse=True):
        load[load.index(min(load))] += t
    return max(load)


def print_extrapolation(cpu, t_fixed: float, workers, what: str = '') -> None:
    """Measured extrapolation: fixed cost plus the greedy makespan of the tile CPU times."""
    for n in workers:
        est = t_fixed + makespan(cpu, n)
        print(f'  extrapolated {what}on {n:3d} workers: {est:7.2f} s, speed-up '
              f'{(t_fixed + makespan(cpu, 1)) / est:5.2f}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--x-count', type=int, default=201)
    ap.add_argument('--y-count', type=int, default=101)
    ap.add_argument('--transient', type=int, default=300)
    ap.add_argument('--record', type=int, default=100)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--baseline-rows', type=int, default=4)
    args = ap.parse_args()
    base = GearParams()
    spp = base.steps_per_period
    x = Axis('omega_h', 0.2, 2.3, args.x_count)
    y = Axis('f_m', 0.02, 0.3, args.y_count)
    print(f'CPU: {cpu_model()}; {os.cpu_count()} cores; load average before: '
          f'{os.getloadavg()[0]:.2f}; {time.strftime("%F %T")}')
    per_point = (args.transient + args.record) * spp

    spec = AtlasSpec(base, x, y, True, args.transient, args.record)
    t_atlas, cpu = timed_atlas(spec, args.workers)
    steps = x.count * y.count * per_point
    atlas_rate = steps / t_atlas / args.workers
    print(f'atlas {x.count} x {y.count} ({len(spec.tiles())} tiles), {args.transient}+'
          f'{args.record} periods, {args.workers} workers: {t_atlas:.1f} s, '
          f'{steps / t_atlas / 1e6:.1f} M steps/s, {atlas_rate / 1e6:.1f} M steps/s per core '
          f'(wall); tiles {sum(cpu):.1f} CPU s in all, {steps / sum(cpu) / 1e6:.1f} M steps per '
          f'CPU second')

    threads = numba.get_num_threads()
    sweep(base, 'omega_h', x.values[:4], 2, 4, progress=False)          # compile / load
    t0 = time.perf_counter()
    c0 = time.process_time()
    for f_m in np.linspace(y.start, y.stop, args.baseline_rows):
        sweep(point_params(base, 'f_m', float(f_m)), 'omega_h', x.values, args.transient,
              args.record, progress=False)
    t_sweep = time.perf_counter() - t0
    cpu_sweep = time.process_time() - c0
    n_sweep = args.baseline_rows * x.count * per_point
    sweep_rate = n_sweep / t_sweep / threads
    print(f'single-process sweep, {args.baseline_rows} lines of {x.count} points, {threads} '
          f'threads: {t_sweep:.1f} s, {sweep_rate / 1e6:.1f} M steps/s per core (wall), '
          f'{n_sweep / cpu_sweep / 1e6:.1f} M steps per CPU second')
    print(f'atlas / sweep throughput per core: {atlas_rate / sweep_rate:.2f} (wall), '
          f'{(steps / sum(cpu)) / (n_sweep / cpu_sweep):.2f} (CPU time)')

    one = AtlasSpec(base, Axis('omega_h', 1.0, 1.1, 2), Axis('f_m', 0.1, 0.2, 2), True, 1, 4)
    t_fixed, _ = timed_atlas(one, 1)
    print(f'fixed cost (one-tile atlas of 4 short points): {t_fixed:.2f} s; tile CPU times '
          f'{min(cpu):.1f} .. {max(cpu):.1f} s')
    print_extrapolation(cpu, t_fixed, (1, 2, 4, 8, 13, 16, 32), f'{x.count} x {y.count} atlas ')
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
