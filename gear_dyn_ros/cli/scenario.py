"""``scenario``: run a scenario file offline on the Simulator and save the samples (.npz).

The samples and the schedule (``t, raw, acc, schedule_<name>``) are those of
:func:`gear_dyn_ros.scenario.offline.run_scenario`.  Exit code 1 when the run diverged.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Optional, Sequence

from .common import exits_2, float_in, Parser, writable_dir


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog='scenario', description='Run a scenario file offline and save the samples '
                'to an .npz (t, raw, acc, schedule).')
    ap.add_argument('scenario', help='scenario YAML file')
    ap.add_argument('-o', '--output', help='.npz file to write')
    ap.add_argument('--duration', type=float_in(0.0, lo_open=True),
                    help='s of simulation time (default: the file)')
    ap.add_argument('--sample-rate', type=float_in(0.0, lo_open=True), default=51200.0,
                    help='[Hz]')
    return ap


@exits_2('scenario')
def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run a scenario file offline and save the samples to an .npz (t, raw, acc, schedule)."""
    import numpy as np
    from ..scenario.format import Scenario
    from ..scenario.offline import run_scenario
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        scenario = Scenario.load(args.scenario)
    except ValueError as e:         # ScenarioError, undecodable text
        ap.error(str(e))            # the file is an argument: refused like one (SystemExit 2)
    if args.output:
        writable_dir(os.path.dirname(args.output) or '.', '-o')
    run = run_scenario(scenario, duration=args.duration, sample_rate=args.sample_rate)
    t = run.t
    print(f'{scenario.name or args.scenario}: {t.size} samples over '
          f'{t[-1] - t[0] if t.size else 0.0:.4g} s, {len(run.applied)} change sets'
          + (', DIVERGED' if run.diverged else ''))
    if args.output:
        sched = scenario.schedule(t - run.t_offset)
        np.savez(args.output, t=t, raw=run.raw, acc=run.acc,
                 **{f'schedule_{k}': v for k, v in sched.items()})
    return 1 if run.diverged else 0


if __name__ == '__main__':
    sys.exit(main())
