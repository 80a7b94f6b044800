"""What a reproduction writes about its results: the sweep summary, Markdown and JSON."""

from __future__ import annotations

from typing import Any, Dict

import numpy as np

from ...dynamics import classify as cl
from ..explore.sweep_result import SweepResult
from .measures import _width


def _summary(res: SweepResult) -> Dict[str, Any]:
    labels = res.labels
    counts: Dict[str, int] = {}
    for lab in labels:
        counts[lab] = counts.get(lab, 0) + 1
    return {'points': int(res.values.size), 'classes': counts,
            'chaotic_width': _width(res, cl.CHAOTIC),
            'nonperiodic_width': sum(_width(res, k) for k in
                                     (cl.CHAOTIC, cl.QUASI_PERIODIC, cl.UNRESOLVED)),
            'undecided_width': _width(res, cl.UNDECIDED), 'undecided': res.undecided(),
            'elapsed_s': res.elapsed_s,
            'config': {k: v for k, v in res.config.items() if k != 'base_params'}}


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
    lines += _undecided_lines(result['sweep_summary'])
    lines += ['', '## Figures', ''] + [f'- `{f}`' for f in result['figures']] + ['']
    return '\n'.join(lines)


def _undecided_lines(summary: Dict[str, Any]) -> list:
    """The sweep points left undecided, with their figures (none: no section)."""
    rows = [(k, u) for k, v in summary.items() for u in v.get('undecided', [])]
    if not rows:
        return []
    out = ['', '## Undecided sweep points', '',
           '| Sweep | omega_h | Why | Exponent /period | se | Near return [tol] | Record |',
           '|---|---|---|---|---|---|---|']
    for k, u in rows:
        out.append(f"| {k} | {u['omega_h']:.4f} | {u['reason']} | "
                   f"{u['lyapunov_per_period']:+.4f} | {u['lyapunov_stderr']:.4f} | "
                   f"{u['near_return_tolerances']:.3g} | {u['record_periods']} |")
    return out


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(type(o).__name__)
