"""Command-line entry points: ``analyze``, ``bifurcation`` and ``reproduce``."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import List, Optional

import numpy as np

from ..model.params_file import default_params_file, load_gear_params
from ..recording.reader import (DAQ_TOPIC, EVENTS_TOPIC, IMPACTS_TOPIC, McapReadError,
                                PARAMETER_EVENTS, POINCARE_TOPIC, RunReader, SAMPLES_TOPIC)


def _params(args: argparse.Namespace):
    return load_gear_params(args.params_file or default_params_file(), overrides=args.set)


def _add_param_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument('--params-file', default=None,
                    help='ROS parameter YAML (default: the installed config/gear_params.yaml)')
    ap.add_argument('-p', '--set', action='append', default=[], metavar='NAME:=VALUE',
                    help='override a parameter (SI units), e.g. -p omega_h:=1.6')


def _summary_line(rep: dict) -> str:
    c = rep['classification']
    seg = rep['segment']
    return (f"[{seg['t_start_s']:.4f} s, {seg['t_end_s']:.4f} s] omega_h = "
            f"{rep['parameters']['omega_h']:g}: {c['motion']}; largest Lyapunov exponent "
            f"{c['lyapunov_per_mesh_period']:+.4f} +- {c['lyapunov_stderr']:.4f} per mesh "
            f"period; {c['impact_regime']}")


_ANALYZED_TOPICS = (SAMPLES_TOPIC, POINCARE_TOPIC, IMPACTS_TOPIC, PARAMETER_EVENTS, DAQ_TOPIC,
                    EVENTS_TOPIC)


def _unreadable_recording(path: str) -> Optional[str]:
    """Why ``path`` cannot be analysed (one line), or None when it is a readable ROS 2 run."""
    if not os.path.exists(path):
        return f'{path}: no such file'
    if os.path.isdir(path):
        return f'{path}: is a directory, not an MCAP recording'
    try:
        with RunReader(path) as run:
            run.require_ros2([t for t in _ANALYZED_TOPICS if t in run.topics])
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


def analyze_main(argv: Optional[List[str]] = None) -> int:
    """Analyse a recorded run (per segment of constant parameters) or a direct run."""
    # matplotlib (figures, report) only once there is something to draw: a bad file gets its
    # one line without the ~0.4 s of importing it.
    from . import nvh_options as nvh_cli
    from ..analysis.run.analyze import analyze_direct, analyze_recording, public
    ap = argparse.ArgumentParser(
        prog='analyze', description='Poincare map, spectrum, phase portrait, impacts and '
        'motion class (with the largest Lyapunov exponent) of a recorded MCAP run, per '
        'segment of constant parameters; or of a direct simulator run with --direct.')
    ap.add_argument('run', nargs='?', help='recorded run (.mcap)')
    ap.add_argument('--direct', action='store_true',
                    help='simulate instead of reading a recording (parameters from '
                    '--params-file / -p)')
    ap.add_argument('--periods', type=int, default=600,
                    help='mesh periods of a --direct run (default 600)')
    ap.add_argument('--sample-rate', type=float, default=None,
                    help='sample rate of a --direct run [Hz] (default 64 per mesh period)')
    _add_param_args(ap)
    ap.add_argument('--transient', type=int, default=300,
                    help='mesh periods discarded at the start of each segment (default 300)')
    ap.add_argument('--lyapunov-periods', type=int, default=1000,
                    help='renormalisation periods of the exponent (0: skip; default 1000)')
    ap.add_argument('--out', default=None,
                    help='output folder for PNG + JSON (default: <run>_analysis/ or '
                    './analysis/)')
    nvh_cli.add_args(ap)
    args = ap.parse_args(argv)
    if not args.run and not args.direct:
        ap.error('give a recording or --direct')
    kw = dict(transient_periods=args.transient, lyapunov_periods=args.lyapunov_periods)
    if args.nvh_only or (args.direct and args.scenario):
        reports = []        # parameters vary (or not wanted): the NVH part only
        stem = 'direct' if args.direct else os.path.splitext(os.path.basename(args.run))[0]
        out = args.out or ('analysis' if args.direct else
                           os.path.splitext(args.run)[0] + '_analysis')
    elif args.direct:
        reports = [analyze_direct(_params(args), args.periods, args.sample_rate, **kw)]
        stem = 'direct'
        out = args.out or 'analysis'
    else:
        # Every bad file gets one line and exit 2; the input is only ever opened for reading.
        why = _unreadable_recording(args.run)
        if why is None:
            try:
                reports = analyze_recording(args.run, **kw)
            except McapReadError as exc:
                why = str(exc)
            except (OSError, ValueError, TypeError, KeyError) as exc:
                why = f'{args.run}: recording holds values the analysis cannot use: {exc}'
            else:
                if not reports:
                    why = f'{args.run}: no samples inside any segment: nothing to analyse'
        if why is not None:
            print(f'analyze: {why}', file=sys.stderr)
            return 2
        stem = os.path.splitext(os.path.basename(args.run))[0]
        out = args.out or os.path.splitext(args.run)[0] + '_analysis'
    from ..analysis.plots import figures
    from ..analysis.reproduce import _json_default
    os.makedirs(out, exist_ok=True)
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
    nvh = nvh_cli.run(args, _params, out, stem)
    if isinstance(nvh, str):
        print(f'analyze: {nvh}', file=sys.stderr)
        return 2
    path = os.path.join(out, f'{stem}_analysis.json')
    with open(path, 'w', encoding='utf-8') as f:
        json.dump({'segments': [public(r) for r in reports], 'nvh': nvh}, f, indent=1,
                  default=_json_default)
    print(f'wrote {path} and {len(files)} figure(s) in {out}')
    return 0


def bifurcation_main(argv: Optional[List[str]] = None) -> int:
    """Sweep one parameter, draw the bifurcation diagram, write points and classes."""
    from ..analysis.plots import figures
    from ..analysis.explore.sweep import sweep
    ap = argparse.ArgumentParser(
        prog='bifurcation', description='Bifurcation diagram: Poincare-section D = delta/b_c '
        'against one swept parameter; continuation segments run as lanes of the SIMD kernel, '
        'numba-parallel over blocks of lanes.')
    ap.add_argument('--param', default='omega_h',
                    help='omega_h, zeta, f_m, lambda_e, epsilon, half_backlash [m], '
                    'load_coefficient (f = f_m/lambda), ... (default omega_h)')
    ap.add_argument('--start', type=float, default=0.2)
    ap.add_argument('--stop', type=float, default=2.3)
    ap.add_argument('--step', type=float, default=0.001)
    _add_param_args(ap)
    ap.add_argument('--transient', type=int, default=300, help='mesh periods per point')
    ap.add_argument('--record', type=int, default=100, help='section points per point')
    ap.add_argument('--fresh', action='store_true',
                    help='start every point from static equilibrium (no continuation)')
    ap.add_argument('--down', action='store_true', help='sweep from --stop down to --start')
    ap.add_argument('--segments', type=int, default=None,
                    help='independent continuation segments, one SIMD lane each (default: '
                    '32 per numba thread, at least 16 points each)')
    ap.add_argument('--overlap', type=int, default=0,
                    help='warm-up points before each segment start (default 0)')
    ap.add_argument('--threads', type=int, default=None, help='numba threads')
    ap.add_argument('--serial', action='store_true', help='no prange (same results)')
    ap.add_argument('--lyapunov', action='store_true',
                    help='largest exponent per point (chaotic vs quasi-periodic; +25 %% time)')
    ap.add_argument('--format', choices=('npz', 'csv', 'both'), default='both')
    ap.add_argument('--out', default='bifurcation', help='output folder (default ./bifurcation)')
    ap.add_argument('--name', default=None, help='file prefix (default: <param>_sweep)')
    ap.add_argument('--resume', action='store_true',
                    help='continue an interrupted sweep from its checkpoint')
    ap.add_argument('--no-progress', action='store_true')
    ap.add_argument('--workers', type=int, default=None,
                    help='run as tiles on an embedded Dask cluster of this many worker '
                    'processes on 127.0.0.1 (one tile of 8 segments per core; same numbers)')
    ap.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='run as tiles on this running Dask scheduler')
    ap.add_argument('--timeout', type=float, default=10.0,
                    help='seconds to wait for the scheduler (default 10)')
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        ap.error('--workers must be >= 1')
    if args.threads:
        import numba
        numba.set_num_threads(args.threads)
    if not (args.step > 0 and math.isfinite(args.start) and math.isfinite(args.stop)):
        ap.error('need finite --start/--stop and --step > 0')
    n = int(round(abs(args.stop - args.start) / args.step)) + 1
    values = min(args.start, args.stop) + args.step * np.arange(n)
    try:
        base = _params(args)
    except ValueError as exc:
        ap.error(str(exc))
    os.makedirs(args.out, exist_ok=True)
    prefix = os.path.join(args.out, args.name or f'{args.param}_sweep')
    ckpt = prefix + '.checkpoint.npz'
    kw = dict(mode='fresh' if args.fresh else 'continuation',
              direction='down' if args.down else 'up', segments=args.segments,
              overlap=args.overlap, lyapunov=args.lyapunov)
    try:
        if args.workers is not None or args.scheduler:
            res = _bifurcation_on_dask(args, base, values, prefix + '_tiles', kw)
            if res is None:
                return 2
        else:
            res = sweep(base, args.param, values, args.transient, args.record,
                        parallel=not args.serial, checkpoint=ckpt, resume=args.resume,
                        progress=not args.no_progress, **kw)
    except KeyboardInterrupt:
        where = (f'finished tiles are in {prefix}_tiles' if args.workers or args.scheduler
                 else f'state saved in {ckpt}')
        print(f'\ninterrupted: {where}; rerun the same command with --resume', file=sys.stderr)
        return 130
    except ValueError as exc:
        print(f'bifurcation: {exc}', file=sys.stderr)
        return 2
    if args.format in ('npz', 'both'):
        res.save_npz(prefix + '.npz')
    if args.format in ('csv', 'both'):
        res.save_csv(prefix + '_points.csv', prefix + '_classes.csv')
    title = (f"{args.param} sweep ({'fresh starts' if args.fresh else 'continuation'}, "
             f"{'down' if args.down else 'up'}), {args.transient}+{args.record} periods")
    figures.bifurcation_figure(res, prefix + '.png', title)
    counts = {}
    for lab in res.labels:
        counts[lab] = counts.get(lab, 0) + 1
    print(f'{values.size} points in {res.elapsed_s:.1f} s; classes: '
          + ', '.join(f'{k}: {v}' for k, v in sorted(counts.items(), key=lambda kv: -kv[1])))
    print(f'wrote {prefix}.png and the points/classes next to it')
    return 0


def _bifurcation_on_dask(args: argparse.Namespace, base, values: np.ndarray, tiles_dir: str,
                         kw: dict):
    """The sweep as tiles on Dask (atlas_dask's cluster); None after a one-line error."""
    from ..analysis.explore.tiles import connect, SchedulerUnreachable
    from ..analysis.explore.sweep import point_params, Progress
    from ..analysis.explore.sweep_dask import sweep_on_dask
    for v in (values[0], values[-1]):       # bad input: an error before the cluster starts
        point_params(base, args.param, float(v))
    try:
        client, cluster = connect(args.scheduler, args.workers or 2, False, args.timeout)
    except SchedulerUnreachable as exc:
        print(f'bifurcation: {exc}', file=sys.stderr)
        return None
    bar = Progress(values.size, f'sweep {args.param}', enabled=not args.no_progress,
                   unit='points')
    try:
        return sweep_on_dask(client, base, args.param, values, args.transient, args.record,
                             tiles_dir=tiles_dir, resume=args.resume,
                             on_points=lambda done, start: bar.update(done, start), **kw)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def reproduce_main(argv: Optional[List[str]] = None) -> int:
    """Regenerate the paper's Figures 2-15 and the claims table."""
    from ..analysis.reproduce import reproduce, settings_for
    ap = argparse.ArgumentParser(
        prog='reproduce', description="Rerun the paper's Section 3 with its parameter values "
        'and compare every claim with this model (figures, data, reproduction.md/json).')
    ap.add_argument('--out', default='reproduction', help='output folder (default ./reproduction)')
    ap.add_argument('--quick', action='store_true', help='coarse grids (a minute or less)')
    ap.add_argument('--step', type=float, default=None, help='omega_h step of the sweeps')
    ap.add_argument('--transient', type=int, default=None)
    ap.add_argument('--record', type=int, default=None)
    ap.add_argument('--no-progress', action='store_true')
    args = ap.parse_args(argv)
    s = settings_for(args.quick, step=args.step, transient=args.transient, record=args.record)
    result = reproduce(args.out, s, progress=not args.no_progress)
    for r in result['claims']:
        print(f"[{r['agree']:>3}] Fig. {r['figure']}: {r['paper']} -- model: {r['model']}")
    print(f"wrote {os.path.join(args.out, 'reproduction.md')} in {result['elapsed_s']:.0f} s")
    return 0
