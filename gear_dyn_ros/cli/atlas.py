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
from typing import List, Optional, Sequence

from .common import (add_params_args, exits_2, fail, float_in, int_in, load_params, Parser,
                     writable_dir)
from ..analysis.explore.atlas import AtlasSpec, Axis, check_memory, TILE_COLS, TILE_ROWS
from ..analysis.explore.sweep import Progress
from ..analysis.explore.tiles import (close_quietly, connect, DEFAULT_TIMEOUT_S,
                                      quiet_client_logs, run_atlas, SchedulerUnreachable)


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(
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
    add_params_args(ap, example='zeta:=0.05')
    ap.add_argument('--out', default='atlas', help='output folder (default ./atlas)')
    ap.add_argument('--resume', action='store_true',
                    help='reuse the tiles an interrupted run of the same atlas wrote')
    ap.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    ap.add_argument('--workers', type=int_in(1), default=2,
                    help='worker processes of the embedded cluster (one tile per core)')
    ap.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='join this Dask scheduler instead of starting a LocalCluster')
    ap.add_argument('--timeout', type=float_in(0.0, lo_open=True), default=DEFAULT_TIMEOUT_S,
                    help='seconds to wait for the scheduler (default 10)')
    ap.add_argument('--dashboard', action='store_true',
                    help='embedded cluster: Dask dashboard on 127.0.0.1:8787 (default off)')
    ap.add_argument('--tile-rows', type=int, default=TILE_ROWS,
                    help=f'grid rows per tile (default {TILE_ROWS}: one block of SIMD lanes)')
    ap.add_argument('--tile-cols', type=int, default=TILE_COLS,
                    help=f'grid columns per tile with --fresh (default {TILE_COLS})')
    return ap


def _spec(args: argparse.Namespace) -> AtlasSpec:
    spec = AtlasSpec(load_params(args), Axis.parse(args.x), Axis.parse(args.y), not args.fresh,
                     args.transient, args.record, args.lyapunov, args.tile_rows,
                     args.tile_cols)
    spec.check()
    check_memory(spec)
    return spec


@exits_2('atlas')
def main(argv: Optional[Sequence[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    spec = _spec(args)                      # every bad input: one line before any work
    writable_dir(args.out)
    quiet_client_logs()
    try:
        client, cluster = connect(args.scheduler, args.workers, args.dashboard, args.timeout)
    except SchedulerUnreachable as exc:
        return fail('atlas', str(exc))
    total = spec.x.count * spec.y.count
    bar = Progress(total, f'atlas {spec.x.name} x {spec.y.name}', enabled=not args.no_progress,
                   unit='points')
    t0 = time.monotonic()
    tiles = os.path.join(args.out, 'tiles')
    stale: List[str] = []
    try:
        with open(os.path.join(args.out, 'atlas_config.json'), 'w', encoding='utf-8') as f:
            json.dump({'key': spec.key(), 'config': spec.config()}, f, indent=1)
        res, reused = run_atlas(spec, client, tiles, args.resume,
                                on_tile=lambda done, start: bar.update(done, start),
                                on_stale=lambda k, why: stale.append(f'tile {k} {why}'))
    except KeyboardInterrupt:
        print(f'\ninterrupted: finished tiles are in {args.out}/tiles; rerun the same command '
              f'with --resume', file=sys.stderr)
        return 130
    finally:
        close_quietly(client, cluster)
        if stale:                           # one line, however many
            print(f'atlas: {len(stale)} tile file(s) in {tiles} not reused, computed again: '
                  + '; '.join(stale), file=sys.stderr)
    res.elapsed_s = time.monotonic() - t0
    from ..analysis.explore.atlas_files import write_all     # matplotlib: once needed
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
