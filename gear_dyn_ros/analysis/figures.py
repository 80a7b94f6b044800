"""PNG figures in the paper's style (dimensionless axes, as in its Figures 2-15), Agg backend."""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Sequence, Tuple

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .sweep import SweepResult  # noqa: E402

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


def response_figure(report: Dict[str, Any], path: str, title: Optional[str] = None,
                    history_periods: int = 30) -> str:
    """Time history, phase plane, Poincare map and spectrum of one analysed segment."""
    pl = report['_plot']
    tau, x, v = pl['tau'], pl['D'], pl['Ddot']
    span = history_periods * pl['period_tau']
    sel = tau >= tau[-1] - span if tau.size else slice(None)
    fig, ax = plt.subplots(2, 2, figsize=(10, 7.5))
    ax[0, 0].plot(tau[sel], x[sel], 'k-', lw=0.7)
    ax[0, 0].set_xlabel(r'dimensionless time $\tau = \omega_n t$ [-]')
    ax[0, 0].set_ylabel(D_LABEL)
    ax[0, 0].set_title('(a) time history')
    step = max(1, x.size // 40000)
    ax[0, 1].plot(x[::step], v[::step], 'k-', lw=0.3)
    ax[0, 1].set_xlabel(D_LABEL)
    ax[0, 1].set_ylabel(DDOT_LABEL)
    ax[0, 1].set_title('(b) phase plane')
    ax[1, 0].plot(pl['PD'], pl['PV'], 'k.', ms=3)
    ax[1, 0].set_xlabel(D_LABEL)
    ax[1, 0].set_ylabel(DDOT_LABEL)
    ax[1, 0].set_title(r'(c) Poincare map ($\phi \equiv 0$)')
    ax[1, 1].plot(pl['ratio'][1:], pl['amp'][1:], 'k-', lw=0.8)
    ax[1, 1].set_xlabel(r'frequency ratio $\omega/\omega_h$ [-]')
    ax[1, 1].set_ylabel(r'amplitude of $\bar\delta$ [-]')
    ax[1, 1].set_title('(d) Fourier spectrum (Hann, %d mesh periods)'
                       % report['spectrum']['n_periods'])
    c = report['classification']
    lam = c['lyapunov_per_mesh_period']
    sup = title or ''
    sup += (f"\n$\\omega_h$ = {pl['omega_h']:g}: {c['motion']}, largest Lyapunov exponent "
            f"{lam:+.3f} $\\pm$ {c['lyapunov_stderr']:.3f} per mesh period; {c['impact_regime']}")
    fig.suptitle(sup.strip(), fontsize=10)
    fig.tight_layout()
    _ensure_dir(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bifurcation_figure(res: SweepResult, path: str, title: str = '',
                       xlim: Optional[Tuple[float, float]] = None,
                       show_lyapunov: bool = True) -> str:
    """Section points D against the swept parameter (plus the exponent when computed)."""
    scale = SCALE.get(res.name, 1.0)
    x = np.repeat(res.values[:, None] * scale, res.d.shape[1], axis=1)
    ok = np.isfinite(res.d)
    if xlim is not None:
        ok &= (x >= xlim[0] * scale) & (x <= xlim[1] * scale)
    with_l = show_lyapunov and res.lyap is not None
    if with_l:
        fig, (a, b) = plt.subplots(2, 1, figsize=(10, 7), sharex=True,
                                   gridspec_kw={'height_ratios': [3, 1]})
    else:
        fig, a = plt.subplots(1, 1, figsize=(10, 5))
    a.plot(x[ok], res.d[ok], 'k,', alpha=0.6)
    a.set_ylabel(r'Poincare section $\bar\delta = \delta/b_c$ at $\phi \equiv 0$ [-]')
    a.set_title(title, fontsize=10)
    if with_l:
        lam = res.lyap[:, 0]
        xv = res.values * scale
        sel = np.ones_like(xv, dtype=bool) if xlim is None else \
            (xv >= xlim[0] * scale) & (xv <= xlim[1] * scale)
        b.plot(xv[sel], lam[sel], 'k-', lw=0.6)
        b.axhline(0.0, color='0.6', lw=0.6)
        b.set_ylabel('largest Lyapunov\nexponent [1/mesh period]')
        b.set_xlabel(AXIS_LABELS.get(res.name, res.name))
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


def comparison_figure(results: Sequence[Tuple[str, SweepResult]], path: str,
                      title: str = '') -> str:
    """Several bifurcation diagrams stacked (the paper's Figures 6 and 11)."""
    fig, axes = plt.subplots(len(results), 1, figsize=(10, 3.2 * len(results)), sharex=True,
                             squeeze=False)
    for ax, (label, res) in zip(axes[:, 0], results):
        scale = SCALE.get(res.name, 1.0)
        x = np.repeat(res.values[:, None] * scale, res.d.shape[1], axis=1)
        ok = np.isfinite(res.d)
        ax.plot(x[ok], res.d[ok], 'k,', alpha=0.6)
        ax.set_ylabel(r'$\bar\delta$ at $\phi \equiv 0$ [-]')
        ax.set_title(label, fontsize=10)
    axes[-1, 0].set_xlabel(AXIS_LABELS.get(results[0][1].name, results[0][1].name))
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _ensure_dir(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
