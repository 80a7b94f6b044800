"""Benchmark: a 100-run corpus of 2 s runs at the DAQ defaults, against a serial ``scenario`` loop.

Measured in one run, on this machine:

1. the corpus by ``corpus.build`` on the embedded Dask cluster (``--workers`` processes, one
   run per core), the DAQ at the node's defaults (51.2 kHz, oversampling 4, all seven
   channels), 25 conditions (5 speeds x healthy + a pinion crack at 4 severities) x 4
   replicates: wall time, and simulated seconds per CPU second from every run's own CPU time;
2. the baseline: the same scenarios, one after another in this process, through the
   ``scenario`` executable's ``main()`` (Simulator at its default 51.2 kHz, an .npz per run):
   simulated seconds per CPU second;
3. scaling with workers, as bench_atlas.py has it: ``T(N) = t_fixed + makespan of the measured
   task CPU times on N workers`` (longest first), t_fixed the wall time of a one-run corpus
   on the warm cluster.  A task is up to ``--lanes`` conditions with their replicates (the
   conditions run as lanes of the SIMD kernel, a condition's replicates share one simulation;
   ``--lanes 1 --batch 1``: one run per task, more tasks to spread).

    eval "$(./run env)"; python bench/bench_dataset.py [--runs 100 --duration 2 --workers 2]

``--runs`` keeps the design's shape (replicates are cut first) for a quick run.
"""

import argparse
import os
import tempfile
import time

from gear_dyn_ros.analysis.explore.tiles import close_quietly, connect
from gear_dyn_ros.cli import scenario as scenario_cli
from gear_dyn_ros.corpus.build import build
from gear_dyn_ros.corpus.design import read_design
from gear_dyn_ros.corpus.plan import LANES, plan
from gear_dyn_ros.corpus.record import MIN_LANES
from machine import cpu_model

DESIGN = """\
name: bench
duration: {duration}
seed: 1
replicates: {replicates}
factors:
  speed: [0.6, 0.8, 1.0, 1.2, 1.4]
  fault: [none, pinion_crack]
  severity: [0.1, 0.2, 0.3, 0.4]
  tooth: [0]
fault_onset: {onset}
"""


def makespan(times, n: int) -> float:
    load = [0.0] * n
    for t in sorted(times, reverse=True):
        load[load.index(min(load))] += t
    return max(load)


def corpus(folder: str, duration: float, replicates: int, limit: int):
    path = os.path.join(folder, f'design_{duration}_{replicates}.yaml')
    with open(path, 'w') as f:
        f.write(DESIGN.format(duration=duration, replicates=replicates, onset=duration / 4))
    design = read_design(path)
    return design, plan(design)[:limit]


def timed_build(client, design, runs, folder: str, batch: int = 0, lanes: int = LANES):
    cpu = {}
    t0 = time.perf_counter()
    build(design, runs, folder, client, cpu_s=cpu, batch=batch, lanes=lanes)
    return time.perf_counter() - t0, [cpu[k] for k in sorted(cpu)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=100)
    ap.add_argument('--duration', type=float, default=2.0)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--batch', type=int, default=0,
                    help='runs per task at most (dataset --batch; 0: no limit)')
    ap.add_argument('--lanes', type=int, default=LANES,
                    help='conditions per task, run as the lanes of the SIMD kernel '
                    '(dataset --lanes; 1: one condition per task)')
    ap.add_argument('--baseline-runs', type=int, default=0,
                    help='scenario runs in the serial loop (default: as many as --runs)')
    args = ap.parse_args()
    print(f'CPU: {cpu_model()}; {os.cpu_count()} cores; load average before: '
          f'{os.getloadavg()[0]:.2f}; {time.strftime("%F %T")}')
    replicates = max(1, -(-args.runs // 25))
    with tempfile.TemporaryDirectory() as tmp:
        design, runs = corpus(tmp, args.duration, replicates, args.runs)
        client, cluster = connect(None, args.workers)
        try:
            # numba caches on every worker: a block of lane conditions per worker too
            warm_design, warm = corpus(tmp, 0.05, 1, MIN_LANES * args.workers)
            timed_build(client, warm_design, warm, os.path.join(tmp, 'warm'), 0, args.lanes)
            t_fixed, _ = timed_build(client, warm_design, warm[:1], os.path.join(tmp, 'one'))
            wall, cpu = timed_build(client, design, runs, os.path.join(tmp, 'corpus'),
                                    args.batch, args.lanes)
        finally:
            close_quietly(client, cluster)
        sim_s = len(runs) * args.duration
        print(f'corpus: {len(runs)} runs of {args.duration:g} s (DAQ {design.sensors.daq_rate:g}'
              f' Hz x {design.sensors.daq_oversampling}, {len(design.channels)} channels) in '
              f'{len(cpu)} tasks (batch {args.batch}, lanes {args.lanes}), {args.workers} workers:'
              f' {wall:.1f} s wall, {sim_s / wall:.3f} simulated s per wall s; tasks '
              f'{sum(cpu):.1f} CPU s in '
              f'all: {sim_s / sum(cpu):.3f} simulated s per CPU s')
        n_base = args.baseline_runs or len(runs)
        scen = os.path.join(tmp, 'scenario.yaml')
        scenario_cli.main([_write(scen, runs[0].condition.scenario_text), '-o',
                           os.path.join(tmp, 'warm.npz'), '--duration', '0.01'])
        c0 = time.process_time()
        t0 = time.perf_counter()
        for r in runs[:n_base]:
            scenario_cli.main([_write(scen, r.condition.scenario_text), '-o',
                               os.path.join(tmp, 'run.npz')])
        base_cpu = time.process_time() - c0
        base_wall = time.perf_counter() - t0
    base_sim = n_base * args.duration
    print(f'serial scenario loop: {n_base} runs, {base_wall:.1f} s wall, {base_cpu:.1f} CPU s:'
          f' {base_sim / base_cpu:.3f} simulated s per CPU s')
    ratio = (sim_s / sum(cpu)) / (base_sim / base_cpu)
    print(f'corpus / serial scenario per CPU second: {ratio:.2f}')
    print(f'fixed cost (one-run corpus on the warm cluster): {t_fixed:.2f} s; task CPU times '
          f'{min(cpu):.2f} .. {max(cpu):.2f} s')
    for n in (1, 2, 4, 8, 16, 32, 64):
        est = t_fixed + makespan(cpu, n)
        print(f'  extrapolated {len(runs)}-run corpus on {n:3d} workers: {est:7.2f} s, '
              f'speed-up {(t_fixed + makespan(cpu, 1)) / est:5.2f}')
    print(f'load average after: {os.getloadavg()[0]:.2f}')


def _write(path: str, text: str) -> str:
    with open(path, 'w') as f:
        f.write(text)
    return path


if __name__ == '__main__':
    main()
