"""What a reproduction runs: its resolution, the paper's base values and operating points."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Optional, Tuple

from ...dynamics.classify import DECIDE_BUDGET
from ..explore.sweep_result import SweepResult

Sweeps = Dict[str, SweepResult]
Points = Dict[str, Dict[str, Any]]
Verdict = Tuple[str, Optional[bool]]        # what the model gives, does it agree


@dataclass(frozen=True)
class Settings:
    """Resolution of a reproduction run (``quick`` for tests, full for
    docs/reference/analysis.md)."""

    step: float = 0.001                 # omega_h step of every bifurcation diagram
    transient: int = 300                # mesh periods per sweep point before recording
    record: int = 100                   # recorded section points per sweep point
    point_periods: int = 600            # mesh periods of each single-point run (Figs 3-15)
    point_transient: int = 300
    lyapunov_periods: int = 1000        # renormalisation intervals of a single-point exponent
    zoom_step: Optional[float] = None   # finer step for Figs 2(b), 2(c); None = reuse 2(a)
    refine_periods: int = 400           # exponent of every nonperiodic sweep point, rerun
    decide: int = DECIDE_BUDGET         # record doublings of a sweep point that cannot decide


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


def settings_for(quick: bool, **overrides: Any) -> Settings:
    base = QUICK if quick else FULL
    vals = {**base.__dict__, **{k: v for k, v in overrides.items() if v is not None}}
    return Settings(**vals)
