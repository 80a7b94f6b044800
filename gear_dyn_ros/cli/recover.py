"""``recover``: rewrite a truncated or damaged MCAP recording into a complete, indexed file.

Exit codes: 0 when the messages were saved, 1 when the input holds nothing recoverable (the
report says why, on stderr), 2 on bad arguments, 130 when interrupted (nothing written).
"""

from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from .common import exits_2, Parser


def build_parser() -> argparse.ArgumentParser:
    from ..recording.recover import COMPRESSIONS
    ap = Parser(prog='recover', description='Rewrite a truncated/damaged MCAP recording into a '
                'complete, indexed file and report how many messages were saved.')
    ap.add_argument('input', help='the broken .mcap file')
    ap.add_argument('-o', '--output', help='output file (default: INPUT.recovered.mcap)')
    ap.add_argument('--compression', default='zstd', choices=tuple(COMPRESSIONS),
                    help='chunk compression of the output (default zstd)')
    ap.add_argument('-f', '--force', action='store_true', help='overwrite the output')
    return ap


@exits_2('recover')
def main(argv: Optional[Sequence[str]] = None) -> int:
    from ..recording.recover import recover
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        report = recover(args.input, args.output, args.compression, overwrite=args.force)
    except KeyboardInterrupt:
        print(f'recover: {args.input}: interrupted; nothing written', file=sys.stderr)
        return 130
    print(report.summary(), file=sys.stdout if report.ok else sys.stderr)
    return 0 if report.ok else 1


if __name__ == '__main__':
    sys.exit(main())
