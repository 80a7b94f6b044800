"""``analyze`` options of the NVH part (analysis/nvh/report.py), kept out of analyze.py."""

from __future__ import annotations

import argparse
import os
from typing import Any, Callable, Dict, Optional, Union


def add_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument('--scenario', default=None,
                    help='scenario YAML for a --direct run (a path or a shipped name such as '
                    'run_up.yaml): the NVH part only, with a Campbell diagram for a run-up')
    ap.add_argument('--nvh-duration', type=float, default=0.5,
                    help='s of simulation time of the --direct NVH run (default 0.5; with '
                    '--scenario: its duration)')
    ap.add_argument('--nvh-only', action='store_true',
                    help='skip the per-segment analysis (a run-up recording has a segment per '
                    'omega_h update)')
    ap.add_argument('--envelope-band', default=None, metavar='LO:HI',
                    help='band [Hz] of the envelope analysis (e.g. 8000:14000); default: the '
                    'fast kurtogram\'s most impulsive band above 1 kHz')
    ap.add_argument('--nvh-signal', choices=('daq', 'samples'), default='daq',
                    help='what the NVH part of a recording reads: the anti-aliased ~/daq '
                    'housing channels (default) or the full-rate ~/samples body '
                    'accelerations; the other when only it was recorded')
    ap.add_argument('--no-nvh', action='store_true',
                    help='skip order tracking, TSA, condition indicators and Campbell diagram')


def run(args: argparse.Namespace, params: Callable[[argparse.Namespace], Any], out: str,
        stem: str) -> Union[None, str, Dict[str, Any]]:
    """The NVH report (JSON-ready), None when not wanted, ``{'skipped': reason}`` when the
    input cannot give it, or a one-line reason to fail with when it was all that was asked."""
    from ..analysis.nvh import report as nvh_report
    from ..recording.reader import McapReadError
    if args.no_nvh:
        return None
    os.makedirs(out, exist_ok=True)
    band = None
    if args.envelope_band is not None:
        from ..analysis.nvh.envelope import parse_band
        try:
            band = parse_band(args.envelope_band)
        except ValueError as exc:
            return str(exc)
    try:
        if args.direct:
            scenario = _scenario(args.scenario, params(args))
            duration = None if scenario is not None else args.nvh_duration
            inp = nvh_report.simulate(params(args), duration,
                                      sample_rate=args.sample_rate or 51200.0,
                                      scenario=scenario)
        else:
            inp = nvh_report.from_recording(args.run, prefer=args.nvh_signal)
        report = nvh_report.nvh_analysis(inp, out, stem, envelope_band=band)
    except (OSError, ValueError, KeyError, IndexError, TypeError, McapReadError) as exc:
        if args.nvh_only or (args.direct and args.scenario):
            return f'NVH analysis: {exc}'
        # e.g. a recording from before the shaft angles were streamed: the rest stands
        print(f'NVH part skipped: {exc}')
        return {'skipped': str(exc)}
    shafts = report['shafts']
    for name, s in shafts.items():
        ind = s.get('indicators')
        if ind:
            print(f"{name}: {s['revolutions']} revolutions, RMS {ind['rms']:.4g} m/s^2, "
                  f"FM0 {ind['fm0']:.3g}, FM4 {ind['fm4']:.3g}, NA4 {ind['na4']:.3g}, "
                  f"M6A {ind['m6a']:.3g}, SLF {ind['sideband_level_factor']:.3g}")
    _print_envelope(report.get('envelope'), out)
    if report['run_up'] and 'campbell_png' in report['run_up']:
        print(f"run-up omega_h {report['omega_h_min']:g} -> {report['omega_h_max']:g}: "
              f"{os.path.join(out, report['run_up']['campbell_png'])}")
    return nvh_report.public(report)


def _scenario(name: Optional[str], params: Any) -> Any:
    if not name:
        return None
    from ..scenario.files import resolve
    from ..scenario.format import Scenario
    return Scenario.load(resolve(name), params)


def _print_envelope(env: Optional[Dict[str, Any]], out: str) -> None:
    """One line per bearing: its diagnosis, the strongest line, the ground truth."""
    if not env:
        return
    for shaft, b in env['bearings'].items():
        diag = b['diagnosis']
        line = ''
        if diag != 'healthy':
            d = b['defects'][diag]
            name = {'outer': 'BPFO', 'inner': 'BPFI', 'element': '2xBSF', 'cage': 'FTF'}[diag]
            line = (f" at {name} {d['frequency_hz']:.1f} Hz, {len(d['harmonics'])} harmonics "
                    f"searched, first {d['harmonics'][0]['snr_db']:.1f} dB over background")
        truth = ', '.join(f'{k} {v:g}' for k, v in b['ground_truth'].items()) or 'none'
        print(f"{shaft} bearing ({b['channel']}, band {b['band_hz'][0]:.0f}-"
              f"{b['band_hz'][1]:.0f} Hz): {diag} defect{line}; ground truth: {truth}"
              if diag != 'healthy' else
              f"{shaft} bearing ({b['channel']}): no defect line found; ground truth: {truth}")
    if 'envelope_png' in env:
        print(f"envelope spectra: {os.path.join(out, env['envelope_png'])}")
