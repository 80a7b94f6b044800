"""``analyze``: Poincare map, spectrum, impacts and motion class of a recording or a direct run.

Every bad input gets one line and exit 2 before any work starts where it can be told (an
unreadable recording, a parameter out of range, a direct run too long for the memory, an
unwritable ``--out``); the input file is only ever opened for reading.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, List, Optional, Sequence, Tuple, Union

from . import nvh_options
from .common import (add_params_args, exits_2, fail, float_in, int_in, load_params, Parser,
                     writable_dir)

# The assembled arrays of a direct run per sample: the kernel's 24-column row, positions and
# velocities (7 + 7), time, four more columns, twice over while they are concatenated.
DIRECT_BYTES_PER_SAMPLE = 2 * 8 * (24 + 7 + 7 + 5)
MAX_MEMORY_FRACTION = 0.5


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(
        prog='analyze', description='Poincare map, spectrum, phase portrait, impacts and '
        'motion class (with the largest Lyapunov exponent) of a recorded MCAP run, per '
        'segment of constant parameters; or of a direct simulator run with --direct.')
    ap.add_argument('run', nargs='?', help='recorded run (.mcap)')
    ap.add_argument('--direct', action='store_true',
                    help='simulate instead of reading a recording (parameters from '
                    '--params-file / -p)')
    ap.add_argument('--periods', type=int_in(1), default=600,
                    help='mesh periods of a --direct run (default 600)')
    ap.add_argument('--sample-rate', type=float_in(0.0, lo_open=True), default=None,
                    help='sample rate of a --direct run [Hz] (default 64 per mesh period)')
    add_params_args(ap)
    ap.add_argument('--transient', type=int_in(0), default=300,
                    help='mesh periods discarded at the start of each segment (default 300)')
    ap.add_argument('--lyapunov-periods', type=int_in(0), default=1000,
                    help='renormalisation periods of the exponent (0: skip; default 1000)')
    ap.add_argument('--decide', type=int_in(0), default=3, metavar='N',
                    help='rerun an exponent that cannot decide the class over 2x, 4x, ... its '
                    'periods, up to N doublings, then call the run undecided (0: no reruns, '
                    'the plain classification; default 3)')
    ap.add_argument('--out', default=None,
                    help='output folder for PNG + JSON (default: <run>_analysis/ or '
                    './analysis/)')
    nvh_options.add_args(ap)
    return ap


def _summary_line(rep: dict) -> str:
    c = rep['classification']
    seg = rep['segment']
    return (f"[{seg['t_start_s']:.4f} s, {seg['t_end_s']:.4f} s] omega_h = "
            f"{rep['parameters']['omega_h']:g}: {c['motion']}; largest Lyapunov exponent "
            f"{c['lyapunov_per_mesh_period']:+.4f} +- {c['lyapunov_stderr']:.4f} per mesh "
            f"period; {c['impact_regime']}"
            + (f" ({c['decision']['reason']})" if not c.get('decision', {}).get('decided', True)
               else ''))


def _analyzed_topics() -> Tuple[str, ...]:
    from ..recording.reader import (DAQ_TOPIC, EVENTS_TOPIC, IMPACTS_TOPIC, PARAMETER_EVENTS,
                                    POINCARE_TOPIC, SAMPLES_TOPIC)
    return (SAMPLES_TOPIC, POINCARE_TOPIC, IMPACTS_TOPIC, PARAMETER_EVENTS, DAQ_TOPIC,
            EVENTS_TOPIC)


def _unreadable_recording(path: str) -> Optional[str]:
    """Why ``path`` cannot be analysed (one line), or None when it is a readable ROS 2 run."""
    from ..recording.reader import (DAQ_TOPIC, McapReadError, POINCARE_TOPIC, RunReader,
                                    SAMPLES_TOPIC)
    if not os.path.exists(path):
        return f'{path}: no such file'
    if os.path.isdir(path):
        return f'{path}: is a directory, not an MCAP recording'
    try:
        with RunReader(path) as run:
            run.require_ros2([t for t in _analyzed_topics() if t in run.topics])
            # a compact recording (record_topics compact) has section points, no samples
            needed = SAMPLES_TOPIC if SAMPLES_TOPIC in run.topics else POINCARE_TOPIC
            if needed not in run.topics and DAQ_TOPIC in run.topics:
                return (f'{path}: no {SAMPLES_TOPIC} or {POINCARE_TOPIC} channel, so no '
                        f'motion to classify (record_topics compact or lossless has them)')
            if needed not in run.topics:
                return (f'{path}: no {SAMPLES_TOPIC} or {POINCARE_TOPIC} channel: not a '
                        f'gear_dyn recording (profile {run.profile!r}, topics: '
                        f'{", ".join(sorted(run.topics))})')
            if run.count(needed) == 0:
                return f'{path}: no messages on {needed}: nothing to analyse'
    except McapReadError as exc:
        return str(exc)
    return None


def _direct_too_big(args: argparse.Namespace, params: Any) -> Optional[str]:
    """Why a --direct run of this length cannot fit in the memory (one line), or None."""
    from ..analysis.explore.atlas import available_memory
    from ..model.derived import derive
    d = derive(params)
    fs = args.sample_rate or 64.0 * d.mesh_frequency_hz
    samples = float(args.periods) * d.mesh_period * fs
    if args.nvh_only or args.no_nvh:
        nvh = 0.0
    else:
        nvh = args.nvh_duration * (args.sample_rate or 51200.0)
    need = max(samples, nvh) * DIRECT_BYTES_PER_SAMPLE
    free = available_memory()
    if need <= MAX_MEMORY_FRACTION * free:
        return None
    return (f'a direct run of {args.periods} mesh periods at {fs:g} Hz ({samples:.3g} samples'
            + (f', NVH part {nvh:.3g}' if nvh else '') + f') needs about {need / 2**30:.1f} GiB, '
            f'{free / 2**30:.1f} GiB are free: use fewer --periods, a lower --sample-rate or '
            f'a shorter --nvh-duration')


def _names(args: argparse.Namespace) -> Tuple[str, str]:
    """(file stem, output folder) of the results."""
    if args.direct:
        return 'direct', args.out or 'analysis'
    stem = os.path.splitext(os.path.basename(args.run))[0]
    return stem, args.out or os.path.splitext(args.run)[0] + '_analysis'


def _nvh_only(args: argparse.Namespace) -> bool:
    """Parameters vary (a --direct scenario) or the segments are not wanted: the NVH part."""
    return bool(args.nvh_only or (args.direct and args.scenario))


def _check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> Optional[str]:
    """Everything that can be refused before any work starts (a one-line reason or None)."""
    if not args.run and not args.direct:
        ap.error('give a recording or --direct')
    if args.direct:
        params = load_params(args)          # a parameter out of range: one line (exits_2)
        return None if args.scenario else _direct_too_big(args, params)
    if _nvh_only(args):
        return None                         # the NVH part says itself what it lacks
    return _unreadable_recording(args.run)


def _reports(args: argparse.Namespace) -> Union[List[dict], str]:
    """The per-segment reports, or a one-line reason why there are none."""
    from ..analysis.run.analyze import analyze_direct, analyze_recording
    from ..recording.errors import RecordingError
    kw = dict(transient_periods=args.transient, lyapunov_periods=args.lyapunov_periods,
              decide=args.decide)
    if _nvh_only(args):
        return []
    if args.direct:
        return [analyze_direct(load_params(args), args.periods, args.sample_rate, **kw)]
    try:
        reports = analyze_recording(args.run, **kw)
    except RecordingError as exc:
        return str(exc)
    except (OSError, ValueError, TypeError, KeyError) as exc:
        return f'{args.run}: recording holds values the analysis cannot use: {exc}'
    return reports or f'{args.run}: no samples inside any segment: nothing to analyse'


def _figures(reports: List[dict], out: str, stem: str) -> List[str]:
    """One PNG per segment (its name into the report); prints each segment's summary."""
    # matplotlib only once there is something to draw: a bad file gets its one line
    # without the ~0.4 s of importing it.
    from ..analysis.plots import figures
    files = []
    for k, rep in enumerate(reports):
        png = os.path.join(out, f'{stem}_segment{k}.png')
        if rep.get('recording') == 'compact':
            from ..analysis.plots.compact_figures import compact_figure
            compact_figure(rep, png, f'{stem}, segment {k}')
        else:
            figures.response_figure(rep, png, f'{stem}, segment {k}')
        rep['figure'] = os.path.basename(png)
        files.append(png)
        print(f'segment {k}: ' + _summary_line(rep))
    return files


@exits_2('analyze')
def main(argv: Optional[Sequence[str]] = None) -> int:
    """Analyse a recorded run (per segment of constant parameters) or a direct run."""
    ap = build_parser()
    args = ap.parse_args(argv)
    why = _check(ap, args)
    if why is not None:
        return fail('analyze', why)
    stem, out = _names(args)
    writable_dir(out)
    reports = _reports(args)
    if isinstance(reports, str):
        return fail('analyze', reports)
    files = _figures(reports, out, stem)
    nvh = nvh_options.run(args, load_params, out, stem)
    if isinstance(nvh, str):
        return fail('analyze', nvh)
    from ..analysis.reproduce import _json_default
    from ..analysis.run.analyze import public
    path = os.path.join(out, f'{stem}_analysis.json')
    with open(path, 'w', encoding='utf-8') as f:
        json.dump({'segments': [public(r) for r in reports], 'nvh': nvh}, f, indent=1,
                  default=_json_default)
    print(f'wrote {path} and {len(files)} figure(s) in {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
