"""The one home of the motion classes, the impact regimes and the thresholds that decide them.

Everything that labels a run reads its thresholds and words from here: the single-run
analysis (``analyze``), the bifurcation sweeps (``sweep.label_points``), the reproduction
report and the node's ``/diagnostics``.  Pure numpy, no ROS.

Motion (one mesh period T = 2 pi / (omega_h omega_n) is the unit of time):

* ``nT`` -- the Poincare points return after n periods (period detection in ``poincare``);
* ``chaotic`` -- no period, largest Lyapunov exponent ``lambda > band``;
* ``quasi-periodic`` -- no period, ``|lambda| <= band`` and the section points are not still
  contracting (spread ratio >= SETTLING_RATIO);
* ``unresolved`` -- no period, and ``lambda < -band`` (a long period, or a transient that has
  not died out) or the section points still contract (settling slowly near a bifurcation);
* ``nonperiodic`` -- no period and no exponent to tell chaos from a torus;
* ``diverged`` -- the integration left the state bound (sweeps only);
* ``undecided`` -- the evidence stayed ambiguous after the point was run longer under the
  decision budget (:func:`ambiguity`, docs/explanation/classification.md); reported with its
  figures instead of a guess.

with ``band = max(LYAP_CHAOS, SIGMA x standard error)`` (LYAP_CHAOS alone when the error is
unknown): an exponent counts as non-zero only if it is both physically and statistically so.

Impact regime (the paper's "tooth impact": the teeth separate, |delta| < b, at some time):
``double-sided impact`` if any back-side impact, else ``single-sided impact`` if the drive-side
teeth separate (a contact-loss or impact event, or a sample with delta < b), else
``no impact``.
"""

from __future__ import annotations

import math
from typing import Mapping, Optional
import warnings

import numpy as np

# -- thresholds -----------------------------------------------------------------------------

LYAP_CHAOS = 0.01           # [1/mesh period]: a smaller |exponent| counts as zero
SIGMA = 3.0                 # standard errors an exponent must clear to count as non-zero
SETTLING_RATIO = 0.8        # later/earlier-half spread of the section points below: settling
SPECTRUM_LATTICE_FRACTION = 0.999   # power on the omega_h/n lattice that confirms an nT period
MIN_SAMPLES_PER_PERIOD = 4.0    # samples per mesh period below which the mesh line aliases

# -- sweep point status codes ---------------------------------------------------------------

STATUS_OK = 0
STATUS_DIVERGED = 1

# -- labels ---------------------------------------------------------------------------------

CHAOTIC = 'chaotic'
QUASI_PERIODIC = 'quasi-periodic'
UNRESOLVED = 'unresolved'
NONPERIODIC = 'nonperiodic'
DIVERGED = 'diverged'
UNDECIDED = 'undecided'
NONPERIODIC_CLASSES = (CHAOTIC, QUASI_PERIODIC, UNRESOLVED, NONPERIODIC, UNDECIDED)

# -- deciding near zero ---------------------------------------------------------------------

NEAR_RETURN = 10.0          # a return within this many tolerances, not accepted: a near miss
DECIDE_BUDGET = 3           # record doublings an ambiguous point may get (2x, 4x, 8x)
DECIDED, AMBIG_EXPONENT, AMBIG_NEAR_PERIOD, AMBIG_SETTLING, AMBIG_CONTRADICTION = range(5)
AMBIGUITY = {
    DECIDED: 'decided',
    AMBIG_EXPONENT: f'exponent within {SIGMA:g} standard errors of an edge of the zero band',
    AMBIG_NEAR_PERIOD: f'no period, but a return within {NEAR_RETURN:g} tolerances',
    AMBIG_SETTLING: 'no period, section points still contracting',
    AMBIG_CONTRADICTION: 'a period, but a chaotic exponent',
}

REGIMES = ('no impact', 'single-sided impact', 'double-sided impact')
NO_IMPACT, SINGLE_SIDED, DOUBLE_SIDED = REGIMES
REGIME_MEANING = {
    NO_IMPACT: 'the teeth stay in drive-side contact',
    SINGLE_SIDED: 'the drive-side teeth separate; no back-side contact',
    DOUBLE_SIDED: 'back-side impacts as well as drive-side separation',
}
SEPARATION_KINDS = ('drive_contact_loss', 'drive_impact')
BACK_KINDS = ('back_impact',)


def periodic_label(n: int) -> str:
    """Sweep label of an nT orbit: '1T', '2T', ..."""
    return f'{int(n)}T'


def long_label(label: str) -> str:
    """The report's wording of a label: 'nT' becomes 'nT-periodic', the others stay."""
    return f'{label}-periodic' if label.endswith('T') and is_periodic(label) else label


def is_periodic(label: str) -> bool:
    """True for 'nT' (and 'nT-periodic')."""
    return label.removesuffix('-periodic').endswith('T')


def period_of(label: str) -> int:
    """n of an 'nT' label (0 for the others)."""
    return int(label.removesuffix('-periodic')[:-1]) if is_periodic(label) else 0


# -- the section's spread ---------------------------------------------------------------------

def spread(d: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Larger of the two coordinate ranges of section points, along the last axis.

    The distance scale of a set of section points (NaN padding ignored; all-NaN rows give
    NaN): period tolerances and the settling test are relative to it.
    """
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)     # all-NaN rows: diverged points
        sd = np.nanmax(d, axis=-1) - np.nanmin(d, axis=-1)
        sv = np.nanmax(v, axis=-1) - np.nanmin(v, axis=-1)
    return np.fmax(sd, sv)


def spread_ratio(d: np.ndarray, v: np.ndarray,
                 count: Optional[np.ndarray] = None) -> np.ndarray:
    """Spread of the later half of the section points over that of the earlier half.

    Along the last axis; ``count`` gives the valid points per row (default: all).  Below
    SETTLING_RATIO the points still contract towards an attractor smaller than they show.
    An earlier half of fewer than 4 points, or of zero spread, gives NaN (no judgement).
    """
    d = np.asarray(d, dtype=float)
    v = np.asarray(v, dtype=float)
    width = d.shape[-1]
    cnt = np.full(d.shape[:-1], width) if count is None else np.asarray(count)
    half = (cnt // 2)[..., None]
    k = np.arange(width)
    first = np.where(k < half, 1.0, np.nan)
    second = np.where((k >= half) & (k < cnt[..., None]), 1.0, np.nan)
    a = spread(d * first, v * first)
    b = spread(d * second, v * second)
    with np.errstate(invalid='ignore', divide='ignore'):
        out = np.where((half[..., 0] >= 4) & (a > 0), b / a, np.nan)
    return out[()] if out.ndim == 0 else out


def is_settling(ratio: float) -> bool:
    """Section points still contracting (NaN: not judged, so not settling)."""
    return bool(ratio < SETTLING_RATIO)


# -- motion ---------------------------------------------------------------------------------

def exponent_band(stderr: float) -> float:
    """Half-width of the zero band of an exponent with this standard error."""
    return max(LYAP_CHAOS, SIGMA * stderr) if math.isfinite(stderr) else LYAP_CHAOS


def is_chaotic_exponent(lam: float, stderr: float) -> bool:
    """A positive exponent beyond both LYAP_CHAOS and SIGMA standard errors."""
    return math.isfinite(lam) and lam > exponent_band(stderr)


def motion(period: int, lam: float = math.nan, stderr: float = math.nan,
           ratio: float = math.nan, status: int = STATUS_OK) -> str:
    """The label of one run or sweep point ('nT', 'chaotic', ... see the module docstring).

    ``period``: from ``poincare.detect_periods`` (n > 0, 0 = none up to N_MAX, -1 = no
    points); ``lam``/``stderr``: largest exponent per mesh period (NaN = not computed);
    ``ratio``: :func:`spread_ratio` of the section points.
    """
    if status != STATUS_OK or period < 0:
        return DIVERGED
    if period > 0:
        return periodic_label(period)
    if not math.isfinite(lam):
        return NONPERIODIC
    band = exponent_band(stderr)
    if lam > band:
        return CHAOTIC
    if lam < -band or is_settling(ratio):
        return UNRESOLVED
    return QUASI_PERIODIC


def exponent_side(lam: float, stderr: float) -> Optional[int]:
    """+1 (chaotic), 0 (zero), -1 (negative) or None (cannot tell at SIGMA standard errors).

    The exponent's interval lam +- SIGMA x stderr must lie wholly beyond +LYAP_CHAOS,
    wholly inside [-LYAP_CHAOS, +LYAP_CHAOS] or wholly below -LYAP_CHAOS.  A torus' exponent
    is zero, so "within SIGMA standard errors of zero" alone would never let it decide; it is
    the band's edges the interval must not straddle.  No standard error: no decision.
    """
    if not (math.isfinite(lam) and math.isfinite(stderr)):
        return None
    lo, hi = lam - SIGMA * stderr, lam + SIGMA * stderr
    if lo > LYAP_CHAOS:
        return 1
    if hi < -LYAP_CHAOS:
        return -1
    if lo >= -LYAP_CHAOS and hi <= LYAP_CHAOS:
        return 0
    return None


def ambiguity(period: int, lam: float, stderr: float, ratio: float = math.nan,
              near: float = math.inf, status: int = STATUS_OK) -> int:
    """Why a point's evidence cannot decide its class (DECIDED = 0 when it can).

    ``near``: the smallest return residual over its tolerance (:func:`poincare.near_return`).
    A period decides unless the exponent is confidently chaotic; without one, the exponent
    must decide (:func:`exponent_side`), and a zero or negative one only counts once the
    section has neither a near-miss return nor still-contracting points.  Diverged points are
    decided (diverged).
    """
    if status != STATUS_OK or period < 0:
        return DECIDED
    if period > 0:
        return AMBIG_CONTRADICTION if exponent_side(lam, stderr) == 1 else DECIDED
    side = exponent_side(lam, stderr)
    if side is None:
        return AMBIG_EXPONENT
    if side == 1:
        return DECIDED
    if near <= NEAR_RETURN:
        return AMBIG_NEAR_PERIOD
    if is_settling(ratio):
        return AMBIG_SETTLING
    return DECIDED


def decided_motion(period: int, lam: float, stderr: float, ratio: float = math.nan,
                   near: float = math.inf, status: int = STATUS_OK) -> str:
    """:func:`motion` if the evidence decides (:func:`ambiguity`), else UNDECIDED."""
    if ambiguity(period, lam, stderr, ratio, near, status) != DECIDED:
        return UNDECIDED
    return motion(period, lam, stderr, ratio, status)


def label_points(period: np.ndarray, lyap: Optional[np.ndarray], status: np.ndarray,
                 spread_ratio: Optional[np.ndarray] = None) -> list:
    """:func:`motion` of every sweep point (``lyap``: (n, 2) exponent and standard error)."""
    out = []
    for k in range(len(period)):
        lam, err = (math.nan, math.nan) if lyap is None else (float(lyap[k][0]),
                                                              float(lyap[k][1]))
        ratio = math.nan if spread_ratio is None else float(spread_ratio[k])
        out.append(motion(int(period[k]), lam, err, ratio, int(status[k])))
    return out


def spectrum_consistency(period: int, check: Optional[dict], aliased: bool,
                         chaotic_exponent: bool) -> Optional[bool]:
    """Does the rest of the evidence agree with the section's verdict?

    For a periodic section: False if the exponent says chaos, else the spectral period check
    (None when the spectrum cannot tell: aliased, or no check made).  Without a period:
    None if aliased, else True (nothing to contradict).
    """
    if period > 0:
        if chaotic_exponent:
            return False
        return None if check is None else bool(check['agrees'])
    return None if aliased else True


# -- impacts --------------------------------------------------------------------------------

def impact_regime(counts: Mapping[str, int], separated: bool = False) -> str:
    """Regime from mesh event counts by kind name (and whether any sample shows delta < b)."""
    if any(counts.get(k, 0) for k in BACK_KINDS):
        return DOUBLE_SIDED
    if separated or any(counts.get(k, 0) for k in SEPARATION_KINDS):
        return SINGLE_SIDED
    return NO_IMPACT


def thresholds(rtol: float, atol: float, n_max: int) -> dict:
    """Every threshold of a classification, for the report (section ones as used)."""
    return {'section_rtol': rtol, 'section_atol_bc': atol, 'n_max': n_max,
            'lyapunov_chaos_per_period': LYAP_CHAOS, 'sigma': SIGMA,
            'settling_spread_ratio': SETTLING_RATIO,
            'spectrum_lattice_fraction': SPECTRUM_LATTICE_FRACTION,
            'min_samples_per_mesh_period': MIN_SAMPLES_PER_PERIOD,
            'near_return_tolerances': NEAR_RETURN, 'decide_budget_doublings': DECIDE_BUDGET}
