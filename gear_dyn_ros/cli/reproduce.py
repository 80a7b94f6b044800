"""``reproduce``: rerun the paper's Section 3 and compare every claim with this model."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Optional, Sequence

from .common import exits_2, float_in, int_in, Parser, writable_dir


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
    ap.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    return ap


@exits_2('reproduce')
def main(argv: Optional[Sequence[str]] = None) -> int:
    """Regenerate the paper's Figures 2-15 and the claims table."""
    from ..analysis.reproduce import reproduce, settings_for
    args = build_parser().parse_args(argv)
    s = settings_for(args.quick, step=args.step, transient=args.transient, record=args.record)
    writable_dir(args.out)
    result = reproduce(args.out, s, progress=not args.no_progress)
    for r in result['claims']:
        print(f"[{r['agree']:>3}] Fig. {r['figure']}: {r['paper']} -- model: {r['model']}")
    print(f"wrote {os.path.join(args.out, 'reproduction.md')} in {result['elapsed_s']:.0f} s")
    return 0


if __name__ == '__main__':
    sys.exit(main())
