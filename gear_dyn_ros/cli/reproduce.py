"""``reproduce``: rerun the paper's Section 3 and compare every claim with this model."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Optional, Sequence

from .common import exits_2, fail, float_in, int_in, Parser, writable_dir


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(
        prog='reproduce', description="Rerun the paper's Section 3 with its parameter values "
        'and compare every claim with this model (figures, data, reproduction.md/json).')
    ap.add_argument('--out', default='reproduction', help='output folder (default ./reproduction)')
    ap.add_argument('--quick', action='store_true', help='coarse grids (a minute or less)')
    ap.add_argument('--step', type=float_in(0.0, lo_open=True), default=None,
                    help='omega_h step of the sweeps')
    ap.add_argument('--transient', type=int_in(0), default=None,
                    help='mesh periods per sweep point before the record (default: the grid\'s)')
    ap.add_argument('--record', type=int_in(4), default=None,
                    help='recorded mesh periods per sweep point, >= 4 (default: the grid\'s)')
    ap.add_argument('--decide', type=int_in(0), default=None, metavar='N',
                    help='record doublings a sweep point with ambiguous evidence gets before '
                    'it is called undecided (0: none; default 3)')
    ap.add_argument('--readings', nargs='?', const='all', default=None, metavar='SPEC',
                    help='the claims scorecard per reading of the printed equations, as one '
                    'table (no figures): every combination, or those SPEC names: readings '
                    'separated by ";", each "name=value,..." (value a|b or * for several), '
                    'e.g. "mesh_damping=in_contact,load_term=a6_f_m"')
    ap.add_argument('--workers', type=int_in(0), default=2,
                    help='with --readings: Dask worker processes of an embedded cluster on '
                    '127.0.0.1, one reading per task (0: in this process; default 2)')
    ap.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='with --readings: run the readings on this Dask scheduler')
    ap.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    return ap


def _readings(args: argparse.Namespace, s, chosen) -> int:
    """``--readings``: the table on stdout, readings.md/json in --out."""
    import json
    import time
    from ..analysis.reproduce import readings as rd
    from ..analysis.reproduce.report import _json_default
    client = cluster = None
    if args.scheduler or args.workers:
        from ..analysis.explore.tiles import (close_quietly, connect, quiet_client_logs,
                                              SchedulerUnreachable)
        quiet_client_logs()
        try:
            client, cluster = connect(args.scheduler, args.workers or 2)
        except SchedulerUnreachable as exc:
            return fail('reproduce', str(exc))

    def done(card: dict) -> None:
        if not args.no_progress:
            print(f"[reproduce] reading {rd.reading_text(card['reading'])}: "
                  f"{card['elapsed_s']:.0f} s ({card['cpu_s']:.0f} s CPU)", file=sys.stderr,
                  flush=True)

    t0 = time.monotonic()
    try:
        cards = rd.scorecards(chosen, s, client, done)
    finally:
        if client is not None:
            close_quietly(client, cluster)
    elapsed = time.monotonic() - t0
    print(rd.table(cards))
    with open(os.path.join(args.out, 'readings.md'), 'w', encoding='utf-8') as f:
        f.write(rd.markdown(cards, s, elapsed))
    with open(os.path.join(args.out, 'readings.json'), 'w', encoding='utf-8') as f:
        json.dump({'settings': s.__dict__, 'elapsed_s': elapsed, 'readings': cards}, f,
                  indent=1, default=_json_default)
    print(f"{len(cards)} readings in {elapsed:.0f} s; wrote "
          f"{os.path.join(args.out, 'readings.md')}")
    return 0


@exits_2('reproduce')
def main(argv: Optional[Sequence[str]] = None) -> int:
    """Regenerate the paper's Figures 2-15 and the claims table."""
    from ..analysis.reproduce import reproduce, settings_for
    args = build_parser().parse_args(argv)
    s = settings_for(args.quick, step=args.step, transient=args.transient, record=args.record,
                     decide=args.decide)
    chosen = None
    if args.readings is not None:           # a bad selection: refused before any work
        from ..analysis.reproduce.readings import parse_readings
        chosen = parse_readings(args.readings)
    writable_dir(args.out)
    if chosen is not None:
        return _readings(args, s, chosen)
    result = reproduce(args.out, s, progress=not args.no_progress)
    for r in result['claims']:
        print(f"[{r['agree']:>3}] Fig. {r['figure']}: {r['paper']} -- model: {r['model']}")
    print(f"wrote {os.path.join(args.out, 'reproduction.md')} in {result['elapsed_s']:.0f} s")
    return 0


if __name__ == '__main__':
    sys.exit(main())
