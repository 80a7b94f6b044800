"""The claims of Section 3, each with the function that checks it on this model's results.

A check takes the sweeps and the single-point reports and returns what the model gives (one
line of evidence) and whether that agrees with the paper (None: cannot be judged).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...dynamics import classify as cl
from .measures import _frac, _in, _mean_d, _nonperiodic, _transitions, _width, _windows
from .settings import Points, Sweeps, Verdict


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
