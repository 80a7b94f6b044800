"""``bifurcation``: sweep one parameter, draw the diagram, write the points and classes.

Every input is checked before any work starts: numbers in their range (argparse), a range that
is not inverted, a point count that fits in the memory, a thread count this machine has, the
parameters at both ends of the range, a writable ``--out``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any, Dict, Optional, Sequence

import numpy as np

from .common import (add_params_args, exits_2, fail, float_in, int_in, load_params, Parser,
                     writable_dir)

MAX_MEMORY_FRACTION = 0.5
# Per point: section points d and v (record + 3 each), the final state and its carry (2 x 16),
# the packed parameters (53), the step and the equilibrium (1 + 16), the exponent (2) and the
# counters; twice over for the result object and the files written from it.
FIXED_FLOATS_PER_POINT = 2 * 16 + 53 + 1 + 16 + 2 + 8


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(
        prog='bifurcation', description='Bifurcation diagram: Poincare-section D = delta/b_c '
        'against one swept parameter; continuation segments run as lanes of the SIMD kernel, '
        'numba-parallel over blocks of lanes.')
    ap.add_argument('--param', default='omega_h',
                    help='omega_h, zeta, f_m, lambda_e, epsilon, half_backlash [m], '
                    'load_coefficient (f = f_m/lambda), ... (default omega_h)')
    ap.add_argument('--start', type=float_in(), default=0.2,
                    help='lowest value of the swept parameter (default 0.2)')
    ap.add_argument('--stop', type=float_in(), default=2.3,
                    help='highest value, >= --start (default 2.3)')
    ap.add_argument('--step', type=float_in(0.0, lo_open=True), default=0.001,
                    help='spacing of the values (default 0.001)')
    add_params_args(ap)
    ap.add_argument('--transient', type=int_in(0), default=300,
                    help='mesh periods per point before the record (default 300)')
    ap.add_argument('--record', type=int_in(4), default=100,
                    help='section points (recorded mesh periods) per point, >= 4 (default 100)')
    ap.add_argument('--fresh', action='store_true',
                    help='start every point from static equilibrium (no continuation)')
    ap.add_argument('--down', action='store_true', help='sweep from --stop down to --start')
    ap.add_argument('--segments', type=int_in(1), default=None,
                    help='independent continuation segments, one SIMD lane each (default: '
                    '32 per numba thread, at least 16 points each)')
    ap.add_argument('--overlap', type=int_in(0), default=0,
                    help='warm-up points before each segment start (default 0)')
    ap.add_argument('--threads', type=int_in(1), default=None,
                    help='numba threads (at most NUMBA_NUM_THREADS, by default the CPU count)')
    ap.add_argument('--serial', action='store_true', help='no prange (same results)')
    ap.add_argument('--lyapunov', action='store_true',
                    help='largest exponent per point (chaotic vs quasi-periodic; +25 %% time)')
    ap.add_argument('--decide', type=int_in(0), default=3, metavar='N',
                    help='with --lyapunov: run a point whose evidence is ambiguous longer '
                    '(2x, 4x, ... its record, up to N doublings), then call it undecided '
                    '(0: the plain classification; default 3)')
    ap.add_argument('--format', choices=('npz', 'csv', 'both'), default='both',
                    help='data files next to the PNG (default both)')
    ap.add_argument('--out', default='bifurcation', help='output folder (default ./bifurcation)')
    ap.add_argument('--name', default=None, help='file prefix (default: <param>_sweep)')
    ap.add_argument('--resume', action='store_true',
                    help='continue an interrupted sweep from its checkpoint')
    ap.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    ap.add_argument('--workers', type=int_in(1), default=None,
                    help='run as tiles on an embedded Dask cluster of this many worker '
                    'processes on 127.0.0.1 (one tile of 8 segments per core; same numbers)')
    ap.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='run as tiles on this running Dask scheduler')
    ap.add_argument('--timeout', type=float_in(0.0, lo_open=True), default=10.0,
                    help='seconds to wait for the scheduler (default 10)')
    return ap


def _point_count(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """The number of swept values, refused when the range is inverted or too big."""
    from ..analysis.explore.atlas import available_memory
    if args.start > args.stop:
        ap.error(f'--start {args.start:g} is above --stop {args.stop:g}: give the range '
                 f'upward (--down sweeps it from --stop to --start)')
    span = (args.stop - args.start) / args.step
    per_point = 2 * 8 * (2 * (args.record + 3) + FIXED_FLOATS_PER_POINT)
    free = available_memory()
    if not math.isfinite(span) or (span + 1) * per_point > MAX_MEMORY_FRACTION * free:
        ap.error(f'--step {args.step:g} gives {span + 1:.3g} points from {args.start:g} to '
                 f'{args.stop:g}: they need about {(span + 1) * per_point / 2**30:.3g} GiB, '
                 f'{free / 2**30:.1f} GiB are free; use a larger --step')
    return int(round(span)) + 1


def _threads(ap: argparse.ArgumentParser, threads: Optional[int]) -> None:
    if not threads:
        return
    import numba
    top = numba.config.NUMBA_NUM_THREADS
    if threads > top:
        ap.error(f'--threads {threads}: this machine runs at most {top} numba threads '
                 f'(NUMBA_NUM_THREADS)')
    numba.set_num_threads(threads)


@exits_2('bifurcation')
def main(argv: Optional[Sequence[str]] = None) -> int:
    """Sweep one parameter, draw the bifurcation diagram, write points and classes."""
    from ..analysis.explore.sweep import point_params, sweep
    from ..model.derived import lane_table
    ap = build_parser()
    args = ap.parse_args(argv)
    _threads(ap, args.threads)
    n = _point_count(ap, args)
    values = args.start + args.step * np.arange(n)
    base = load_params(args)
    ends = [point_params(base, args.param, float(v)) for v in (values[0], values[-1])]
    lane_table(ends, 'the swept range')     # bad input (lanes.py lacks a term): before work
    writable_dir(args.out)
    prefix = os.path.join(args.out, args.name or f'{args.param}_sweep')
    ckpt = prefix + '.checkpoint.npz'
    kw = dict(mode='fresh' if args.fresh else 'continuation',
              direction='down' if args.down else 'up', segments=args.segments,
              overlap=args.overlap, lyapunov=args.lyapunov,
              decide=args.decide if args.lyapunov else 0)
    try:
        if args.workers is not None or args.scheduler:
            res = _on_dask(args, base, values, prefix + '_tiles', kw)
            if res is None:
                return 2
        else:
            res = sweep(base, args.param, values, args.transient, args.record,
                        parallel=not args.serial, checkpoint=ckpt, resume=args.resume,
                        progress=not args.no_progress, **kw)
    except KeyboardInterrupt:
        where = (f'finished tiles are in {prefix}_tiles' if args.workers or args.scheduler
                 else f'state saved in {ckpt}')
        print(f'\ninterrupted: {where}; rerun the same command with --resume', file=sys.stderr)
        return 130
    _write(args, res, prefix)
    counts: Dict[str, int] = {}
    for lab in res.labels:
        counts[lab] = counts.get(lab, 0) + 1
    print(f'{values.size} points in {res.elapsed_s:.1f} s; classes: '
          + ', '.join(f'{k}: {v}' for k, v in sorted(counts.items(), key=lambda kv: -kv[1])))
    print(f'wrote {prefix}.png and the points/classes next to it')
    return 0


def _write(args: argparse.Namespace, res: Any, prefix: str) -> None:
    from ..analysis.plots import figures
    if args.format in ('npz', 'both'):
        res.save_npz(prefix + '.npz')
    if args.format in ('csv', 'both'):
        res.save_csv(prefix + '_points.csv', prefix + '_classes.csv')
    title = (f"{args.param} sweep ({'fresh starts' if args.fresh else 'continuation'}, "
             f"{'down' if args.down else 'up'}), {args.transient}+{args.record} periods")
    figures.bifurcation_figure(res, prefix + '.png', title)


def _on_dask(args: argparse.Namespace, base: Any, values: np.ndarray, tiles_dir: str,
             kw: dict) -> Any:
    """The sweep as tiles on Dask (the atlas' cluster); None after a one-line error."""
    from ..analysis.explore.sweep import Progress
    from ..analysis.explore.sweep_dask import sweep_on_dask
    from ..analysis.explore.tiles import (close_quietly, connect, quiet_client_logs,
                                          SchedulerUnreachable)
    quiet_client_logs()
    try:
        client, cluster = connect(args.scheduler, args.workers or 2, False, args.timeout)
    except SchedulerUnreachable as exc:
        fail('bifurcation', str(exc))
        return None
    bar = Progress(values.size, f'sweep {args.param}', enabled=not args.no_progress,
                   unit='points')
    try:
        return sweep_on_dask(client, base, args.param, values, args.transient, args.record,
                             tiles_dir=tiles_dir, resume=args.resume,
                             on_points=lambda done, start: bar.update(done, start), **kw)
    finally:
        close_quietly(client, cluster)


if __name__ == '__main__':
    sys.exit(main())
