"""What the analysis of a full-rate segment and of a compact one share.

Both cut a recording at the same parameter changes (:func:`segment_bounds`), drop the same
transient (:func:`window_start`), judge the same section points (:func:`_section`), take
spectra over the same whole periods (:func:`_spectrum_periods`), count the same events
(:func:`contact_counts`), label the motion the same way (:func:`_classification`) and start
their reports with the same keys (:func:`report_head`).  Keeping these here, below both
:mod:`.analyze` and :mod:`.compact`, is what lets a compact recording and a full one of the
same run give the same answer, without the two modules importing each other.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...contract.events import CHANNEL_NAMES
from ...dynamics import classify as cl
from ...dynamics import poincare as pc
from ...model.derived import derive
from ...model.params import GearParams

DEFAULT_TRANSIENT = 300     # mesh periods discarded at the start of every segment
MIN_PERIODS = 32            # shortest analysis window accepted after the transient
IMPACT_KINDS = ('drive_contact_loss', 'drive_impact', 'back_impact', 'back_release')


def segment_bounds(values: Dict[str, Any], changes: Sequence[Tuple[float, Dict[str, Any]]],
                   keys: set) -> List[Tuple[float, Dict[str, Any]]]:
    """(start time, changed values) of every constant-parameter segment (first at -inf)."""
    bounds: List[Tuple[float, Dict[str, Any]]] = [(-math.inf, {})]
    current = dict(values)
    for t_c, change in changes:         # only real changes cut (re-announced values do not)
        relevant = {k: v for k, v in change.items() if k in keys and current.get(k) != v}
        if relevant:
            current.update(relevant)
            bounds.append((float(t_c), relevant))
    return bounds


def window_start(t_start: float, t_end: float, transient_periods: int,
                 period: float) -> Tuple[float, List[str]]:
    """Where the analysis of a segment starts: after the transient (or, for a short segment,
    after its first half), with the note saying so (full-rate and compact segments alike)."""
    # Half a period more: a run from phi = 0 has its section points at whole periods, and a
    # window edge on one of them would make ns-rounded recorded stamps decide its inclusion.
    t0 = t_start + (transient_periods + 0.5) * period
    if (t_end - t0) / period >= MIN_PERIODS:
        return t0, []
    return t_start + 0.5 * (t_end - t_start), [
        f'segment too short for a {transient_periods}-period transient: the first half is '
        'discarded instead']


def _curve_gap(dd: np.ndarray, vv: np.ndarray) -> float:
    """Largest gap between angle-sorted section points / spread: small on a closed curve."""
    if dd.size < 8:
        return math.nan
    size = max(np.ptp(dd), np.ptp(vv))
    if size <= 0:
        return 0.0
    ang = np.arctan2((vv - vv.mean()) / max(np.ptp(vv), 1e-300),
                     (dd - dd.mean()) / max(np.ptp(dd), 1e-300))
    o = np.argsort(ang)
    x, y = dd[o], vv[o]
    gaps = np.hypot(np.diff(np.r_[x, x[0]]), np.diff(np.r_[y, y[0]]))
    return float(np.max(gaps) / size)


def _section(D: np.ndarray, V: np.ndarray, n_max: int, rtol: float, atol: float) -> dict:
    """Period of the Poincare points, their curve gap and their spread ratio."""
    section = pc.analyse_section(D, V, n_max, rtol, atol)
    section['curve_gap'] = _curve_gap(D, V)
    section['spread_ratio_late_early'] = float(cl.spread_ratio(D, V))
    return section


def _spectrum_periods(n: int, whole_periods: int) -> int:
    """Record length: a multiple of n for an nT orbit, of 12 otherwise (when long enough)."""
    if n > 0:
        return n * (whole_periods // n)
    if whole_periods >= 48:
        return 12 * (whole_periods // 12)
    return whole_periods


def contact_counts(kinds: np.ndarray, chans: np.ndarray,
                   velocity: np.ndarray) -> Tuple[Dict[str, int], Dict[str, Optional[float]],
                                                  Dict[str, int]]:
    """Mesh events by kind, mean impact speeds [m/s] and bearing contacts by channel.

    The one count both reports give: a full-rate recording's events and a compact one's are
    the same events, so their ``impacts`` sections must agree key for key."""
    kinds = np.asarray(kinds, dtype=object)
    chans = np.asarray(chans, dtype=object)
    mesh = chans == 'mesh'
    counts = {k: int(np.sum(mesh & (kinds == k))) for k in IMPACT_KINDS}
    speeds = {}
    for k in ('drive_impact', 'back_impact'):
        sel = mesh & (kinds == k)
        speeds[k] = float(np.mean(np.abs(velocity[sel]))) if np.any(sel) else None
    bearing = {c: int(np.sum((chans == c) & (kinds == 'bearing_contact')))
               for c in CHANNEL_NAMES[1:]}
    return counts, speeds, bearing


def _near(section: dict) -> float:
    """Smallest return residual over the period tolerance (``poincare.near_return``)."""
    res = [r for r in section.get('residuals', []) if math.isfinite(r)]
    tol = section.get('tolerance', math.nan)
    return min(res) / tol if res and tol > 0 else math.inf


def _figures(section: dict, lyap: Optional[dict]) -> Tuple[int, float, float, float, float]:
    """(period, exponent, its error, spread ratio, near-miss return) of a report's evidence."""
    lam = lyap['per_mesh_period'] if lyap else math.nan
    err = lyap['per_mesh_period_stderr'] if lyap else math.nan
    return (max(section['period'], 0), lam, err, section['spread_ratio_late_early'],
            _near(section))


def decide_exponent(section: dict, lyap: Optional[dict], rerun: Callable[[int], dict],
                    periods: int, budget: int) -> Tuple[Optional[dict], int]:
    """The exponent rerun over ``periods x 2**k`` (k = 1 .. budget) while it is what keeps the
    run from deciding (an exponent near a band edge, or chaotic beside a period).

    A recording's section is what it is: an ambiguity of the section alone (a near-miss
    return, contracting points) is not rerun and leaves the run undecided.
    """
    rounds = 0
    for k in range(1, int(budget) + 1):
        if lyap is None or cl.ambiguity(*_figures(section, lyap)) not in (
                cl.AMBIG_EXPONENT, cl.AMBIG_CONTRADICTION):
            break
        lyap, rounds = rerun(int(periods) * 2 ** k), k
    return lyap, rounds


def _classification(section: dict, lyap: Optional[dict], spectral: dict, regime: str,
                    rtol: float, atol: float, n_max: int,
                    decided: Optional[int] = None) -> dict:
    """The motion label and the evidence for it (``classify.motion``).

    ``decided``: the exponent reruns :func:`decide_exponent` made; given, the label is
    ``classify.decided_motion`` (possibly 'undecided') and a ``decision`` entry says why.
    """
    n = section['period']
    lam = lyap['per_mesh_period'] if lyap else math.nan
    err = lyap['per_mesh_period_stderr'] if lyap else math.nan
    figs = _figures(section, lyap)
    if decided is None:
        label = cl.long_label(cl.motion(max(n, 0), lam, err, section['spread_ratio_late_early']))
    else:
        label = cl.long_label(cl.decided_motion(*figs))
    out = {
        'motion': label, 'period_n': n if n > 0 else None,
        'consistent_with_spectrum': cl.spectrum_consistency(
            n, spectral['check'], spectral['aliased'], cl.is_chaotic_exponent(lam, err)),
        'lyapunov_per_mesh_period': lam, 'lyapunov_stderr': err,
        'impact_regime': regime,
        'thresholds': cl.thresholds(rtol, atol, n_max),
    }
    if decided is not None:
        reason = cl.ambiguity(*figs)
        out['decision'] = {'decided': label != cl.UNDECIDED, 'reason': cl.AMBIGUITY[reason],
                           'exponent_reruns': int(decided),
                           'lyapunov_intervals': lyap['intervals'] if lyap else 0,
                           'near_return_tolerances': figs[4]}
    return out


def report_head(source: str, t_start: float, t_end: float, t0: float, transient_periods: int,
                periods: float, changes: Any, params: GearParams, classification: Dict[str, Any],
                section: Dict[str, Any], D: np.ndarray, V: np.ndarray) -> Dict[str, Any]:
    """The keys every segment report starts with (full-rate and compact recordings alike)."""
    d = derive(params)
    return {
        'source': source,
        'segment': {'t_start_s': t_start, 't_end_s': t_end, 'analysed_from_s': t0,
                    'transient_periods': transient_periods, 'analysed_periods': periods,
                    'parameter_changes_at_start': changes},
        'parameters': dict(params.to_dict()),
        'mesh_frequency_hz': d.mesh_frequency_hz, 'mesh_period_s': d.mesh_period,
        'omega_n_rad_per_s': d.omega_n, 'b_c_m': d.b_c,
        'classification': classification,
        'poincare': {**section, 'D_dimensionless': D[:64].tolist(),
                     'D_dot_dimensionless': V[:64].tolist()},
    }
