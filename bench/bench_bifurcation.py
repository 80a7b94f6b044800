"""Benchmark: the paper's Figure 2(a) sweep at full resolution, serial vs parallel.

omega_h = 0.2 ... 2.3 in steps of 0.001 (2101 points), 300 transient + 100 recorded mesh
periods per point, 256 RK4 steps per period, continuation from point to point, the
continuation segments running as lanes of the SIMD kernel (default: sweep's own segment
count, 32 per thread).  Both runs use the same segments, so they must give the same section
points bit for bit; the script checks that and prints the wall times and their ratio.

With ``--dask N`` the same sweep also runs as tiles on an embedded Dask cluster of N worker
processes (sweep_dask, one tile of 8 segments per core), is checked bit for bit against the
parallel run, and the time on more workers is extrapolated from the measured tile CPU times
(``T(N) = fixed cost + makespan``, as bench_atlas does).  CPU seconds are printed next to wall
times: the 2 cores are shared, and CPU time does not grow with other load.

    eval "$(./run env)"; python bench/bench_bifurcation.py [--lyapunov] [--points N] [--dask 2]
"""

import argparse
import os
import tempfile
import time

import numba
import numpy as np

from gear_dyn_ros.analysis.explore.tiles import connect
from gear_dyn_ros.analysis.explore.sweep import sweep
from gear_dyn_ros.analysis.explore.sweep_dask import sweep_on_dask
from gear_dyn_ros.model import GearParams
from bench_atlas import print_extrapolation
from machine import cpu_model


def on_dask(base, values, workers, kw, reference):
    """Wall time, tile CPU times and fixed cost of the sweep as Dask tiles; checks identity."""
    client, cluster = connect(None, workers)
    try:
        with tempfile.TemporaryDirectory() as d:      # load the numba caches in every worker
            sweep_on_dask(client, base, 'omega_h', values[:16], 2, 4, segments=workers,
                          tiles_dir=os.path.join(d, 't'), per_tile=1)
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            sweep_on_dask(client, base, 'omega_h', values[:2], 1, 4, segments=1,
                          tiles_dir=os.path.join(d, 't'))
            t_fixed = time.perf_counter() - t0
        cpu = {}
        kw = {k: v for k, v in kw.items() if k != 'progress'}
        kw['segments'] = reference.config['segments']
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            res = sweep_on_dask(client, base, 'omega_h', values, tiles_dir=os.path.join(d, 't'),
                                tile_cpu_s=cpu, **kw)
            wall = time.perf_counter() - t0
    finally:
        client.close()
        cluster.close()
    same = (np.array_equal(res.d, reference.d, equal_nan=True)
            and np.array_equal(res.v, reference.v, equal_nan=True))
    return wall, [cpu[k] for k in sorted(cpu)], t_fixed, same


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--points', type=int, default=2101, help='omega_h values in [0.2, 2.3]')
    ap.add_argument('--transient', type=int, default=300)
    ap.add_argument('--record', type=int, default=100)
    ap.add_argument('--lyapunov', action='store_true', help='also a largest exponent per point')
    ap.add_argument('--skip-serial', action='store_true')
    ap.add_argument('--segments', type=int, default=None,
                    help='continuation segments (default: the sweep default)')
    ap.add_argument('--dask', type=int, default=0, metavar='N',
                    help='also run it as tiles on an embedded Dask cluster of N workers')
    args = ap.parse_args()
    print(f'CPU: {cpu_model()}; {os.cpu_count()} cores; load average before: '
          f'{os.getloadavg()[0]:.2f}; {time.strftime("%F %T")}')
    base = GearParams()
    values = np.linspace(0.2, 2.3, args.points)
    threads = numba.get_num_threads()
    kw = dict(transient_periods=args.transient, record_periods=args.record,
              segments=args.segments, progress=False, lyapunov=args.lyapunov)
    # Compile (or load the cache) outside the timed runs.
    sweep(base, 'omega_h', values[:4], 2, 2, parallel=True, progress=False,
          lyapunov=args.lyapunov)
    sweep(base, 'omega_h', values[:4], 2, 2, parallel=False, progress=False,
          lyapunov=args.lyapunov)
    steps = args.points * (args.transient + args.record) * base.steps_per_period
    if args.lyapunov:
        steps += args.points * args.record * base.steps_per_period
    t0 = time.perf_counter()
    c0 = time.process_time()
    par = sweep(base, 'omega_h', values, parallel=True, **kw)
    t_par = time.perf_counter() - t0
    cpu_par = time.process_time() - c0
    print(f'points {args.points}, periods {args.transient}+{args.record}, '
          f'{base.steps_per_period} steps/period, {steps:.3g} RK4 steps, '
          f'threads {threads} (numba layer {numba.threading_layer()}), '
          f'segments {par.config["segments"]}, lyapunov {args.lyapunov}')
    print(f'parallel: {t_par:7.2f} s wall ({steps / t_par / 1e6:.1f} M steps/s); '
          f'{cpu_par:.2f} CPU s over {threads} threads = {cpu_par / threads:.2f} s per core '
          f'(what a machine with {threads} idle cores would take, at best)')
    if not args.skip_serial:
        t0 = time.perf_counter()
        ser = sweep(base, 'omega_h', values, parallel=False, **kw)
        t_ser = time.perf_counter() - t0
        same = (np.array_equal(ser.d, par.d, equal_nan=True)
                and np.array_equal(ser.v, par.v, equal_nan=True))
        print(f'serial:   {t_ser:7.2f} s  ({steps / t_ser / 1e6:.1f} M steps/s)')
        print(f'speed-up serial/parallel: {t_ser / t_par:.2f}x; identical points: {same}')
    if args.dask:
        wall, cpu, t_fixed, same = on_dask(base, values, args.dask, kw, par)
        print(f'dask, {args.dask} workers, {len(cpu)} tiles: {wall:7.2f} s wall; tiles '
              f'{sum(cpu):.2f} CPU s ({steps / sum(cpu) / 1e6:.1f} M steps per CPU second), '
              f'{min(cpu):.2f} .. {max(cpu):.2f} s each; identical points: {same}')
        print(f'fixed cost (a one-tile sweep of 2 short points): {t_fixed:.2f} s')
        print_extrapolation(cpu, t_fixed, (1, 2, 4, 8, 16, 32))
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
