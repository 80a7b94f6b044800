"""PNG figures in the paper's style (dimensionless axes, as in its Figures 2-15), Agg backend."""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Sequence, Tuple

import matplotlib

matplotlib.use('Agg')
from matplotlib.figure import Figure  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...dynamics import classify as cl  # noqa: E402
from ..explore.sweep import SweepResult  # noqa: E402

AXIS_LABELS = {
    'omega_h': r'mesh frequency $\omega_h = \Omega_h/\omega_n$ [-]',
    'zeta': r'mesh damping ratio $\zeta$ [-]',
    'f_m': r'static load $f_m$ [-]',
    'lambda_e': r'static transmission error amplitude $\lambda$ [-]',
    'epsilon': r'stiffness fluctuation $\varepsilon$ [-]',
    'half_backlash': r'half backlash $b$ [$\mu$m]',
    'load_coefficient': r'load coefficient $f = f_m/\lambda$ [-]',
}
SCALE = {'half_backlash': 1e6}      # SI -> plotted unit
D_LABEL = r'$\bar\delta = \delta/b_c$ [-]'
DDOT_LABEL = r"$\bar\delta' = d\bar\delta/d\tau$ [-]"
WAVEFORM_SAMPLES_PER_PERIOD = 8.0    # fewer: draw samples as points, not as a line


def _alias_ratio(k: int, per_period: float) -> float:
    """Where the k-th mesh harmonic appears (omega/omega_h) when sampled per_period times per
    mesh period: folded into [0, per_period / 2]."""
    r = (k % per_period) if per_period > 0 else 0.0
    return min(r, per_period - r)


def _plain(ax) -> None:
    """No offset notation: tick labels read as the values they are."""
    ax.ticklabel_format(useOffset=False, style='plain', axis='both')


def _samples_only(per_period: float) -> bool:
    """Too few samples per mesh period to draw the waveform as a line."""
    return per_period < WAVEFORM_SAMPLES_PER_PERIOD


def _backlash_lines(ax, x: np.ndarray, bbar: float, vertical: bool = False) -> None:
    """Mark D = +b/b_c (the drive-side teeth separate below it) and, when the motion comes
    near it, D = -b/b_c (back-side contact below it): the impact regime made visible."""
    line = ax.axvline if vertical else ax.axhline
    line(bbar, color='firebrick', ls=':', lw=0.9,
         label=r'$\bar\delta = b/b_c$: teeth separate below')
    if x.size and float(np.min(x)) < -bbar + 0.5 * bbar:
        line(-bbar, color='firebrick', ls=':', lw=0.9)


def _time_panel(ax, tau: np.ndarray, x: np.ndarray, per_period: float) -> None:
    if _samples_only(per_period):
        ax.plot(tau, x, 'k.', ms=4)
        ax.text(0.02, 0.03, f'samples only ({per_period:.2f} per mesh period):\nthe waveform '
                'between them is not resolved', transform=ax.transAxes, fontsize=8,
                color='firebrick', va='bottom')
    else:
        ax.plot(tau, x, 'k-', lw=0.7)
    ax.set_xlabel(r'dimensionless time $\tau = \omega_n t$ [-]')
    ax.set_ylabel(D_LABEL)
    ax.set_title('(a) time history')


def _phase_panel(ax, x: np.ndarray, v: np.ndarray, per_period: float) -> None:
    step = max(1, x.size // 40000)
    if _samples_only(per_period):
        ax.plot(x[::step], v[::step], 'k.', ms=1.5)
        ax.set_title('(b) phase plane (samples, not a trajectory)')
    else:
        ax.plot(x[::step], v[::step], 'k-', lw=0.3)
        ax.set_title('(b) phase plane')
    ax.set_xlabel(D_LABEL)
    ax.set_ylabel(DDOT_LABEL)


def _attractor_limits(x: np.ndarray, v: np.ndarray, pd: np.ndarray,
                      pv: np.ndarray) -> Tuple[Tuple[float, float], Tuple[float, float]]:
    """Axis limits of the whole attractor (samples and section points), with a margin."""
    out = []
    for a, b in ((x, pd), (v, pv)):
        vals = np.concatenate([a[np.isfinite(a)], b[np.isfinite(b)]])
        lo, hi = (float(np.min(vals)), float(np.max(vals))) if vals.size else (0.0, 1.0)
        pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo), 1.0) * 0.05
        out.append((lo - pad, hi + pad))
    return out[0], out[1]


def _poincare_panel(ax, pl: Dict[str, Any], report: Dict[str, Any]) -> None:
    """Section points at the scale of the attractor: a period-n orbit shows n points."""
    n = report['classification']['period_n']
    big = n is not None or pl['PD'].size < 200
    ax.plot(pl['PD'], pl['PV'], 'ko' if big else 'k.', ms=5 if big else 2)
    xlim, ylim = _attractor_limits(pl['D'], pl['Ddot'], pl['PD'], pl['PV'])
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel(D_LABEL)
    ax.set_ylabel(DDOT_LABEL)
    ax.set_title(r'(c) Poincare map ($\phi \equiv 0$)')
    ax.text(0.02, 0.97, section_caption(report)
            + f' (tolerance {report["poincare"]["tolerance"]:.1g})', transform=ax.transAxes,
            fontsize=8, va='top')


def section_caption(report: Dict[str, Any]) -> str:
    """What the Poincare panel shows: n points of a period-n orbit, or none found."""
    n = report['classification']['period_n']
    sec = report['poincare']
    return (f'{n}T: the {sec["points"]} points fall on {n}' if n is not None
            else f'{sec["points"]} points, no period up to {sec["n_max"]}T')


def _spectrum_panel(ax, pl: Dict[str, Any], report: Dict[str, Any]) -> None:
    """Spectrum up to the Nyquist frequency of the data; aliased content is said to be so."""
    sp = report['spectrum']
    per_period = pl['samples_per_mesh_period']
    nyq = 0.5 * per_period
    ratio, amp = pl['ratio'], pl['amp']
    ax.plot(ratio[1:], amp[1:], 'k-', lw=0.8)
    top = float(ratio[-1]) if ratio.size else nyq
    ax.set_xlim(0.0, top)
    ax.set_xlabel(r'frequency ratio $\omega/\omega_h$ [-]')
    ax.set_ylabel(r'amplitude of $\bar\delta$ [-]')
    ax.set_title('(d) Fourier spectrum (Hann, %d mesh periods)' % sp['n_periods'])
    f_mesh = pl['mesh_frequency_hz']
    sec = ax.secondary_xaxis('top', functions=(lambda r: r * f_mesh / 1e3,
                                               lambda f: f * 1e3 / f_mesh))
    sec.set_xlabel('frequency [kHz]', fontsize=8)
    sec.tick_params(labelsize=8)
    if not sp['aliased']:
        return
    for k in (1, 2, 3):
        r = _alias_ratio(k, per_period)
        if r <= top:
            ax.axvline(r, color='firebrick', ls='--', lw=0.7)
            ax.text(r, 0.98, f' {k}' + r'$\omega_h$', transform=ax.get_xaxis_transform(),
                    color='firebrick', fontsize=7, va='top', ha='left')
    fs = pl['sample_rate_hz']
    if per_period < 2.0:
        what = (f'the mesh frequency $\\omega_h$\n= {f_mesh:.0f} Hz is NOT resolved.\n'
                'Lines may be folded images\n(dashed: where the mesh\n'
                'harmonics $k\\omega_h$ land)')
    else:
        what = 'mesh harmonics above it\nfold back (dashed: where\n$k\\omega_h$ lands)'
    ax.text(0.97, 0.80, f'UNDER-SAMPLED at {fs:g} Hz:\nresolves only up to '
            f'{nyq:.3g} $\\omega_h$\n({0.5 * fs:g} Hz, Nyquist); ' + what,
            transform=ax.transAxes, ha='right', va='top', fontsize=8, color='firebrick',
            bbox=dict(boxstyle='round', fc='white', ec='firebrick'))


def _headline(report: Dict[str, Any], title: Optional[str]) -> str:
    """Title, class with its evidence, exponent and impact regime, on separate lines."""
    c = report['classification']
    spectral = {True: 'confirmed by the spectrum',
                False: 'NOT confirmed: the spectrum or the exponent disagrees',
                None: 'the spectrum cannot confirm it'}[c['consistent_with_spectrum']]
    motion = c['motion']
    if c['period_n'] is not None:
        motion += f' (Poincare section; {spectral})'
    if not c.get('decision', {}).get('decided', True):
        motion += f" ({c['decision']['reason']})"
    lam = c['lyapunov_per_mesh_period']
    lines = [title or '',
             f"$\\omega_h$ = {report['parameters']['omega_h']:g}: {motion}",
             f"largest Lyapunov exponent {lam:+.3f} $\\pm$ {c['lyapunov_stderr']:.3f} per mesh "
             f"period; {c['impact_regime']}"]
    return '\n'.join(line for line in lines if line)


def draw_response(report: Dict[str, Any], title: Optional[str] = None,
                  history_periods: int = 30) -> Figure:
    """Time history, phase plane, Poincare map and spectrum of one analysed segment."""
    pl = report['_plot']
    tau, x, v = pl['tau'], pl['D'], pl['Ddot']
    per_period = pl['samples_per_mesh_period']
    span = history_periods * pl['period_tau']
    sel = tau >= tau[-1] - span if tau.size else slice(None)
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))
    _time_panel(ax[0, 0], tau[sel], x[sel], per_period)
    _phase_panel(ax[0, 1], x, v, per_period)
    bbar = report['parameters']['half_backlash'] / report['b_c_m']
    _backlash_lines(ax[0, 0], x, bbar)
    _backlash_lines(ax[0, 1], x, bbar, vertical=True)
    ax[0, 0].legend(loc='upper right', fontsize=7, framealpha=0.9)
    _poincare_panel(ax[1, 0], pl, report)
    _spectrum_panel(ax[1, 1], pl, report)
    for a in ax.flat:
        _plain(a)
    fig.suptitle(_headline(report, title), fontsize=10)
    fig.tight_layout()
    return fig


def response_figure(report: Dict[str, Any], path: str, title: Optional[str] = None,
                    history_periods: int = 30) -> str:
    """:func:`draw_response` written to ``path`` (PNG)."""
    fig = draw_response(report, title, history_periods)
    _ensure_dir(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _marker_size(res: SweepResult) -> float:
    """Dots that stay visible on a coarse sweep and do not smear a fine one."""
    return 2.5 if res.values.size <= 150 else (1.2 if res.values.size <= 600 else 0.6)


_SHADES = {cl.CHAOTIC: ('#f8cccc', f'chaotic (exponent > {cl.LYAP_CHAOS:g}/period, '
                                   f'> {cl.SIGMA:g} se)'),
           cl.QUASI_PERIODIC: ('#dde6f3', 'quasi-periodic / unresolved'),
           cl.UNDECIDED: ('#f3ecc8', 'undecided (ambiguous after the longer runs)')}


def _shade_classes(ax, res: SweepResult, scale: float) -> None:
    """Shade the parameter intervals the classification calls chaotic or otherwise nonperiodic
    (what the claims' chaotic extents count), one span per run of equal shading."""
    if res.values.size < 2:
        return
    half = 0.5 * float(np.median(np.diff(res.values))) * scale
    kinds = [lab if lab in (cl.CHAOTIC, cl.UNDECIDED) else
             (cl.QUASI_PERIODIC if lab in (cl.QUASI_PERIODIC, cl.UNRESOLVED, cl.NONPERIODIC)
              else None) for lab in res.labels]
    xs = res.values * scale
    seen = set()
    start = 0
    for i in range(1, len(kinds) + 1):
        if i < len(kinds) and kinds[i] == kinds[start]:
            continue
        kind = kinds[start]
        if kind is not None:
            colour, text = _SHADES[kind]
            ax.axvspan(xs[start] - half, xs[i - 1] + half, color=colour, lw=0, zorder=0,
                       label=None if kind in seen else text)
            seen.add(kind)
        start = i
    if seen:
        ax.legend(loc='lower right', fontsize=7, framealpha=0.9)


def _section_points(ax, res: SweepResult, scale: float,
                    xlim: Optional[Tuple[float, float]] = None) -> None:
    x = np.repeat(res.values[:, None] * scale, res.d.shape[1], axis=1)
    ok = np.isfinite(res.d)
    if xlim is not None:
        ok &= (x >= xlim[0] * scale) & (x <= xlim[1] * scale)
    ax.plot(x[ok], res.d[ok], 'k.', ms=_marker_size(res), mew=0)
    if res.lyap is not None:
        _shade_classes(ax, res, scale)
    _plain(ax)


def bifurcation_figure(res: SweepResult, path: str, title: str = '',
                       xlim: Optional[Tuple[float, float]] = None,
                       show_lyapunov: bool = True) -> str:
    """Section points D against the swept parameter (plus the exponent when computed)."""
    scale = SCALE.get(res.name, 1.0)
    with_l = show_lyapunov and res.lyap is not None
    if with_l:
        fig, (a, b) = plt.subplots(2, 1, figsize=(10, 7), sharex=True,
                                   gridspec_kw={'height_ratios': [3, 1]})
    else:
        fig, a = plt.subplots(1, 1, figsize=(10, 5))
    _section_points(a, res, scale, xlim)
    a.set_ylabel(r'Poincare section $\bar\delta = \delta/b_c$ at $\phi \equiv 0$ [-]')
    a.set_title(title, fontsize=10)
    if with_l:
        lam, err = res.lyap[:, 0], res.lyap[:, 1]
        xv = res.values * scale
        sel = np.ones_like(xv, dtype=bool) if xlim is None else \
            (xv >= xlim[0] * scale) & (xv <= xlim[1] * scale)
        band = f'exponent $\\pm$ {cl.SIGMA:g} standard errors'
        if res.values.size <= 150:
            b.errorbar(xv[sel], lam[sel], yerr=cl.SIGMA * err[sel], fmt='k.-', lw=0.6,
                       elinewidth=0.5, ms=_marker_size(res) + 1, label=band)
        else:                           # too many bars to read: a band around a thin line
            b.fill_between(xv[sel], (lam - cl.SIGMA * err)[sel], (lam + cl.SIGMA * err)[sel],
                           color='0.8', lw=0, label=band)
            b.plot(xv[sel], lam[sel], 'k-', lw=0.4)
        b.axhline(0.0, color='0.6', lw=0.6)
        b.axhline(cl.LYAP_CHAOS, color='firebrick', ls='--', lw=0.6,
                  label=f'chaos threshold {cl.LYAP_CHAOS:g}/period')
        b.legend(loc='best', fontsize=7)
        b.set_ylabel('largest Lyapunov\nexponent [1/mesh period]')
        b.set_xlabel(AXIS_LABELS.get(res.name, res.name))
        _plain(b)
    else:
        a.set_xlabel(AXIS_LABELS.get(res.name, res.name))
    if xlim is not None:
        a.set_xlim(xlim[0] * scale, xlim[1] * scale)
    fig.tight_layout()
    _ensure_dir(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _ensure_dir(path: str) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)


def _common_span(results: Sequence[Tuple[str, SweepResult]]) -> float:
    """Largest range of section D over the diagrams (what every panel's height shows)."""
    spans = [float(np.nanmax(r.d) - np.nanmin(r.d)) for _, r in results
             if np.isfinite(r.d).any()]
    return max(spans) if spans else 1.0


def comparison_figure(results: Sequence[Tuple[str, SweepResult]], path: str,
                      title: str = '') -> str:
    """Several bifurcation diagrams stacked (the paper's Figures 6 and 11).

    Every panel spans the same range of D, centred on its own points: the spreads compare at
    one scale, while an offset that moves with the parameter (D ~ b/b_c grows with the
    backlash) does not flatten the others.
    """
    fig, axes = plt.subplots(len(results), 1, figsize=(10, 3.2 * len(results)), sharex=True,
                             squeeze=False)
    span = 1.05 * _common_span(results)
    for ax, (label, res) in zip(axes[:, 0], results):
        _section_points(ax, res, SCALE.get(res.name, 1.0))
        if np.isfinite(res.d).any():
            mid = 0.5 * (float(np.nanmax(res.d)) + float(np.nanmin(res.d)))
            ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)
        ax.set_ylabel(r'$\bar\delta$ at $\phi \equiv 0$ [-]')
        ax.set_title(label + ' (same D range in every panel)', fontsize=10)
    axes[-1, 0].set_xlabel(AXIS_LABELS.get(results[0][1].name, results[0][1].name))
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _ensure_dir(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
