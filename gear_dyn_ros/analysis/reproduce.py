"""``reproduce``: rerun the paper's Section 3 (Figures 2-15) and compare claim by claim.

Every claim of Section 3 is evaluated on this model's own sweeps and runs with the paper's
parameter values; the table says what the paper states, what the model gives, whether the two
agree and on what evidence.  Nothing here feeds back into the model: where the model differs,
the table says so.  The claims are the rows of :data:`CLAIMS`, each with one small check
function of the sweeps and point reports; labels and thresholds come from :mod:`classify`.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
import os
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..model.params import GearParams
from ..dynamics import classify as cl
from .plots import figures
from .run.analyze import analyze_direct, public
from .explore.sweep import refine_exponents, SweepResult, sweep


Sweeps = Dict[str, SweepResult]
Points = Dict[str, Dict[str, Any]]
Verdict = Tuple[str, Optional[bool]]        # what the model gives, does it agree


@dataclass(frozen=True)
class Settings:
    """Resolution of a reproduction run (``quick`` for tests, full for docs/analysis.md)."""

    step: float = 0.001                 # omega_h step of every bifurcation diagram
    transient: int = 300                # mesh periods per sweep point before recording
    record: int = 100                   # recorded section points per sweep point
    point_periods: int = 600            # mesh periods of each single-point run (Figs 3-15)
    point_transient: int = 300
    lyapunov_periods: int = 1000        # renormalisation intervals of a single-point exponent
    zoom_step: Optional[float] = None   # finer step for Figs 2(b), 2(c); None = reuse 2(a)
    refine_periods: int = 400           # exponent of every nonperiodic sweep point, rerun


FULL = Settings()
QUICK = Settings(step=0.05, transient=200, record=50, point_periods=500, point_transient=300,
                 lyapunov_periods=300, refine_periods=200)

# Paper, Section 3.1: b = 40 um, zeta = 0.08, lambda = 0.3, eps = 0.2, f_m = 0.1.
PAPER_BASE = dict(half_backlash=40e-6, zeta=0.08, lambda_e=0.3, epsilon=0.2, f_m=0.1)
W_RANGE = (0.2, 2.3)
ZOOMS = {'b': (0.65, 1.2), 'c': (1.4, 2.15)}      # Figs 2(b), 2(c)

# Single-point runs of Figs 3-5, 7-10, 12-15: key, operating point, changes, what the paper says.
POINTS = (
    ('fig03', 'omega_h = 1', dict(omega_h=1.0), '1T-periodic'),
    ('fig04', 'omega_h = 1.6', dict(omega_h=1.6), 'chaotic'),
    ('fig05', 'omega_h = 1.77', dict(omega_h=1.77), '6T-periodic'),
    ('fig07', 'heavy load f = 2 (lambda = 0.05), omega_h = 1.4',
     dict(omega_h=1.4, lambda_e=0.05), '1T-periodic, no tooth impact'),
    ('fig08', 'light load f = 1/3 (lambda = 0.3), omega_h = 1.4',
     dict(omega_h=1.4, lambda_e=0.3), 'tooth impact, larger spectrum than Fig. 7'),
    ('fig09', 'heavy load f = 2 (lambda = 0.05), omega_h = 1.8',
     dict(omega_h=1.8, lambda_e=0.05), '1T-periodic'),
    ('fig10', 'light load f = 1/3 (lambda = 0.3), omega_h = 1.8',
     dict(omega_h=1.8, lambda_e=0.3), 'chaotic'),
    ('fig12', 'omega_h = 2.23, b = 10 um', dict(omega_h=2.23, half_backlash=10e-6),
     'quasi-periodic'),
    ('fig13', 'omega_h = 2.23, b = 40 um', dict(omega_h=2.23, half_backlash=40e-6),
     'quasi-periodic towards chaos'),
    ('fig14', 'omega_h = 2.23, b = 80 um', dict(omega_h=2.23, half_backlash=80e-6),
     'quasi-periodic towards chaos'),
    ('fig15', 'omega_h = 2.23, b = 120 um', dict(omega_h=2.23, half_backlash=120e-6),
     'chaotic'),
)


def _grid(lo: float, hi: float, step: float) -> np.ndarray:
    n = int(round((hi - lo) / step)) + 1
    return lo + step * np.arange(n)


def _in(res: SweepResult, lo: float, hi: float) -> np.ndarray:
    return (res.values >= lo - 1e-12) & (res.values < hi - 1e-12)


def _frac(res: SweepResult, lo: float, hi: float, pred: Callable[[str], bool]) -> float:
    sel = np.nonzero(_in(res, lo, hi))[0]
    labels = res.labels
    return float(np.mean([pred(labels[i]) for i in sel])) if sel.size else math.nan


def _nonperiodic(label: str) -> bool:
    """Chaotic or quasi-periodic ('unresolved' = negative exponent, no period <= 16T: no)."""
    return label in (cl.CHAOTIC, cl.QUASI_PERIODIC, cl.NONPERIODIC)


def _width(res: SweepResult, label: str = cl.CHAOTIC,
           lo: float = -math.inf, hi: float = math.inf) -> float:
    """Total omega_h extent of the points carrying ``label`` (points x step)."""
    step = float(np.median(np.diff(res.values))) if res.values.size > 1 else 0.0
    labels = res.labels
    return float(sum(step for i, lab in enumerate(labels)
                     if lab == label and lo <= res.values[i] < hi))


def _windows(res: SweepResult, lo: float, hi: float, min_points: int = 3) -> List[dict]:
    """Runs of >= min_points consecutive periodic points inside [lo, hi)."""
    out, run = [], []
    labels = res.labels
    for i in np.nonzero(_in(res, lo, hi))[0]:
        if cl.is_periodic(labels[i]) and (not run or labels[i] == labels[run[-1]]):
            run.append(i)
            continue
        if len(run) >= min_points:
            out.append(run)
        run = [i] if cl.is_periodic(labels[i]) else []
    if len(run) >= min_points:
        out.append(run)
    return [{'class': labels[r[0]], 'from': float(res.values[r[0]]),
             'to': float(res.values[r[-1]]), 'points': len(r)} for r in out]


def _transitions(res: SweepResult, a: str, b: str, max_gap: int = 15) -> List[float]:
    """omega_h where label a gives way to label b (midpoint of the last a and first b).

    Up to ``max_gap`` points of other labels may lie between them: next to a bifurcation the
    convergence is slow and those points are 'unresolved' or look quasi-periodic."""
    labels = res.labels
    out = []
    last_a = None
    for i, lab in enumerate(labels):
        if lab == a:
            last_a = i
        elif lab == b:
            if last_a is not None and i - last_a - 1 <= max_gap:
                out.append(float(0.5 * (res.values[last_a] + res.values[i])))
            last_a = None
    return out


def _mean_d(res: SweepResult) -> np.ndarray:
    with np.errstate(invalid='ignore'):
        return np.nanmean(res.d, axis=1)


def _row(fig: str, claim: str, model: str, agree: Optional[bool], evidence: str) -> dict:
    return {'figure': fig, 'paper': claim, 'model': model,
            'agree': 'yes' if agree else ('no' if agree is not None else 'n/a'),
            'evidence': evidence}


def _fmt_windows(ws: Sequence[dict]) -> str:
    return ', '.join(f"{w['class']} {w['from']:.3f}-{w['to']:.3f}" for w in ws) or 'none'


def _point(p: Dict[str, Any]) -> str:
    c = p['classification']
    return (f"{c['motion']}, lambda = {c['lyapunov_per_mesh_period']:+.4f} +- "
            f"{c['lyapunov_stderr']:.4f} /mesh period; {c['impact_regime']}")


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


def _run_points(base: GearParams, s: Settings, progress: bool, fig_dir: str,
                data_dir: str, figs: List[str]) -> Points:
    """The single-point runs of :data:`POINTS`, each with its figure and JSON report."""
    points: Points = {}
    for key, label, changes, paper in POINTS:
        if progress:
            print(f'[reproduce] {key}: {label}', flush=True)
        rep = analyze_direct(base.with_changes(**changes), s.point_periods,
                             transient_periods=s.point_transient,
                             lyapunov_periods=s.lyapunov_periods)
        points[key] = rep
        figs.append(figures.response_figure(rep, os.path.join(fig_dir, f'{key}_response.png'),
                                            f'Fig. {int(key[3:])}: {label} (paper: {paper})'))
        with open(os.path.join(data_dir, f'{key}_analysis.json'), 'w', encoding='utf-8') as f:
            json.dump(public(rep), f, indent=1, default=_json_default)
    return points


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


def _summary(res: SweepResult) -> Dict[str, Any]:
    labels = res.labels
    counts: Dict[str, int] = {}
    for lab in labels:
        counts[lab] = counts.get(lab, 0) + 1
    return {'points': int(res.values.size), 'classes': counts,
            'chaotic_width': _width(res, cl.CHAOTIC),
            'nonperiodic_width': sum(_width(res, k) for k in
                                     (cl.CHAOTIC, cl.QUASI_PERIODIC, cl.UNRESOLVED)),
            'elapsed_s': res.elapsed_s,
            'config': {k: v for k, v in res.config.items() if k != 'base_params'}}


@dataclass(frozen=True)
class Claim:
    """One claim of Section 3 and the function that checks it on this model's results."""

    figure: str
    paper: str                                  # what the paper states
    evidence: str                               # what the check looks at
    check: Callable[[Sweeps, Points], Verdict]


def _one_t_below_jump(sw: Sweeps, pts: Points) -> Verdict:
    fr = _frac(sw['fig02_up'], 0.2, 0.425, lambda lab: lab == '1T')
    return f'{100 * fr:.0f} % of points in [0.2, 0.425) are 1T', fr >= 0.95


def _jump_at_0425(sw: Sweeps, pts: Points) -> Verdict:
    f2 = sw['fig02_up']
    md = _mean_d(f2)
    sel = np.nonzero(_in(f2, 0.38, 0.47))[0]
    jumps = np.abs(np.diff(md[sel])) if sel.size > 1 else np.zeros(1)
    base_sel = np.nonzero(_in(f2, 0.2, 0.38))[0]
    typical = float(np.median(np.abs(np.diff(md[base_sel])))) if base_sel.size > 2 else 0.0
    jump = float(np.nanmax(jumps)) if jumps.size else 0.0
    at = float(f2.values[sel[int(np.nanargmax(jumps))]]) if sel.size > 1 else math.nan
    hyst = (float(np.nanmax(np.abs(md[sel] - _mean_d(sw['fig02_down'])[sel])))
            if sel.size else 0.0)
    return (f'largest step of mean section D in [0.38, 0.47]: {jump:.3g} b_c at '
            f'omega_h = {at:.3f} (typical step {typical:.2g}); up/down differ by '
            f'up to {hyst:.3g} b_c', jump > max(0.05, 20.0 * typical))


def _two_t_range(sw: Sweeps, pts: Points) -> Verdict:
    f2 = sw['fig02_up']
    fr = _frac(f2, 0.425, 0.8, lambda lab: lab == '2T')
    fr1 = _frac(f2, 0.425, 0.8, lambda lab: lab == '1T')
    return f'{100 * fr:.0f} % 2T, {100 * fr1:.0f} % 1T in [0.425, 0.8)', fr >= 0.5


def _long_one_t_then_chaos(sw: Sweeps, pts: Points) -> Verdict:
    f2 = sw['fig02_up']
    fr = _frac(f2, 0.8, 1.15, lambda lab: lab == '1T')
    onset = [float(f2.values[i]) for i, lab in enumerate(f2.labels)
             if f2.values[i] >= 0.8 and _nonperiodic(lab)]
    first = onset[0] if onset else math.nan
    return (f'{100 * fr:.0f} % 1T in [0.8, 1.15); first nonperiodic point above 0.8 at '
            f'omega_h = {first:.3f}', fr >= 0.8 and 1.1 <= first <= 1.25)


def _nonperiodic_to_1p5(sw: Sweeps, pts: Points) -> Verdict:
    f2 = sw['fig02_up']
    fr = _frac(f2, 1.15, 1.5, _nonperiodic)
    frc = _frac(f2, 1.15, 1.5, lambda lab: lab == cl.CHAOTIC)
    return (f'{100 * fr:.0f} % nonperiodic ({100 * frc:.0f} % chaotic) in [1.15, 1.5)',
            fr >= 0.5)


def _periodic_windows(sw: Sweeps, pts: Points) -> Verdict:
    f2 = sw['fig02_up']
    ws = _windows(f2, 1.5, 2.05)
    return ('periodic windows in [1.5, 2.05): ' + _fmt_windows(ws),
            len(ws) > 0 and _frac(f2, 1.0, 2.0, _nonperiodic) > 0.05)


def _seven_t(sw: Sweeps, pts: Points) -> Verdict:
    f2 = sw['fig02_up']
    lab_c = [lab for i, lab in enumerate(f2.labels) if 1.4 <= f2.values[i] < 2.15]
    n7 = sum(1 for lab in lab_c if lab == '7T')
    nt = sorted({lab for lab in lab_c if cl.is_periodic(lab) and lab not in ('1T', '2T')},
                key=cl.period_of)
    return f'{n7} points 7T; other nT found: {", ".join(nt) or "none"}', n7 >= 3


def _two_t_to_one_t(sw: Sweeps, pts: Points) -> Verdict:
    f2 = sw['fig02_up']
    tr = _transitions(f2, '2T', '1T')
    last = tr[-1] if tr else math.nan
    fr = _frac(f2, last, 2.3, lambda lab: lab == '1T') if tr else math.nan
    return (f'last 2T -> 1T transition at omega_h = {last:.3f}; {100 * fr:.0f} % 1T above it',
            bool(tr) and abs(last - 2.05) <= 0.03 and fr >= 0.9)


def _point_is(key: str, want: str) -> Callable[[Sweeps, Points], Verdict]:
    """Check: the single run ``key`` is classified ``want``."""
    def check(sw: Sweeps, pts: Points) -> Verdict:
        return _point(pts[key]), pts[key]['classification']['motion'] == want
    return check


def _chaos_narrows_with_zeta(sw: Sweeps, pts: Points) -> Verdict:
    widths = {0.01: _width(sw['fig06_zeta0.01']), 0.04: _width(sw['fig06_zeta0.04']),
              0.08: _width(sw['fig02_up']), 0.12: _width(sw['fig06_zeta0.12'])}
    wv = list(widths.values())
    return ('chaotic omega_h extent: ' + ', '.join(f'zeta {z:g}: {v:.3f}'
                                                   for z, v in widths.items()),
            all(a >= b for a, b in zip(wv, wv[1:])) and wv[0] > wv[-1])


def _heavy_1p4_no_impact(sw: Sweeps, pts: Points) -> Verdict:
    heavy = pts['fig07']
    c = heavy['classification']
    sep = heavy['impacts']['max_separation_m']
    return (_point(heavy) + f'; deepest separation {1e6 * sep:.3g} um',
            c['motion'] == '1T-periodic' and c['impact_regime'] == cl.NO_IMPACT)


def _light_1p4_impacts_louder(sw: Sweeps, pts: Points) -> Verdict:
    a_h = max(ln['amplitude'] for ln in pts['fig07']['spectrum']['lines'])
    a_l = max(ln['amplitude'] for ln in pts['fig08']['spectrum']['lines'])
    light = pts['fig08']
    return (_point(light) + f'; largest line {a_l:.3g} vs heavy {a_h:.3g}',
            light['classification']['impact_regime'] != cl.NO_IMPACT and a_l > a_h)


def _chaos_grows_with_backlash(sw: Sweeps, pts: Points) -> Verdict:
    bw = {10: _width(sw['fig11_b10um']), 40: _width(sw['fig02_up']),
          80: _width(sw['fig11_b80um']), 120: _width(sw['fig11_b120um'])}
    bv = list(bw.values())
    return ('chaotic omega_h extent: ' + ', '.join(f'b {b} um: {v:.3f}' for b, v in bw.items()),
            all(a <= b for a, b in zip(bv, bv[1:])) and bv[-1] > bv[0])


def _quasi_to_chaos_with_backlash(sw: Sweeps, pts: Points) -> Verdict:
    seq = [pts[k]['classification']['motion'] for k in ('fig12', 'fig13', 'fig14', 'fig15')]
    return ' -> '.join(seq), seq[0] == cl.QUASI_PERIODIC and seq[-1] == cl.CHAOTIC


_SINGLE_RUN = 'single run: section period + spectrum + largest exponent'
CLAIMS: Tuple[Claim, ...] = (
    Claim('2(a)', '1T-periodic for omega_h < 0.425',
          'Poincare period detection on the up sweep', _one_t_below_jump),
    Claim('2(a)', 'jump phenomenon at omega_h = 0.425',
          'adjacent-point change of mean D; up vs down continuation', _jump_at_0425),
    Claim('2(a)', '2T-periodic motion in omega_h = 0.425-0.8', 'Poincare period detection',
          _two_t_range),
    Claim('2(a)', 'long 1T range, then (transient) chaos after omega_h > 1.15',
          'period detection, exponent per point', _long_one_t_then_chaos),
    Claim('2(a)', 'nonperiodic motion from 1.15 up to omega_h = 1.5',
          'period detection + largest exponent', _nonperiodic_to_1p5),
    Claim('2(a)', 'periodic windows (1T, 2T, nT) inside the chaotic range 1-2',
          '>= 3 consecutive points of one period', _periodic_windows),
    Claim('2(c)', '7T-periodic motion entering nT motion (omega_h 1.4-2.15)',
          'period detection up to 16T', _seven_t),
    Claim('2(a)', '2T becomes 1T at omega_h = 2.05 (1T up to 2.3)',
          'period detection on the up sweep', _two_t_to_one_t),
    Claim('3', 'omega_h = 1: 1T-periodic', _SINGLE_RUN, _point_is('fig03', '1T-periodic')),
    Claim('4', 'omega_h = 1.6: chaotic', _SINGLE_RUN, _point_is('fig04', cl.CHAOTIC)),
    Claim('5', 'omega_h = 1.77: 6T-periodic', _SINGLE_RUN, _point_is('fig05', '6T-periodic')),
    Claim('6', 'chaotic region narrows as zeta grows (0.01, 0.04, 0.08, 0.12)',
          f'points with exponent > {cl.LYAP_CHAOS} /period and > {cl.SIGMA:g} se, x step',
          _chaos_narrows_with_zeta),
    Claim('7', 'heavy load, omega_h = 1.4: 1T-periodic, no tooth impact',
          'period + contact events / delta_min vs b', _heavy_1p4_no_impact),
    Claim('8', 'light load, omega_h = 1.4: tooth impact; larger spectrum than heavy',
          'contact events; spectrum peak amplitudes', _light_1p4_impacts_louder),
    Claim('9', 'heavy load, omega_h = 1.8: 1T-periodic', 'section period + exponent',
          _point_is('fig09', '1T-periodic')),
    Claim('10', 'light load, omega_h = 1.8: chaotic', 'largest exponent',
          _point_is('fig10', cl.CHAOTIC)),
    Claim('11', 'chaotic region expands with backlash b (10, 40, 80, 120 um)',
          'points with positive exponent, x step', _chaos_grows_with_backlash),
    Claim('12', 'omega_h = 2.23, b = 10 um: quasi-periodic', 'section + exponent ~ 0',
          _point_is('fig12', cl.QUASI_PERIODIC)),
    Claim('13-15', 'omega_h = 2.23: quasi-periodic -> chaos as b grows (b = 10, 40, 80, '
          '120 um)', 'classification of each run', _quasi_to_chaos_with_backlash),
)


def evaluate(sweeps: Sweeps, pts: Points) -> List[dict]:
    """One row per claim of Section 3 (:data:`CLAIMS`): paper, model, agree, evidence."""
    rows = []
    for claim in CLAIMS:
        model, agree = claim.check(sweeps, pts)
        rows.append(_row(claim.figure, claim.paper, model, agree, claim.evidence))
    return rows


def markdown(result: Dict[str, Any]) -> str:
    """The claims table and the sweep summary as Markdown."""
    s = result['settings']
    lines = ['# Reproduction of Section 3 (Figures 2-15)', '',
             f"omega_h step {s['step']}, {s['transient']} transient + {s['record']} recorded mesh "
             f"periods per sweep point (continuation, largest exponent per point); single runs "
             f"{s['point_periods']} periods ({s['point_transient']} transient), exponent over "
             f"{s['lyapunov_periods']} periods; the exponent of every sweep point without a "
             f"period <= 16T is recomputed over {s['refine_periods']} periods. "
             f"Total {result['elapsed_s']:.0f} s.", '',
             '| Fig. | Paper | This model | Agree | Evidence |', '|---|---|---|---|---|']
    for r in result['claims']:
        cells = [r['figure'], r['paper'], r['model'], r['agree'], r['evidence']]
        lines.append('| ' + ' | '.join(c.replace('|', '/') for c in cells) + ' |')
    agree = sum(1 for r in result['claims'] if r['agree'] == 'yes')
    lines += ['', f"{agree} of {len(result['claims'])} claims agree.", '',
              '## Sweeps', '', '| Sweep | Points | Classes | Chaotic extent | Time [s] |',
              '|---|---|---|---|---|']
    for k, v in result['sweep_summary'].items():
        cls = ', '.join(f'{a}: {b}' for a, b in sorted(v['classes'].items(),
                                                       key=lambda kv: -kv[1])[:8])
        lines.append(f"| {k} | {v['points']} | {cls} | {v['chaotic_width']:.3f} | "
                     f"{v['elapsed_s']:.1f} |")
    lines += ['', '## Figures', ''] + [f'- `{f}`' for f in result['figures']] + ['']
    return '\n'.join(lines)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(type(o).__name__)


def settings_for(quick: bool, **overrides: Any) -> Settings:
    base = QUICK if quick else FULL
    vals = {**base.__dict__, **{k: v for k, v in overrides.items() if v is not None}}
    return Settings(**vals)
