"""The figure of a compact recording: what DAQ channels, events and section points can show.

No time history or phase plane of delta (the file has no full-rate samples); instead the DAQ's
mesh force as it was recorded, the contact events per mesh period, the exact section, and the
spectrum up to the DAQ's flat band only, each panel saying what it can resolve.
"""

from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np

from .figures import (_ensure_dir, _headline, _plain, D_LABEL, DDOT_LABEL, plt,
                      section_caption)
from ..run.segments import IMPACT_KINDS


def _force_panel(ax, pl: Dict[str, Any], periods: int) -> None:
    t, f = pl['daq_t'], pl['force']
    ax.set_title('(a) DAQ mesh force channel')
    if f is None or not t.size:
        ax.text(0.5, 0.5, 'no DAQ channels recorded', ha='center', transform=ax.transAxes)
        return
    sel = t >= t[-1] - periods * pl['period_s']
    rate = pl['daq_rate_hz'] or 1.0 / float(np.median(np.diff(t)))
    ax.plot((t[sel] - t[sel][0]) * 1e3, f[sel] / 1e3, 'k.-', lw=0.6, ms=2.5)
    ax.set_xlabel(f'time [ms], last {periods} mesh periods: {rate:g} Hz samples '
                  f'({rate * pl["period_s"]:.1f} per mesh period),\nband-limited to '
                  f'{0.45 * rate / 1e3:.2f} kHz = {pl["band_ratio"]:.2f} $\\omega_h$ by the '
                  'anti-alias filter (the line joins samples)', fontsize=8)
    ax.set_ylabel('mesh force $F_n$ [kN]')


def _events_panel(ax, pl: Dict[str, Any], report: Dict[str, Any]) -> None:
    per = report['impacts']['per_mesh_period']
    names = list(IMPACT_KINDS)
    ax.bar(range(len(names)), [per[k] for k in names], color='0.4')
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels([n.replace('_', '\n') for n in names], fontsize=8)
    ax.set_ylabel('mesh events per mesh period')
    ax.set_title(f"(b) contact events: {report['impacts']['regime']}")
    for k, n in enumerate(names):
        ax.text(k, per[n], f'{per[n]:.3g}', ha='center', va='bottom', fontsize=8)


def _section_panel(ax, pl: Dict[str, Any], report: Dict[str, Any]) -> None:
    """Section points; axes at least as wide as the backlash band, so an nT orbit shows n
    points, not the numerical settling of one."""
    pd, pv = pl['PD'], pl['PV']
    n = report['classification']['period_n']
    ax.plot(pd, pv, 'ko' if n is not None or pd.size < 200 else 'k.',
            ms=5 if n is not None or pd.size < 200 else 2)
    bbar = report['parameters']['half_backlash'] / report['b_c_m']
    for a, setlim in ((pd, ax.set_xlim), (pv, ax.set_ylim)):
        if a.size:
            mid = 0.5 * (float(np.max(a)) + float(np.min(a)))
            half = max(0.55 * float(np.ptp(a)), bbar)
            setlim(mid - half, mid + half)
    ax.axvline(bbar, color='firebrick', ls=':', lw=0.9)
    ax.set_xlabel(D_LABEL)
    ax.set_ylabel(DDOT_LABEL)
    ax.set_title(r'(c) Poincare map ($\phi \equiv 0$), exact section points')
    ax.text(0.02, 0.97, section_caption(report), transform=ax.transAxes, fontsize=8, va='top')


def _spectrum_panel(ax, pl: Dict[str, Any], report: Dict[str, Any]) -> None:
    ax.set_title('(d) spectrum of the DAQ mesh force (Hann)')
    if pl['ratio'] is None:
        ax.text(0.5, 0.5, 'no DAQ channels recorded: no spectrum', ha='center',
                transform=ax.transAxes)
        return
    ratio, amp = pl['ratio'], pl['amp']
    ax.semilogy(ratio[1:], np.maximum(amp[1:], 1e-12), 'k-', lw=0.8)
    band = pl['band_ratio']
    ax.set_xlim(0.0, max(float(ratio[-1]), 1e-9))
    ax.set_xlabel(r'frequency ratio $\omega/\omega_h$ [-]')
    ax.set_ylabel('amplitude of $F_n$ [N]')
    f_mesh = pl['mesh_frequency_hz']
    sec = ax.secondary_xaxis('top', functions=(lambda r: r * f_mesh / 1e3,
                                               lambda f: f * 1e3 / f_mesh))
    sec.set_xlabel('frequency [kHz]', fontsize=8)
    sec.tick_params(labelsize=8)
    rate = pl['daq_rate_hz']
    ax.text(0.97, 0.97, f'DAQ flat band 0-{0.45 * rate / 1e3:.2f} kHz\n(0.45 x {rate:g} Hz) '
            f'= 0-{band:.2f} $\\omega_h$:\nnothing above it was recorded',
            transform=ax.transAxes, ha='right', va='top', fontsize=8, color='firebrick',
            bbox=dict(boxstyle='round', fc='white', ec='firebrick'))
    fold = report['spectrum'].get('fine_grid_fold_db')
    if fold is not None:
        peak = float(np.max(amp[1:])) if amp.size > 1 else 0.0
        ax.axhline(peak * 10 ** (fold / 20), color='0.5', ls='--', lw=0.7)
        ax.text(0.02, 0.74, f'dashed: {fold:.0f} dB of the largest line; lines near or below'
                f'\nit can be content folded by the node\'s '
                f'{report["spectrum"]["fine_rate_hz"] / 1e3:g} kHz grid (daq_oversampling '
                f'{report["spectrum"]["daq_oversampling"]})', transform=ax.transAxes,
                fontsize=7, va='top', color='0.3',
                bbox=dict(boxstyle='round', fc='white', ec='0.6'))


def compact_figure(report: Dict[str, Any], path: str, title: Optional[str] = None,
                   history_periods: int = 8) -> str:
    """The four panels of one compact segment, written to ``path`` (PNG)."""
    pl = report['_plot']
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))
    _force_panel(ax[0, 0], pl, history_periods)
    _events_panel(ax[0, 1], pl, report)
    _section_panel(ax[1, 0], pl, report)
    _spectrum_panel(ax[1, 1], pl, report)
    for a in (ax[0, 0], ax[1, 0]):
        _plain(a)
    fig.suptitle(_headline(report, (title or '') + ' (compact recording)'), fontsize=10)
    fig.tight_layout()
    _ensure_dir(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
