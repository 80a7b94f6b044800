"""``describe``: print the derived quantities of a parameter file, to check against the paper."""

import argparse
import sys
from typing import List, Optional

from ..model.derived import describe
from ..model.params_file import default_params_file, load_gear_params


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--params-file', default=None,
                        help='ROS parameter YAML (default: the installed config/gear_params.yaml)')
    parser.add_argument('-p', '--set', action='append', default=[], metavar='NAME:=VALUE',
                        help='override one parameter, e.g. -p omega_h:=1.6')
    args = parser.parse_args(argv)
    path = args.params_file or default_params_file()
    params = load_gear_params(path, overrides=args.set)
    print(f'# parameters from {path}')
    print(describe(params))
    return 0


if __name__ == '__main__':
    sys.exit(main())
