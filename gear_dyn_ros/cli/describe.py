"""``describe``: print the derived quantities of a parameter file, to check against the paper.
"""

from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from .common import add_params_args, exits_2, load_params, params_path, Parser


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog='describe', description='Print the derived quantities of a parameter '
                'file (the model the node would run), to check against the paper.')
    add_params_args(ap)
    return ap


@exits_2('describe')
def main(argv: Optional[Sequence[str]] = None) -> int:
    from ..model.derived import describe
    args = build_parser().parse_args(argv)
    params = load_params(args)      # a bad file or value: one line and exit 2 (exits_2)
    print(f'# parameters from {params_path(args)}')
    print(describe(params))
    return 0


if __name__ == '__main__':
    sys.exit(main())
