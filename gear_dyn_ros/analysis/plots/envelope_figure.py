"""The envelope figure of ``analyze``: per bearing, its squared-envelope spectrum with the
defect lines (FTF, BPFO, BPFI, 2 BSF and their harmonics) marked, Agg backend.

Each panel spans 0 to a little over HARMONICS x the highest defect frequency that the SES
covers, so the found line and its harmonics are visible at a glance; the markers are drawn
at the expected frequencies (from geometry and the measured shaft rate), the diagnosis in the
title.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Tuple

import numpy as np

COLOURS = {'outer': 'tab:red', 'inner': 'tab:blue', 'element': 'tab:green',
           'cage': 'tab:purple'}
LABELS = {'outer': 'BPFO', 'inner': 'BPFI', 'element': '2 BSF', 'cage': 'FTF'}


def envelope_png(path: str, figures: Mapping[str, Tuple[Any, Dict[str, Tuple[float, float]]]],
                 report: Mapping[str, Any], harmonics: int = 5, title: str = '') -> str:
    """Write the figure to ``path``: one panel per bearing of ``figures`` (envelope.diagnose)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure

    n = max(1, len(figures))
    fig = Figure(figsize=(9.0, 3.2 * n), dpi=110)
    for k, (shaft, (ses, lines)) in enumerate(figures.items()):
        ax = fig.add_subplot(n, 1, k + 1)
        top_line = max(f0 for f0, _ in lines.values())
        f_max = min(float(ses.f[-1]), 1.1 * harmonics * top_line)
        sel = ses.f <= f_max
        ax.plot(ses.f[sel], ses.level[sel], color='0.2', linewidth=0.7)
        peak = float(ses.level[sel][1:].max()) if sel.sum() > 1 else 1.0
        for part, (f0, _) in lines.items():
            for h in range(1, harmonics + 1):
                if h * f0 > f_max:
                    break
                ax.axvline(h * f0, color=COLOURS[part], linestyle='--', linewidth=0.8,
                           alpha=0.8, label=LABELS[part] if h == 1 else None)
        rep = report.get(shaft, {})
        ax.set_xlim(0.0, f_max)
        ax.set_ylim(0.0, 1.15 * peak)
        ax.set_ylabel('|SES| [(m/s$^2$)$^2$]')
        band = rep.get('band_hz', [np.nan, np.nan])
        ax.set_title(f"{shaft} bearing ({rep.get('channel', '?')}, band {band[0]:.0f}-"
                     f"{band[1]:.0f} Hz, {rep.get('band_source', '')}): "
                     f"{rep.get('diagnosis', '?')}", fontsize=9)
        ax.legend(fontsize=7, loc='upper right')
    fig.axes[-1].set_xlabel('frequency [Hz]')
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return path
