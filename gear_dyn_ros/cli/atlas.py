"""``atlas``: a 2-D regime map of two live parameters, computed in tiles on Dask.

    ros2 run gear_dyn_ros atlas --x omega_h:0.2:2.3:421 --y f_m:0.02:0.3:141 --lyapunov
    ./run atlas --x omega_h:0.5:2.0:151 --y zeta:0.02:0.2:46 --fresh --out atlas_zeta
    ./run atlas ... --scheduler tcp://127.0.0.1:8786      # join a running Dask cluster

Every input is checked before any work starts (unknown or read-only parameter, empty or
inverted range, too many points for the memory, unreachable scheduler).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import List, Optional

from ..model.params_file import default_params_file, load_gear_params
from ..analysis.explore.atlas import AtlasSpec, Axis, check_memory, TILE_COLS, TILE_ROWS
from ..analysis.explore.tiles import connect, DEFAULT_TIMEOUT_S, run_atlas, SchedulerUnreachable
from ..analysis.explore.atlas_files import write_all
from ..analysis.explore.sweep import Progress


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog='atlas', description='2-D regime atlas: period, chaos (Lyapunov exponent), impact '
        'regime, peak mesh force and RMS housing acceleration on a grid of two live '
        'parameters, in tiles on Dask (embedded LocalCluster on 127.0.0.1, or --scheduler).')
    ap.add_argument('--x', required=True, metavar='NAME:START:STOP:COUNT',
                    help='column axis, e.g. omega_h:0.2:2.3:421 (continuation runs along x)')
    ap.add_argument('--y', required=True, metavar='NAME:START:STOP:COUNT',
                    help='row axis, e.g. f_m:0.02:0.3:141')
    ap.add_argument('--fresh', action='store_true',
                    help='start every point from static equilibrium (default: continuation '
                    'along x, each row from its first point)')
    ap.add_argument('--transient', type=int, default=300, help='mesh periods per point')
    ap.add_argument('--record', type=int, default=100, help='recorded mesh periods per point')
    ap.add_argument('--lyapunov', action='store_true',
                    help='largest Lyapunov exponent per point (chaos vs quasi-periodicity)')
    ap.add_argument('--params-file', default=None,
                    help='ROS parameter YAML (default: the installed config/gear_params.yaml)')
    ap.add_argument('-p', '--set', action='append', default=[], metavar='NAME:=VALUE',
                    help='override a parameter (SI units), e.g. -p zeta:=0.05')
    ap.add_argument('--out', default='atlas', help='output folder (default ./atlas)')
    ap.add_argument('--resume', action='store_true',
                    help='reuse the tiles an interrupted run of the same atlas wrote')
    ap.add_argument('--no-progress', action='store_true')
    ap.add_argument('--workers', type=int, default=2,
                    help='worker processes of the embedded cluster (one tile per core)')
    ap.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='join this Dask scheduler instead of starting a LocalCluster')
    ap.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S,
                    help='seconds to wait for the scheduler (default 10)')
    ap.add_argument('--dashboard', action='store_true',
                    help='embedded cluster: Dask dashboard on 127.0.0.1:8787 (default off)')
    ap.add_argument('--tile-rows', type=int, default=TILE_ROWS,
                    help=f'grid rows per tile (default {TILE_ROWS}: one block of SIMD lanes)')
    ap.add_argument('--tile-cols', type=int, default=TILE_COLS,
                    help=f'grid columns per tile with --fresh (default {TILE_COLS})')
    return ap


def _spec(args: argparse.Namespace) -> AtlasSpec:
    base = load_gear_params(args.params_file or default_params_file(), overrides=args.set)
    spec = AtlasSpec(base, Axis.parse(args.x), Axis.parse(args.y), not args.fresh,
                     args.transient, args.record, args.lyapunov, args.tile_rows,
                     args.tile_cols)
    spec.check()
    check_memory(spec)
    return spec


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        spec = _spec(args)
    except ValueError as exc:
        print(f'atlas: {exc}', file=sys.stderr)
        return 2
    if args.workers < 1:
        print('atlas: --workers must be >= 1', file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    try:
        client, cluster = connect(args.scheduler, args.workers, args.dashboard, args.timeout)
    except SchedulerUnreachable as exc:
        print(f'atlas: {exc}', file=sys.stderr)
        return 2
    total = spec.x.count * spec.y.count
    bar = Progress(total, f'atlas {spec.x.name} x {spec.y.name}', enabled=not args.no_progress,
                   unit='points')
    t0 = time.monotonic()
    try:
        with open(os.path.join(args.out, 'atlas_config.json'), 'w', encoding='utf-8') as f:
            json.dump({'key': spec.key(), 'config': spec.config()}, f, indent=1)
        res, reused = run_atlas(spec, client, os.path.join(args.out, 'tiles'), args.resume,
                                on_tile=lambda done, start: bar.update(done, start))
    except KeyboardInterrupt:
        print(f'\ninterrupted: finished tiles are in {args.out}/tiles; rerun the same command '
              f'with --resume', file=sys.stderr)
        return 130
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    res.elapsed_s = time.monotonic() - t0
    files = write_all(res, args.out)
    labels = res.labels.ravel().tolist()
    counts = {lab: labels.count(lab) for lab in sorted(set(labels))}
    print(f'{total} points in {res.elapsed_s:.1f} s ({reused} tiles reused); classes: '
          + ', '.join(f'{k}: {v}' for k, v in sorted(counts.items(), key=lambda kv: -kv[1])))
    print(f'wrote {len(files)} files in {args.out}: '
          + ', '.join(os.path.basename(f) for f in files))
    return 0


if __name__ == '__main__':
    sys.exit(main())
