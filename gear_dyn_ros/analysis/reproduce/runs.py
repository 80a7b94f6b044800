"""The runs of a reproduction: every bifurcation sweep and single-point run, their figures
and data files, and the one entry point :func:`reproduce` that writes the whole result."""

from __future__ import annotations

import json
import os
import time
from typing import Any, Dict, List, Optional

import numpy as np

from ...model.params import GearParams
from ..explore.sweep import decide_result, refine_exponents, SweepResult, sweep
from ..plots import figures
from ..run.analyze import analyze_direct, public
from .claims import evaluate
from .measures import _grid
from .report import _json_default, _summary, markdown
from .settings import FULL, PAPER_BASE, POINTS, Points, Settings, Sweeps, W_RANGE, ZOOMS


def _sweep(base: GearParams, values: np.ndarray, s: Settings, progress: bool,
           direction: str = 'up', label: str = '') -> SweepResult:
    if progress:
        print(f'[reproduce] sweep {label} ({values.size} points, {direction})', flush=True)
    res = sweep(base, 'omega_h', values, s.transient, s.record, direction=direction,
                lyapunov=True, progress=progress)
    n = refine_exponents(res, base, s.refine_periods)
    if progress:
        print(f'[reproduce]   exponent refined over {s.refine_periods} periods at {n} '
              f'nonperiodic points', flush=True)
    if s.decide:
        decide_result(res, base, s.decide)
        if progress:
            print(f"[reproduce]   {res.config['decided']['undecided']} points undecided after "
                  f'up to {s.decide} doublings', flush=True)
    return res


def _run_sweeps(base: GearParams, s: Settings, progress: bool) -> Sweeps:
    """Every bifurcation sweep of Figs 2, 6 and 11 (zooms only with their own step)."""
    w = _grid(*W_RANGE, s.step)
    sweeps: Sweeps = {}
    sweeps['fig02_up'] = _sweep(base, w, s, progress, 'up', 'Fig. 2 (omega_h, up)')
    sweeps['fig02_down'] = _sweep(base, w, s, progress, 'down', 'Fig. 2 (omega_h, down)')
    for z in (0.01, 0.04, 0.12):
        sweeps[f'fig06_zeta{z:g}'] = _sweep(base.with_changes(zeta=z), w, s, progress, 'up',
                                            f'Fig. 6 zeta = {z:g}')
    for b in (10, 80, 120):
        sweeps[f'fig11_b{b}um'] = _sweep(base.with_changes(half_backlash=b * 1e-6), w, s,
                                         progress, 'up', f'Fig. 11 b = {b} um')
    if s.zoom_step:
        for key, rng in ZOOMS.items():
            sweeps[f'fig02{key}_zoom'] = _sweep(base, _grid(*rng, s.zoom_step), s, progress,
                                                'up', f'Fig. 2({key}) zoom')
    return sweeps


def _save_sweeps(sweeps: Sweeps, data_dir: str) -> None:
    for name, res in sweeps.items():
        res.save_npz(os.path.join(data_dir, f'{name}.npz'))
        res.save_csv(os.path.join(data_dir, f'{name}_points.csv'),
                     os.path.join(data_dir, f'{name}_classes.csv'))


def _sweep_figures(sweeps: Sweeps, fig_dir: str) -> List[str]:
    """Figs 2(a) up and down, the zooms 2(b), 2(c), and the comparisons 6 and 11."""
    f2 = sweeps['fig02_up']
    zoom = {key: sweeps.get(f'fig02{key}_zoom', f2) for key in ZOOMS}
    return [
        figures.bifurcation_figure(f2, os.path.join(fig_dir, 'fig02a_bifurcation.png'),
                                   'Fig. 2(a): omega_h = 0.2-2.3 (up sweep, continuation)'),
        figures.bifurcation_figure(sweeps['fig02_down'],
                                   os.path.join(fig_dir, 'fig02a_bifurcation_down.png'),
                                   'Fig. 2(a), swept down (continuation)'),
        figures.bifurcation_figure(zoom['b'], os.path.join(fig_dir, 'fig02b_zoom.png'),
                                   'Fig. 2(b): omega_h = 0.65-1.2', xlim=ZOOMS['b']),
        figures.bifurcation_figure(zoom['c'], os.path.join(fig_dir, 'fig02c_zoom.png'),
                                   'Fig. 2(c): omega_h = 1.4-2.15', xlim=ZOOMS['c']),
        figures.comparison_figure(
            [(f'({c}) zeta = {z:g}', sweeps[f'fig06_zeta{z:g}'])
             for c, z in zip('abc', (0.01, 0.04, 0.12))],
            os.path.join(fig_dir, 'fig06_zeta.png'), 'Fig. 6: bifurcation diagrams vs zeta'),
        figures.comparison_figure(
            [(f'({c}) b = {b} um', sweeps[f'fig11_b{b}um'])
             for c, b in zip('abc', (10, 80, 120))],
            os.path.join(fig_dir, 'fig11_backlash.png'),
            'Fig. 11: bifurcation diagrams vs backlash'),
    ]


def _run_points(base: GearParams, s: Settings, progress: bool, fig_dir: Optional[str] = None,
                data_dir: Optional[str] = None, figs: Optional[List[str]] = None) -> Points:
    """The single-point runs of :data:`POINTS`, each with its figure and JSON report (none
    without ``fig_dir``: the scorecard alone)."""
    points: Points = {}
    for key, label, changes, paper in POINTS:
        if progress:
            print(f'[reproduce] {key}: {label}', flush=True)
        rep = analyze_direct(base.with_changes(**changes), s.point_periods,
                             transient_periods=s.point_transient,
                             lyapunov_periods=s.lyapunov_periods)
        points[key] = rep
        if fig_dir is None or data_dir is None or figs is None:
            continue
        figs.append(figures.response_figure(rep, os.path.join(fig_dir, f'{key}_response.png'),
                                            f'Fig. {int(key[3:])}: {label} (paper: {paper})'))
        with open(os.path.join(data_dir, f'{key}_analysis.json'), 'w', encoding='utf-8') as f:
            json.dump(public(rep), f, indent=1, default=_json_default)
    return points


def scorecard(reading: Dict[str, Any], settings: Settings = FULL,
              progress: bool = False) -> List[dict]:
    """The claims rows of one reading of the printed equations (no figures, no files).

    The runs and checks are those of :func:`reproduce`, so the default reading's rows are
    its rows.
    """
    base = GearParams().with_changes(**PAPER_BASE, **reading)
    sweeps = _run_sweeps(base, settings, progress)
    return evaluate(sweeps, _run_points(base, settings, progress))


def reproduce(out_dir: str = 'reproduction', settings: Settings = FULL,
              progress: bool = True) -> Dict[str, Any]:
    """Run everything, write figures, data, ``reproduction.md`` and ``reproduction.json``."""
    t_start = time.monotonic()
    fig_dir = os.path.join(out_dir, 'figures')
    data_dir = os.path.join(out_dir, 'data')
    os.makedirs(fig_dir, exist_ok=True)
    os.makedirs(data_dir, exist_ok=True)
    base = GearParams().with_changes(**PAPER_BASE)
    sweeps = _run_sweeps(base, settings, progress)
    _save_sweeps(sweeps, data_dir)
    figs = _sweep_figures(sweeps, fig_dir)
    points = _run_points(base, settings, progress, fig_dir, data_dir, figs)
    result = {
        'settings': settings.__dict__, 'base_parameters': base.to_dict(),
        'claims': evaluate(sweeps, points),
        'sweep_summary': {k: _summary(v) for k, v in sweeps.items()},
        'figures': [os.path.relpath(f, out_dir) for f in figs],
        'elapsed_s': time.monotonic() - t_start,
    }
    with open(os.path.join(out_dir, 'reproduction.json'), 'w', encoding='utf-8') as f:
        json.dump(result, f, indent=1, default=_json_default)
    with open(os.path.join(out_dir, 'reproduction.md'), 'w', encoding='utf-8') as f:
        f.write(markdown(result))
    return result
