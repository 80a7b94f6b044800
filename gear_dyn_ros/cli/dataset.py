"""``dataset``: a labelled corpus from a YAML design, its runs spread over Dask.

    ros2 run gear_dyn_ros dataset design.yaml --out corpus          # 2 local workers
    ./run dataset design.yaml --out corpus --workers 8
    ./run dataset design.yaml --out corpus --scheduler tcp://127.0.0.1:8786
    ./run dataset design.yaml --out corpus --resume                 # after an interruption

Every refusal comes before any work, one line and exit 2: the design's own errors with their
``file:line:`` (unknown or read-only parameter, empty factor, bad range, duplicate condition,
missing file), too many runs for the disk at the stated rates, an unusable output folder, an
unreachable scheduler.  docs/howto/build-a-corpus.md has the design format.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import List, Optional, Sequence

from .common import exits_2, fail, float_in, int_in, Parser, writable_dir


def build_parser() -> argparse.ArgumentParser:
    from ..corpus.plan import LANES
    ap = Parser(prog='dataset', description='Build a labelled corpus from a YAML design: one '
                'compact MCAP per run (optionally a Parquet of its DAQ channels), an index '
                '(Parquet and CSV: condition, parameters, labels, seed, SHA-256, counts) and '
                'a README card; the runs in parallel on Dask (embedded LocalCluster on '
                '127.0.0.1, or --scheduler).')
    ap.add_argument('design', help='design YAML file')
    ap.add_argument('--out', required=True, help='corpus folder (new or empty, or the '
                    'unfinished one with --resume)')
    ap.add_argument('--resume', action='store_true',
                    help='reuse the runs an interrupted build of the same design finished')
    ap.add_argument('--workers', type=int_in(1), default=2,
                    help='worker processes of the embedded cluster (one run per core)')
    ap.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='join this Dask scheduler instead of starting a LocalCluster')
    ap.add_argument('--timeout', type=float_in(0.0, lo_open=True), default=10.0,
                    help='seconds to wait for the scheduler (default 10)')
    ap.add_argument('--batch', type=int_in(0), default=0,
                    help='runs per task at most; the replicates of a condition in a task share '
                    'one simulation (their seeds differ in the DAQ noise only); 0 = no limit '
                    '(default); 1 = one run per task, the most parallel')
    ap.add_argument('--lanes', type=int_in(1), default=LANES,
                    help=f'conditions per task at most, simulated together as the lanes of '
                    f'the SIMD kernel (default {LANES}, one block; 1 = one condition per '
                    f'task); the files do not depend on it')
    ap.add_argument('--dry-run', action='store_true',
                    help='check the design, print the runs and the size estimate, run nothing')
    ap.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    return ap


@exits_2('dataset')
def main(argv: Optional[Sequence[str]] = None) -> int:
    """Build the corpus of a design (see the module's docstring)."""
    from ..corpus.build import build, check_folder
    from ..corpus.design import read_design
    from ..corpus.plan import bytes_per_run, check_disk, plan
    args = build_parser().parse_args(argv)
    design = read_design(args.design)           # every refusal: one line, before any work
    runs = plan(design)
    need = check_disk(design, len(runs), args.out)
    check_folder(args.out, args.resume)
    conditions = len({r.condition.index for r in runs})
    print(f'{design.name}: {len(runs)} runs ({conditions} conditions x {design.replicates}), '
          f'{design.duration:g} s each, at most {need / 1e6:.4g} MB '
          f'({bytes_per_run(design) / 1e6:.3g} MB per run before compression)')
    if args.dry_run:
        for r in runs:
            print(f'{r.name} {r.split:10s} seed {r.seed:<6d} {r.condition.label}')
        return 0
    writable_dir(args.out)
    from ..analysis.explore.progress import Progress
    from ..analysis.explore.tiles import (close_quietly, connect, quiet_client_logs,
                                          SchedulerUnreachable)
    quiet_client_logs()
    try:
        client, cluster = connect(args.scheduler, args.workers, False, args.timeout)
    except SchedulerUnreachable as exc:
        return fail('dataset', str(exc))
    bar = Progress(len(runs), f'dataset {design.name}', enabled=not args.no_progress,
                   unit='runs')
    stale: List[str] = []
    t0 = time.monotonic()
    try:
        rows, reused, files = build(design, runs, args.out, client, args.resume,
                                    on_run=lambda done, start: bar.update(done, start),
                                    on_stale=lambda k, why: stale.append(why),
                                    batch=args.batch, lanes=args.lanes)
    except KeyboardInterrupt:
        print(f'\ninterrupted: the finished runs are in {args.out}; rerun the same command '
              'with --resume', file=sys.stderr)
        return 130
    finally:
        close_quietly(client, cluster)
        if stale:
            print(f'dataset: {len(stale)} run(s) not reused, run again: ' + '; '.join(stale),
                  file=sys.stderr)
    elapsed = time.monotonic() - t0
    diverged = sum(1 for r in rows if r['diverged'])
    print(f'{len(rows)} runs in {elapsed:.1f} s ({reused} reused'
          + (f', {diverged} DIVERGED' if diverged else '') + f'); wrote {args.out}: '
          + ', '.join(f.rsplit('/', 1)[-1] for f in files) + f' and {len(rows)} run files')
    return 0


if __name__ == '__main__':
    sys.exit(main())
