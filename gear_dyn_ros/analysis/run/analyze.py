"""Analysis of one run: section, spectrum, impacts, largest Lyapunov exponent, classification.

Recordings and direct Simulator runs are turned into the same :class:`RunArrays` (SI arrays as
the ROS interface carries them) and go through the one function :func:`analyze_arrays`, so a
recording and a direct run with the same parameters are analysed identically.

The steps, each a function below or, where a compact recording's analysis takes the same step,
in :mod:`.segments`: drop the transient (:func:`_analysis_window`), find the period of the
Poincare points (:func:`_section`), take the spectrum over whole mesh periods and check it
against that period (:func:`_spectrum`), estimate the largest Lyapunov exponent from the model
(:func:`_exponent`), count the contact events (:func:`_impacts`), and label the motion
(:func:`_classification`).  The labels, regimes and every threshold are those of
:mod:`classify`; the evidence is kept in the report.  An nT period found in the section must be
confirmed by the spectrum over a multiple of n mesh periods (power on the omega_h/n lattice,
and for n > 1 sub-harmonic lines whose j have no common factor with n) unless the recording
cannot resolve the mesh frequency.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...model import CHANNEL_NAMES, KIND_NAMES, Simulator
from ...model.derived import derive
from ...model.layout import N_STATE
from ...model.params import GearParams, PARAM_NAMES
from ...model.params_file import to_gear_params
from ...dynamics import classify as cl
from ...dynamics import poincare as pc
from ...dynamics.lyapunov import gear_exponent
from ...dynamics.spectrum import amplitude_spectrum, find_lines, Spectrum, spectral_period_check
from .segments import (_classification, _section, _spectrum_periods, contact_counts,
                       decide_exponent, DEFAULT_TRANSIENT, report_head, segment_bounds,
                       window_start)
from .segments import IMPACT_KINDS  # noqa: F401 (re-exported)


@dataclass
class RunArrays:
    """One segment of constant parameters, in SI, as the ROS topics carry it."""

    params: GearParams
    t: np.ndarray                       # sample times [s]
    delta: np.ndarray                   # [m]
    delta_dot: np.ndarray               # [m/s]
    positions: Optional[np.ndarray]     # (n, 7) [m]: delta, x1, y1, z1, x2, y2, z2
    velocities: Optional[np.ndarray]    # (n, 7) [m/s]
    poincare_t: np.ndarray              # [s]
    poincare_delta: np.ndarray          # [m]
    poincare_delta_dot: np.ndarray      # [m/s]
    event_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    event_kind: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    event_channel: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    event_velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_start: float = 0.0                # segment start [s] (the transient counts from here)
    t_end: float = math.inf
    mesh_force: Optional[np.ndarray] = None     # [N]
    source: str = ''
    changes: Dict[str, Any] = field(default_factory=dict)
    sample_rate: Optional[float] = None         # [Hz], when the source states it

    def window(self, t0: float, t1: float) -> 'RunArrays':
        """The part of the run in [t0, t1)."""
        s = (self.t >= t0) & (self.t < t1)
        q = (self.poincare_t >= t0) & (self.poincare_t < t1)
        e = (self.event_t >= t0) & (self.event_t < t1)
        pick = (lambda a, m: None if a is None else a[m])
        return RunArrays(
            params=self.params, t=self.t[s], delta=self.delta[s], delta_dot=self.delta_dot[s],
            positions=pick(self.positions, s), velocities=pick(self.velocities, s),
            poincare_t=self.poincare_t[q], poincare_delta=self.poincare_delta[q],
            poincare_delta_dot=self.poincare_delta_dot[q], event_t=self.event_t[e],
            event_kind=self.event_kind[e], event_channel=self.event_channel[e],
            event_velocity=self.event_velocity[e], t_start=max(self.t_start, t0),
            t_end=min(self.t_end, t1), mesh_force=pick(self.mesh_force, s),
            source=self.source, changes=dict(self.changes), sample_rate=self.sample_rate)


# -- sources ----------------------------------------------------------------------------------

def simulate_arrays(params: GearParams, duration: float, sample_rate: Optional[float] = None,
                    chunk_s: float = 0.02) -> RunArrays:
    """A direct Simulator run from static equilibrium (t = 0), as :class:`RunArrays`.

    ``sample_rate`` defaults to 64 samples per mesh period.
    """
    d = derive(params)
    fs = float(sample_rate) if sample_rate else 64.0 * d.mesh_frequency_hz
    sim = Simulator(params, sample_rate=fs, events=True)
    parts = []
    left = duration
    while left > 1e-15:
        step = min(chunk_s, left)
        parts.append(sim.advance(step))
        left -= step
        if parts[-1].diverged:
            break
    cat = (lambda f: np.concatenate([f(c) for c in parts]) if parts else np.zeros(0))
    t = cat(lambda c: c.samples.t)
    pos = np.concatenate([np.column_stack([c.samples.delta, c.samples.disp]) for c in parts])
    vel = np.concatenate([np.column_stack([c.samples.delta_dot, c.samples.vel])
                          for c in parts])
    kinds = cat(lambda c: c.events.kind).astype(int)
    chans = cat(lambda c: c.events.channel).astype(int)
    return RunArrays(
        params=params, t=t, delta=pos[:, 0], delta_dot=vel[:, 0], positions=pos,
        velocities=vel, poincare_t=cat(lambda c: c.poincare.t),
        poincare_delta=cat(lambda c: c.poincare.delta),
        poincare_delta_dot=cat(lambda c: c.poincare.delta_dot),
        event_t=cat(lambda c: c.events.t),
        event_kind=np.array([KIND_NAMES[k] for k in kinds], dtype=object),
        event_channel=np.array([CHANNEL_NAMES[c] for c in chans], dtype=object),
        event_velocity=cat(lambda c: c.events.velocity), t_start=0.0, t_end=sim.t,
        mesh_force=cat(lambda c: c.samples.mesh_force), source='simulator', sample_rate=fs)


def recording_segments(path: str, split_on: Sequence[str] = ()) -> List[RunArrays]:
    """Read an MCAP run and cut it at every change of a model parameter (or sample_rate)."""
    from ...recording.reader import RunReader     # late: the analysis works without it
    with RunReader(path) as run:
        values = dict(run.parameters)
        changes = list(run.parameter_changes())
        s = run.samples()
        p = run.poincare()
        e = run.events()
    bounds = segment_bounds(values, changes, set(PARAM_NAMES) | {'sample_rate'} | set(split_on))
    t_first = float(s.t[0]) if len(s.t) else 0.0
    out = []
    for k, (t0, change) in enumerate(bounds):
        values.update(change)
        t1 = bounds[k + 1][0] if k + 1 < len(bounds) else math.inf
        seg = RunArrays(
            params=to_gear_params(values), t=np.asarray(s.t, float),
            delta=np.asarray(s.delta, float), delta_dot=np.asarray(s.delta_dot, float),
            positions=np.asarray(s.positions, float), velocities=np.asarray(s.velocities, float),
            poincare_t=np.asarray(p.t, float), poincare_delta=np.asarray(p.delta, float),
            poincare_delta_dot=np.asarray(p.delta_dot, float), event_t=np.asarray(e.t, float),
            event_kind=np.asarray(e.kind, dtype=object),
            event_channel=np.asarray(e.channel, dtype=object),
            event_velocity=np.asarray(e.velocity, float), t_start=max(t0, t_first),
            mesh_force=np.asarray(s.mesh_force, float), source=path, changes=change,
            sample_rate=(float(values['sample_rate']) if 'sample_rate' in values else None))
        seg = seg.window(max(t0, t_first), t1)
        if seg.t.size:
            out.append(seg)
    return out


# -- the analysis -------------------------------------------------------------------------------

def _state_at_sample(run: RunArrays, k: int) -> Optional[np.ndarray]:
    """Full model state at sample k from positions/velocities and the section times.

    The mesh counter is not recorded: the state starts at cycle 0 (tooth 0 in mesh)."""
    if run.positions is None or run.velocities is None:
        return None
    d = derive(run.params)
    before = run.poincare_t[run.poincare_t <= run.t[k]]
    if before.size == 0:
        return None
    phi = (run.params.omega_h * d.omega_n * (run.t[k] - before[-1])) % (2.0 * math.pi)
    y = np.zeros(N_STATE)
    y[0:6] = run.positions[k, 1:7] / d.b_c
    y[6] = run.positions[k, 0] / d.b_c
    y[7:13] = run.velocities[k, 1:7] / (d.b_c * d.omega_n)
    y[13] = run.velocities[k, 0] / (d.b_c * d.omega_n)
    y[14] = phi
    return y


def _impacts(run: RunArrays, periods: float, backlash_m: float) -> dict:
    """Tooth-contact statistics by kind and the impact regime (``classify.impact_regime``)."""
    d_min = float(np.min(run.delta)) if run.delta.size else math.nan
    separated = np.abs(run.delta) < backlash_m
    counts, vel, bearing = contact_counts(run.event_kind, run.event_channel,
                                          run.event_velocity)
    regime = cl.impact_regime(counts, separated=bool(d_min < backlash_m))
    return {
        'regime': regime, 'regime_meaning': cl.REGIME_MEANING[regime], 'counts': counts,
        'per_mesh_period': {k: v / periods for k, v in counts.items()},
        'mean_impact_speed_m_per_s': vel, 'bearing_contacts': bearing,
        'delta_min_m': d_min, 'half_backlash_m': backlash_m,
        'max_separation_m': max(0.0, backlash_m - d_min) if math.isfinite(d_min) else None,
        'separated_time_fraction': float(np.mean(separated)) if separated.size else None,
    }


@dataclass
class _Window:
    """The analysed part of a segment: after the transient, in whole mesh periods."""

    run: RunArrays
    t0: float                   # analysis start [s]
    periods: float              # mesh periods available from the first sample
    whole_periods: int
    notes: List[str]


def _analysis_window(run: RunArrays, transient_periods: int, period: float) -> _Window:
    """Drop the transient (or, for a short segment, its first half)."""
    t_end = float(run.t[-1]) if run.t.size else run.t_start
    t0, notes = window_start(run.t_start, t_end, transient_periods, period)
    win = run.window(t0, math.inf)
    avail = (t_end - float(win.t[0])) / period if win.t.size else 0.0
    return _Window(win, t0, avail, int(math.floor(avail + 1e-9)), notes)


def _broadband_fraction(spec: Spectrum, lines: List[dict]) -> float:
    """Share of the (non-DC) power outside the lines (each line with its two neighbours)."""
    a2 = spec.amplitude[1:] ** 2
    if np.sum(a2) <= 0:
        return 0.0
    line_power = 0.0
    for ln in lines:
        k = ln['bin']
        line_power += float(np.sum(spec.amplitude[max(1, k - 1):k + 2] ** 2))
    return 1.0 - min(1.0, line_power / float(np.sum(a2)))


def _spectrum(w: _Window, x: np.ndarray, n: int, period: float, max_ratio: float,
              sample_rate: Optional[float]) -> Tuple[Spectrum, dict]:
    """Spectrum of delta/b_c over whole (n-multiple) mesh periods and the period check."""
    win = w.run
    spec = amplitude_spectrum(win.t, x, period, _spectrum_periods(n, w.whole_periods),
                              float(win.t[0]), max_ratio)
    lines = find_lines(spec, 1e-3)
    fs = sample_rate or 1.0 / float(np.median(np.diff(win.t)))
    per_period = fs * period
    aliased = per_period < cl.MIN_SAMPLES_PER_PERIOD
    if aliased:
        w.notes.append(f'{fs:g} Hz is {per_period:.2f} samples per mesh period: the spectrum '
                       f'above {0.5 * per_period:.2f} omega_h folds back (aliasing), so it is '
                       f'not used to confirm the period; Poincare points are exact regardless')
    check = (spectral_period_check(spec, n, cl.SPECTRUM_LATTICE_FRACTION)
             if n > 0 and not aliased else None)
    return spec, {'lines': lines, 'check': check, 'aliased': aliased,
                  'samples_per_mesh_period': per_period, 'sample_rate_hz': fs,
                  'nyquist_ratio': 0.5 * per_period,
                  'broadband_fraction': _broadband_fraction(spec, lines)}


def _exponent(w: _Window, params: GearParams, periods: int,
              discard: int) -> Optional[Dict[str, Any]]:
    """Largest Lyapunov exponent from the model, started at the first sample after a section."""
    win = w.run
    if periods <= 0:
        return None
    k0 = int(np.searchsorted(win.t, win.poincare_t[0])) if win.poincare_t.size else 0
    y0 = _state_at_sample(win, min(k0, win.t.size - 1)) if win.t.size else None
    if y0 is None:
        w.notes.append('no bearing states in the run: exponent not computed')
        return None
    return gear_exponent(params, y0, periods, discard)


def _response_si(win: RunArrays) -> dict:
    """Extremes and RMS of the response in SI."""
    force = win.mesh_force if win.mesh_force is not None and win.mesh_force.size else None
    return {
        'delta_min_m': float(np.min(win.delta)), 'delta_max_m': float(np.max(win.delta)),
        'delta_rms_m': float(np.sqrt(np.mean(win.delta ** 2))),
        'delta_dot_max_abs_m_per_s': float(np.max(np.abs(win.delta_dot))),
        'mesh_force_min_N': float(np.min(force)) if force is not None else None,
        'mesh_force_max_N': float(np.max(force)) if force is not None else None,
    }


def analyze_arrays(run: RunArrays, transient_periods: int = DEFAULT_TRANSIENT,
                   lyapunov_periods: int = 1000, lyapunov_discard: int = 50,
                   n_max: int = pc.N_MAX, rtol: float = pc.RTOL, atol: float = pc.ATOL,
                   max_ratio: float = 4.0, decide: int = 0) -> Dict[str, Any]:
    """Analyse one constant-parameter segment; returns the JSON-ready report plus ``_plot``.

    ``decide`` > 0: an exponent that keeps the run from deciding is rerun over 2x, 4x, ...
    the periods (that many doublings); a run still ambiguous is 'undecided'
    (segments.decide_exponent).
    """
    params = run.params
    d = derive(params)
    b_c, w_n, period = d.b_c, d.omega_n, d.mesh_period
    w = _analysis_window(run, transient_periods, period)
    win = w.run
    D = win.poincare_delta / b_c
    V = win.poincare_delta_dot / (b_c * w_n)
    section = _section(D, V, n_max, rtol, atol)
    x = win.delta / b_c
    spec, spectral = _spectrum(w, x, section['period'], period, max_ratio, run.sample_rate)
    lyap = _exponent(w, params, lyapunov_periods, lyapunov_discard)
    reruns = None
    if decide and lyap is not None:     # no exponent asked for: the plain classification
        lyap, reruns = decide_exponent(
            section, lyap, lambda n: _exponent(w, params, n, lyapunov_discard),
            lyapunov_periods, decide)
    imp = _impacts(win, w.periods, params.half_backlash)
    classification = _classification(section, lyap, spectral, imp['regime'],
                                     rtol, atol, n_max, reruns)
    t_end = float(run.t[-1]) if run.t.size else run.t_start
    report = {
        **report_head(run.source, run.t_start, t_end, w.t0, transient_periods, w.periods,
                      run.changes, params, classification, section, D, V),
        'spectrum': {'signal': 'delta/b_c', 'n_periods': spec.n_periods, 'window': 'hann',
                     'bin_width_ratio': spec.bin_width, 'mean': spec.mean,
                     'lines': [{**ln, 'frequency_hz': ln['ratio'] * d.mesh_frequency_hz,
                                'amplitude_m': ln['amplitude'] * b_c}
                               for ln in spectral['lines']],
                     'broadband_fraction': spectral['broadband_fraction'],
                     'period_check': spectral['check'],
                     'samples_per_mesh_period': spectral['samples_per_mesh_period'],
                     'sample_rate_hz': spectral['sample_rate_hz'],
                     'nyquist_ratio': spectral['nyquist_ratio'],
                     'aliased': spectral['aliased']},
        'lyapunov': lyap,
        'impacts': imp,
        'response_si': _response_si(win),
        'notes': w.notes,
    }
    report['_plot'] = {'tau': win.t * w_n, 'D': x, 'Ddot': win.delta_dot / (b_c * w_n),
                       'PD': D, 'PV': V, 'ratio': spec.ratio, 'amp': spec.amplitude,
                       'period_tau': period * w_n,
                       'label': classification['motion'], 'omega_h': params.omega_h,
                       'mesh_frequency_hz': d.mesh_frequency_hz,
                       'samples_per_mesh_period': spectral['samples_per_mesh_period'],
                       'sample_rate_hz': spectral['sample_rate_hz']}
    return report


def public(report: Dict[str, Any]) -> Dict[str, Any]:
    """The report without its plotting arrays (what goes into the JSON file)."""
    return {k: v for k, v in report.items() if not k.startswith('_')}


def analyze_direct(params: GearParams, periods: int = 600, sample_rate: Optional[float] = None,
                   **kw: Any) -> Dict[str, Any]:
    """Simulate ``periods`` mesh periods from rest and analyse them."""
    duration = periods * derive(params).mesh_period
    return analyze_arrays(simulate_arrays(params, duration, sample_rate), **kw)


def analyze_recording(path: str, **kw: Any) -> List[Dict[str, Any]]:
    """One report per constant-parameter segment of an MCAP recording (a compact one, with
    no full-rate samples, goes through :mod:`.compact`)."""
    from ...recording.reader import RunReader
    from .compact import analyze_compact_recording, is_compact
    with RunReader(path) as run:
        compact = is_compact(run)
    if compact:
        return analyze_compact_recording(path, **kw)
    return [analyze_arrays(seg, **kw) for seg in recording_segments(path)]
