"""Analysis of a compact recording: DAQ channels, events and section points, no ~/samples.

A ``record_topics = compact`` file (docs/reference/recording.md) holds what a monitoring stack
keeps: the anti-aliased DAQ channels at daq_rate, every contact event and every Poincare section
point, exactly.  What each part of the analysis can use:

* **Section and period** from the section points: exact, the same as a full recording.
* **Impact regime** from the events: every crossing of the clearance is an event with its
  exact time, so counts by kind give the regime; the teeth "separate" when a drive-side
  contact-loss or impact event occurs (a full recording also looks at the samples' minimum of
  delta; the events cover every such crossing).
* **Spectrum** from the DAQ channels (the mesh force by default), only within the DAQ's flat
  band (0.45 daq_rate): above it the anti-alias filter removed the content, so nothing is
  drawn or claimed there.  The direct-run counterpart is :func:`band_spectrum` of the same
  signal from a ``Simulator`` run (test_analyze_compact).
* **Largest Lyapunov exponent** (chaotic or quasi-periodic when no period is found) needs a
  full state on the attractor, which the file does not hold.  The model is deterministic and
  the node integrates on an absolute step grid, so the state is recovered by integrating the
  recorded parameter history from static equilibrium (the node's start), and checked against
  the recorded section points (must agree to 1e-9 b_c).  When the check fails (a recording
  started mid-run, a divergence reset), the exponent starts from the first analysed section
  point with the bearings at static equilibrium, and the report says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ...model import Simulator
from ...model.derived import derive, static_equilibrium
from ...model.layout import D as I_DELTA, V_D as I_DELTA_DOT
from ...model.params import GearParams
from ...model.params_file import to_gear_params
from ...sensors.fir import DEFAULT_PASSBAND
from ...dynamics import classify as cl
from ...dynamics import poincare as pc
from ...dynamics.lyapunov import gear_exponent
from ...dynamics.spectrum import amplitude_spectrum, find_lines, Spectrum, spectral_period_check
from .segments import (_classification, _section, _spectrum_periods, contact_counts,
                       decide_exponent, report_head, segment_bounds, window_start)

REPLAY_TOLERANCE_BC = 1e-9      # replayed vs recorded section point, in b_c
REPLAY_RATE = 1000.0            # [Hz] sample grid of the replay (only its state is used)
SPECTRUM_SIGNAL = 'mesh_force'


@dataclass
class CompactRun:
    """One constant-parameter segment of a compact recording, in SI."""

    params: GearParams
    poincare_t: np.ndarray
    poincare_delta: np.ndarray
    poincare_delta_dot: np.ndarray
    event_t: np.ndarray
    event_kind: np.ndarray
    event_channel: np.ndarray
    event_velocity: np.ndarray
    event_delta: np.ndarray
    daq_t: np.ndarray
    daq: Dict[str, np.ndarray]
    t_start: float
    t_end: float
    source: str = ''
    changes: Dict[str, Any] = field(default_factory=dict)
    history: List[Tuple[float, Dict[str, Any]]] = field(default_factory=list)
    values0: Dict[str, Any] = field(default_factory=dict)   # parameters at the file's start


def is_compact(run: Any) -> bool:
    """A RunReader without full-rate samples but with section points (and maybe DAQ)."""
    from ...recording.reader import POINCARE_TOPIC, SAMPLES_TOPIC
    return SAMPLES_TOPIC not in run.topics and POINCARE_TOPIC in run.topics


def compact_segments(path: str) -> List[CompactRun]:
    """Read a compact recording and cut it at every change of a model parameter."""
    from ...model.params import PARAM_NAMES
    from ...recording.reader import RunReader
    with RunReader(path) as run:
        values = dict(run.parameters)
        changes = list(run.parameter_changes())
        p = run.poincare()
        e = run.events()
        q = run.daq()
    bounds = segment_bounds(values, changes, set(PARAM_NAMES))
    t_first = min([float(a[0]) for a in (p.t, q.t, e.t) if len(a)] or [0.0])
    t_last = max([float(a[-1]) for a in (p.t, q.t, e.t) if len(a)] or [0.0])
    out = []
    seg_values = dict(values)
    history = [(t, c) for t, c in bounds[1:]]
    for k, (t0, change) in enumerate(bounds):
        seg_values.update(change)
        lo = max(t0, t_first)
        hi = bounds[k + 1][0] if k + 1 < len(bounds) else math.inf
        sp = (p.t >= lo) & (p.t < hi)
        se = (e.t >= lo) & (e.t < hi)
        sq = (q.t >= lo) & (q.t < hi)
        if not np.any(sp):
            continue
        out.append(CompactRun(
            params=to_gear_params(seg_values), poincare_t=p.t[sp], poincare_delta=p.delta[sp],
            poincare_delta_dot=p.delta_dot[sp], event_t=e.t[se],
            event_kind=np.asarray(e.kind, dtype=object)[se],
            event_channel=np.asarray(e.channel, dtype=object)[se],
            event_velocity=e.velocity[se], event_delta=e.delta[se], daq_t=q.t[sq],
            daq={n: np.asarray(v, dtype=np.float64)[sq] for n, v in q.channels.items()},
            t_start=lo, t_end=min(hi, t_last), source=path, changes=change,
            history=[h for h in history if h[0] <= lo], values0=dict(values)))
    return out


# -- spectrum within the DAQ band ----------------------------------------------------------

def band_limit_ratio(daq_rate: float, mesh_frequency_hz: float,
                     passband: float = DEFAULT_PASSBAND) -> float:
    """Top of the DAQ's flat band as a multiple of the mesh frequency."""
    return passband * daq_rate / mesh_frequency_hz


def band_spectrum(t: np.ndarray, x: np.ndarray, params: GearParams, t0: float,
                  n_periods: int, band_ratio: float) -> Spectrum:
    """Hann spectrum of x(t) over ``n_periods`` mesh periods from t0, up to ``band_ratio``.

    The one function both a compact recording's DAQ channel and a direct run's samples of the
    same quantity go through, so their spectra compare bin by bin.
    """
    period = derive(params).mesh_period
    return amplitude_spectrum(t, x, period, n_periods, t0, band_ratio)


# -- state for the exponent ----------------------------------------------------------------

def replayed_state(seg: CompactRun, t_target: float) -> Tuple[Optional[np.ndarray], float]:
    """The model state just after the recorded section point at ``t_target``, by integrating
    the recorded parameter history from static equilibrium, and the replay's disagreement
    with that section point [b_c] (inf when the replay cannot be made)."""
    try:
        params0 = to_gear_params(seg.values0)
        sim = Simulator(params0, sample_rate=REPLAY_RATE, events=False)
        values = dict(seg.values0)
        for t_c, change in seg.history:
            if t_c > t_target:
                break
            left = t_c - sim.t - 0.5 * sim.step / sim.derived.omega_n
            if left > 0:
                sim.advance(left)
            values.update(change)
            sim.apply_params(to_gear_params(values))
        left = t_target - sim.t - 0.5 * sim.step / sim.derived.omega_n
        chunk = sim.advance(max(left, 0.0))
        # one step more: the section point at t_target lies in it
        last = sim.advance(0.5 * sim.step / sim.derived.omega_n)
    except (ValueError, KeyError, TypeError):
        return None, math.inf
    pts_t = np.concatenate([chunk.poincare.t, last.poincare.t])
    pts_d = np.concatenate([chunk.poincare.delta, last.poincare.delta])
    if not pts_t.size or chunk.diverged or last.diverged:
        return None, math.inf
    k = int(np.argmin(np.abs(pts_t - t_target)))
    rec = int(np.argmin(np.abs(seg.poincare_t - t_target)))
    b_c = sim.derived.b_c
    err = abs(pts_d[k] - seg.poincare_delta[rec]) / b_c
    if abs(pts_t[k] - t_target) > 1e-6 * sim.derived.mesh_period:
        err = math.inf
    return sim.state, float(err)


def _section_state(seg: CompactRun, k: int) -> np.ndarray:
    """Section point k with the bearings at static equilibrium (phi = 0): the fallback."""
    d = derive(seg.params)
    y = static_equilibrium(seg.params)
    y[I_DELTA] = seg.poincare_delta[k] / d.b_c
    y[I_DELTA_DOT] = seg.poincare_delta_dot[k] / (d.b_c * d.omega_n)
    return y


# -- the analysis --------------------------------------------------------------------------

def _impacts(seg: CompactRun, t0: float, periods: float, backlash_m: float) -> dict:
    sel = seg.event_t >= t0
    kinds, chans = seg.event_kind[sel], seg.event_channel[sel]
    vel = seg.event_velocity[sel]
    counts, speeds, bearing = contact_counts(kinds, chans, vel)
    sec_d = seg.poincare_delta[seg.poincare_t >= t0]
    d_known = np.concatenate([sec_d, seg.event_delta[sel]])
    d_min = float(np.min(d_known)) if d_known.size else math.nan
    regime = cl.impact_regime(counts, separated=bool(np.any(sec_d < backlash_m)))
    return {
        'regime': regime, 'regime_meaning': cl.REGIME_MEANING[regime], 'counts': counts,
        'per_mesh_period': {k: v / periods for k, v in counts.items()},
        'mean_impact_speed_m_per_s': speeds, 'bearing_contacts': bearing,
        'delta_min_m': None, 'delta_min_at_sections_and_events_m': d_min,
        'half_backlash_m': backlash_m, 'max_separation_m': None,
        'separated_time_fraction': None,
        'from': 'events (exact times) and section points; no full-rate samples recorded',
    }


def _spectrum(seg: CompactRun, t0: float, n: int, whole: int, max_ratio: float,
              notes: List[str]) -> Tuple[Optional[Spectrum], dict]:
    d = derive(seg.params)
    x = seg.daq.get(SPECTRUM_SIGNAL)
    if x is None or seg.daq_t.size < 8:
        notes.append('no DAQ channels recorded: no spectrum')
        return None, {'aliased': True, 'check': None, 'lines': []}
    rate = 1.0 / float(np.median(np.diff(seg.daq_t)))
    band = band_limit_ratio(rate, d.mesh_frequency_hz)
    top = min(max_ratio, band)
    avail = int(math.floor((float(seg.daq_t[-1]) - t0) / d.mesh_period + 1e-9))
    periods = _spectrum_periods(n, min(whole, avail))
    if periods < 1:
        notes.append('the DAQ channels end before the analysis window: no spectrum')
        return None, {'aliased': True, 'check': None, 'lines': []}
    spec = band_spectrum(seg.daq_t, x, seg.params, t0, periods, top)
    lines = find_lines(spec, 1e-3)
    resolved = band >= 1.0
    if not resolved:
        notes.append(f'DAQ band {DEFAULT_PASSBAND * rate:g} Hz is below the mesh frequency '
                     f'{d.mesh_frequency_hz:.0f} Hz: the spectrum cannot confirm the period')
    check = spectral_period_check(spec, n, cl.SPECTRUM_LATTICE_FRACTION) \
        if n > 0 and resolved else None
    return spec, {'lines': lines, 'check': check, 'aliased': not resolved,
                  'daq_rate_hz': rate, 'band_hz': DEFAULT_PASSBAND * rate,
                  'band_ratio': band, 'top_ratio': top}


def _fold(seg: CompactRun, daq_rate: float) -> Dict[str, Any]:
    """How far down the node's fine grid folds the point-sampled mesh force (measured in
    docs/explanation/stream.md "Virtual sensor channels": -49.5 dB at daq_oversampling 4, 12 dB
    less per doubling)."""
    m = seg.values0.get('daq_oversampling')
    if not isinstance(m, int) or m < 2:
        return {}
    return {'daq_oversampling': m, 'fine_rate_hz': m * daq_rate,
            'fine_grid_fold_db': -49.5 - 12.0 * (math.log2(m) - 2.0)}


def analyze_compact(seg: CompactRun, transient_periods: int = 300,
                    lyapunov_periods: int = 1000, lyapunov_discard: int = 50,
                    n_max: int = pc.N_MAX, rtol: float = pc.RTOL, atol: float = pc.ATOL,
                    max_ratio: float = 4.0, decide: int = 0) -> Dict[str, Any]:
    """The report of one compact segment, with the keys of ``analyze.analyze_arrays``
    (``decide`` as there)."""
    params = seg.params
    d = derive(params)
    b_c, w_n, period = d.b_c, d.omega_n, d.mesh_period
    t_end = seg.t_end
    t0, short = window_start(seg.t_start, t_end, transient_periods, period)
    notes: List[str] = ['compact recording: section points, events and DAQ channels; no '
                        'full-rate samples (no time history or phase plane of delta)', *short]
    avail = (t_end - t0) / period
    whole = int(math.floor(avail + 1e-9))
    sel = seg.poincare_t >= t0
    D = seg.poincare_delta[sel] / b_c
    V = seg.poincare_delta_dot[sel] / (b_c * w_n)
    section = _section(D, V, n_max, rtol, atol)
    spec, spectral = _spectrum(seg, t0, section['period'], whole, max_ratio, notes)
    lyap, start, reruns = None, None, None
    if lyapunov_periods > 0 and D.size:
        t_sec = float(seg.poincare_t[sel][0])
        y0, err = replayed_state(seg, t_sec)
        start = {'replay_mismatch_b_c': err, 'tolerance_b_c': REPLAY_TOLERANCE_BC}
        if y0 is None or not err <= REPLAY_TOLERANCE_BC:
            y0 = _section_state(seg, int(np.argmax(sel)))
            start['from'] = 'first analysed section point, bearings at static equilibrium'
            notes.append('the recorded parameter history does not reproduce the section '
                         f'points (mismatch {err:.3g} b_c): the exponent starts from the '
                         'first analysed section point with the bearings at rest')
        else:
            start['from'] = 'replay of the recorded parameter history (matches the section)'
        lyap = gear_exponent(params, y0, lyapunov_periods, lyapunov_discard)
        if decide:                      # no exponent asked for: the plain classification
            lyap, reruns = decide_exponent(
                section, lyap, lambda n: gear_exponent(params, y0, n, lyapunov_discard),
                lyapunov_periods, decide)
        lyap['start'] = start
    imp = _impacts(seg, t0, avail, params.half_backlash)
    spectral.setdefault('aliased', True)
    classification = _classification(section, lyap, spectral, imp['regime'], rtol, atol, n_max,
                                     reruns)
    force = seg.daq.get(SPECTRUM_SIGNAL)
    fsel = seg.daq_t >= t0
    report = {
        **report_head(seg.source, seg.t_start, t_end, t0, transient_periods, avail, seg.changes,
                      params, classification, section, D, V),
        'recording': 'compact',
        'spectrum': None if spec is None else {
            'signal': f'{SPECTRUM_SIGNAL} [N] (DAQ channel)', 'n_periods': spec.n_periods,
            'window': 'hann', 'bin_width_ratio': spec.bin_width, 'mean': spec.mean,
            'lines': [{**ln, 'frequency_hz': ln['ratio'] * d.mesh_frequency_hz}
                      for ln in spectral['lines']],
            'period_check': spectral['check'], 'daq_rate_hz': spectral['daq_rate_hz'],
            'band_hz': spectral['band_hz'], 'band_ratio': spectral['band_ratio'],
            'aliased': spectral['aliased'], **_fold(seg, spectral['daq_rate_hz'])},
        'lyapunov': lyap,
        'impacts': imp,
        'response_si': {
            'mesh_force_min_N': float(np.min(force[fsel])) if force is not None
            and np.any(fsel) else None,
            'mesh_force_max_N': float(np.max(force[fsel])) if force is not None
            and np.any(fsel) else None,
            'note': 'mesh force from the DAQ channel (band-limited to 0.45 daq_rate)'},
        'notes': notes,
    }
    report['_plot'] = {
        'compact': True, 'PD': D, 'PV': V, 'period_s': period,
        'daq_t': seg.daq_t[fsel], 'force': None if force is None else force[fsel],
        'ratio': None if spec is None else spec.ratio,
        'amp': None if spec is None else spec.amplitude,
        'event_t': seg.event_t[seg.event_t >= t0],
        'event_kind': seg.event_kind[seg.event_t >= t0],
        'event_channel': seg.event_channel[seg.event_t >= t0],
        'mesh_frequency_hz': d.mesh_frequency_hz,
        'band_ratio': spectral.get('band_ratio'), 'daq_rate_hz': spectral.get('daq_rate_hz')}
    return report


def analyze_compact_recording(path: str, **kw: Any) -> List[Dict[str, Any]]:
    """One report per constant-parameter segment of a compact recording."""
    return [analyze_compact(seg, **kw) for seg in compact_segments(path)]
