"""The NVH part of ``analyze``: order tracking, TSA, condition indicators, Campbell, envelope.

One function, :func:`nvh_analysis`, works on :class:`NvhInput` (a housing acceleration sampled
uniformly, the two shaft angles at its sample times, omega_h at its sample times), which comes
from a direct run (:func:`from_direct`: the unwrapped mesh phase of the Simulator) or from a
recording (:func:`from_recording`: ``~/joint_states`` interpolated with its velocity by
``orders.angle_at``, else the tacho pulses on ``~/events``).  Per shaft: computed order
tracking (``orders.resample_to_angle``), the order spectrum, the time-synchronous average
with its residual and difference signals and the indicators of ``condition.indicators``; for a
run-up (omega_h varying by more than RUN_UP_SPAN) a waterfall and a Campbell PNG with the
mesh orders marked (``campbell``); per bearing, the envelope analysis of its housing
sensors (``envelope``: kurtogram band, squared-envelope spectrum, defect lines against the
recorded ground truth) with its figure.  A recording is read from the anti-aliased ~/daq
channels when it has them (``analyze``'s default; the full-rate ~/samples body accelerations
alias above 25.6 kHz and are not what a housing sensor measures).  docs/nvh.md has the
definitions and choices.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from ...model.derived import derive
from ...model.params import GearParams
from ...model.shafts import GEAR_TEETH, PINION_TEETH
from . import campbell, condition, envelope, orders
from ..errors import AnalysisError

SHAFTS = (('pinion', PINION_TEETH, 256), ('gear', GEAR_TEETH, 1024))   # name, z, samples/rev
RUN_UP_SPAN = 1.05          # max / min omega_h beyond which a run is a run-up (waterfall)
MESH_HARMONICS = 3          # mesh orders drawn on the Campbell diagram
TRANSIENT_PERIODS = 300     # mesh periods (at the first omega_h) left out of the order analysis
MIN_REVOLUTIONS = 4
WATERFALL_SEGMENT = 2048
SIGNAL = 'pinion housing acceleration x [m/s^2]'


@dataclass
class NvhInput:
    """What the NVH analysis needs, all at the signal's sample times."""

    t: np.ndarray               # [s], uniform
    signal: np.ndarray          # housing acceleration [m/s^2]
    pinion_angle: np.ndarray    # unwrapped [rad]
    gear_angle: np.ndarray
    omega_h: np.ndarray         # dimensionless mesh frequency in force at each sample
    omega_n: float              # [rad/s]
    source: str
    angle_source: str
    signal_name: str = SIGNAL
    channels: Optional[Mapping[str, np.ndarray]] = None  # '<shaft>_accel_<axis>' at t
    values: Optional[Mapping[str, Any]] = None          # the run's parameters (ground truth)

    @property
    def fs(self) -> float:
        return float((self.t.size - 1) / (self.t[-1] - self.t[0]))


# -- sources ----------------------------------------------------------------------------------
def phi_total_of(samples: Any) -> np.ndarray:
    """The unwrapped mesh phase of Simulator samples (``Samples.phi_total`` once the model
    has its mesh counter; unwrapping is exact while the phase step stays below pi)."""
    total = getattr(samples, 'phi_total', None)
    return np.asarray(total, dtype=float) if total is not None else np.unwrap(samples.phi)


def from_direct(samples: Any, omega_h: np.ndarray, omega_n: float,
                source: str = 'simulator') -> NvhInput:
    """From concatenated Simulator samples and the omega_h held at each of them."""
    phi = phi_total_of(samples)
    pinion, gear = orders.shaft_angles(phi, PINION_TEETH, GEAR_TEETH)
    acc = np.asarray(samples.acc, float)
    names = [f'{b}_accel_{a}' for b in ('pinion', 'gear') for a in 'xyz']
    return NvhInput(t=np.asarray(samples.t, float), signal=acc[:, 0].copy(),
                    pinion_angle=pinion, gear_angle=gear, omega_h=np.asarray(omega_h, float),
                    omega_n=omega_n, source=source, angle_source='simulator phi_total',
                    channels={n: acc[:, j] for j, n in enumerate(names)})


def simulate(params: GearParams, duration: float, sample_rate: float = 51200.0,
             scenario: Any = None) -> NvhInput:
    """A direct run from rest: constant ``params``, or a scenario (``scenario_run``)."""
    from ...model import Samples, Simulator
    if scenario is not None:
        from ...scenario.offline import iter_scenario
        sim = Simulator(scenario.start_params(), sample_rate=sample_rate)
        chunks, held = [], []
        for chunk, _, _ in iter_scenario(scenario, sim, duration):
            chunks.append(chunk)
            held.append(np.full(len(chunk.samples), sim.params.omega_h))
        source = f'scenario {scenario.source}'
    else:
        sim = Simulator(params, sample_rate=sample_rate)
        chunks = [sim.advance(duration)]
        held = [np.full(len(chunks[0].samples), params.omega_h)]
        source = 'simulator'
    samples = Samples.concat([c.samples for c in chunks])
    return from_direct(samples, np.concatenate(held), sim.derived.omega_n, source)


def _joint_states(run: Any, topic: str) -> Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(t, position (n, 2), velocity (n, 2)) of ~/joint_states, time-sorted, or None."""
    if topic not in run.topics:
        return None
    from ...recording import cdr
    t, pos, vel = [], [], []
    for _, _, msg in run.decoded([topic]):
        names = list(msg.name)
        if names[:2] != ['pinion', 'gear']:
            continue
        t.append(cdr.stamp_ns(msg.header.stamp) * 1e-9)
        pos.append([float(v) for v in list(msg.position)[:2]])
        vel.append([float(v) for v in list(msg.velocity)[:2]])
    if len(t) < 2:
        return None
    order = np.argsort(t, kind='stable')
    return np.asarray(t)[order], np.asarray(pos)[order], np.asarray(vel)[order]


def _omega_h_at(t: np.ndarray, base: float, changes: List[Tuple[float, Dict[str, Any]]]
                ) -> np.ndarray:
    """omega_h in force at times t from the start value and /parameter_events."""
    times = [c_t for c_t, c in changes if 'omega_h' in c]
    values = [float(c['omega_h']) for _, c in changes if 'omega_h' in c]
    if not times:
        return np.full(t.shape, base)
    i = np.searchsorted(np.asarray(times), t, side='right') - 1
    v = np.asarray([base] + values)
    return v[i + 1]


def phase_at(t: np.ndarray, knot_t: np.ndarray, knot_phi: np.ndarray,
             change_t: np.ndarray, change_w: np.ndarray, w0: float, omega_n: float
             ) -> np.ndarray:
    """The unwrapped mesh phase at times t from exact knots (t_i, phi_i) and omega_h's history.

    Why not interpolate the knots: phi' = omega_h omega_n holds exactly between parameter
    changes, and a change of omega_h inside a knot interval bends the phase there (a step from
    1.2 to 1.0 inside one 2.5 ms JointState interval puts a Hermite interpolation 0.07 rad of
    the gear off).  Integrating the held omega_h (steps at the /parameter_events stamps, the
    step boundaries where they applied) from the last knot before t is exact to the ns
    rounding of those stamps.
    """
    order = np.argsort(change_t, kind='stable')
    bt, bw = np.asarray(change_t, float)[order], np.asarray(change_w, float)[order]
    x0 = min(float(np.min(t)), float(np.min(knot_t)))
    edges = np.concatenate([[x0], bt])
    rates = np.concatenate([[w0], bw])
    integral = np.concatenate([[0.0], np.cumsum(rates[:-1] * np.diff(edges))])

    def held_integral(x: np.ndarray) -> np.ndarray:
        j = np.clip(np.searchsorted(edges, x, side='right') - 1, 0, edges.size - 1)
        return integral[j] + rates[j] * (x - edges[j])

    i = np.clip(np.searchsorted(knot_t, t, side='right') - 1, 0, knot_t.size - 1)
    return knot_phi[i] + omega_n * (held_integral(t) - held_integral(knot_t[i]))


def _knots(joints: Any, events: Any) -> Tuple[np.ndarray, np.ndarray, str]:
    """(times, mesh phase) where the recording states the shaft angle exactly."""
    ts, phis, names = [], [], []
    if joints is not None:
        jt, pos, _ = joints
        ts.append(jt)
        phis.append(pos[:, 0] * PINION_TEETH)
        names.append('~/joint_states')
    kinds = np.asarray(events.kind) if events is not None else np.empty(0)
    for kind, z in (('pinion_tacho', PINION_TEETH), ('gear_tacho', GEAR_TEETH)):
        sel = kinds == kind
        if np.any(sel):
            ts.append(np.asarray(events.t)[sel])
            phis.append(np.asarray(events.position)[sel] * z)
            names.append(f'{kind} pulses')
    if not ts:
        return np.empty(0), np.empty(0), ''
    t, phi = np.concatenate(ts), np.concatenate(phis)
    order = np.argsort(t, kind='stable')
    return t[order], phi[order], ' + '.join(names)


def _signals(run: Any, path: str, prefer: str
             ) -> Tuple[np.ndarray, np.ndarray, str, Dict[str, np.ndarray]]:
    """(t, pinion x signal, its name, the accelerometer channels): ``prefer`` 'daq' takes the
    DAQ's when recorded, else the block's body accelerations; 'samples' the other way round."""
    from ...recording.reader import SAMPLES_TOPIC
    has_samples = SAMPLES_TOPIC in run.topics and run.count(SAMPLES_TOPIC) > 0
    daq = run.daq() if prefer == 'daq' or not has_samples else None
    if daq is not None and 'pinion_accel_x' in daq.channels and len(daq) >= 2:
        chans = {k: np.asarray(v, float) for k, v in daq.channels.items() if '_accel_' in k}
        return (np.asarray(daq.t, float), chans['pinion_accel_x'],
                SIGNAL + ' (~/daq pinion_accel_x)', chans)
    if has_samples:
        s = run.samples()
        acc = np.asarray(s.accelerations, float)
        names = [f'{b}_accel_{a}' for b in ('pinion', 'gear') for a in 'xyz']
        chans = {n: acc[:, 1 + j] for j, n in enumerate(names)}
        return (np.asarray(s.t, float), chans['pinion_accel_x'],
                'pinion body acceleration x [m/s^2] (~/samples x1_ddot)', chans)
    raise AnalysisError(f'{path}: neither the DAQ pinion_accel_x nor ~/samples recorded')


def from_recording(path: str, prefer: str = 'samples') -> NvhInput:
    """From an MCAP run: the block's (``prefer`` 'samples') or the DAQ's ('daq', what
    ``analyze`` reads by default) pinion acceleration x and the accelerometer channels, the
    other when only it was recorded; the shaft angles from the exact ones recorded
    (~/joint_states, tacho pulses on ~/events) carried between them by omega_h from
    /parameter_events (:func:`phase_at`)."""
    from ... import contract
    from ...model.params_file import to_gear_params
    from ...recording.reader import RunReader
    node = '/' + contract.NODE_NAME
    with RunReader(path) as run:
        values = dict(run.parameters)
        changes = run.parameter_changes()
        t, x, name, chans = _signals(run, path, prefer)
        joints = _joint_states(run, f'{node}/joint_states')
        events = run.events() if run.count(f'{node}/events') else None
    kt, kphi, how = _knots(joints, events)
    if kt.size < 2:
        raise AnalysisError(f'{path}: neither ~/joint_states nor tacho pulses recorded: no shaft '
                            'angle to track orders on')
    params = to_gear_params(values)
    omega_n = derive(params).omega_n
    keep = (t >= kt[0]) & (t <= kt[-1])
    t, x = t[keep], x[keep]
    chans = {k: v[keep] for k, v in chans.items()}
    w_t = np.array([c_t for c_t, c in changes if 'omega_h' in c])
    w_v = np.array([float(c['omega_h']) for _, c in changes if 'omega_h' in c])
    phi = phase_at(t, kt, kphi, w_t, w_v, float(params.omega_h), omega_n)
    return NvhInput(t=t, signal=x, pinion_angle=phi / PINION_TEETH,
                    gear_angle=phi / GEAR_TEETH,
                    omega_h=_omega_h_at(t, float(params.omega_h), changes), omega_n=omega_n,
                    source=path, angle_source=how + ', carried by omega_h from '
                    '/parameter_events', signal_name=name, channels=chans, values=values)


# -- the analysis -----------------------------------------------------------------------------
def _order_summary(spec: orders.OrderSpectrum, teeth: int) -> Dict[str, Any]:
    top = int(spec.order[-1])
    harmonics = {m: spec.at(m * teeth) for m in range(1, 4) if m * teeth <= top}
    sidebands = {n: spec.at(teeth + n) for n in range(-3, 4) if n and 0 < teeth + n <= top}
    shaft = {k: spec.at(k) for k in range(1, 4) if k <= top}
    return {'revolutions': spec.revolutions, 'max_order': float(spec.order[-1]),
            'mesh_harmonics': harmonics, 'mesh_sidebands': sidebands, 'shaft_orders': shaft}


def _shaft(inp: NvhInput, angle: np.ndarray, teeth: int, spr: int, keep: np.ndarray
           ) -> Dict[str, Any]:
    x, a = inp.signal[keep], angle[keep]
    if (a[-1] - a[0]) / (2 * math.pi) < MIN_REVOLUTIONS + 1:
        return {'teeth': teeth, 'note': f'fewer than {MIN_REVOLUTIONS} whole revolutions'}
    sig = orders.resample_to_angle(x, a, spr)
    avg = orders.synchronous_average(sig)
    diff = condition.difference_signal(avg.values, teeth)
    res = condition.residual_signal(avg.values, teeth)
    peak = int(np.argmax(np.abs(diff)))
    return {
        'teeth': teeth, 'samples_per_rev': spr, 'revolutions': avg.revolutions,
        'order_spectrum': _order_summary(orders.order_spectrum(sig), teeth),
        'indicators': condition.indicators(avg.values, teeth),
        'difference_peak_index': peak,
        'difference_peak_tooth': int(orders.tooth_in_mesh(np.array([avg.angle[peak]]),
                                                          teeth)[0]),
        'residual_rms': condition.rms(res), 'difference_rms': condition.rms(diff),
        '_tsa': avg.values, '_difference': diff, '_residual': res,
    }


def nvh_analysis(inp: NvhInput, out_dir: Optional[str] = None, stem: str = 'run',
                 envelope_band: Optional[Tuple[float, float]] = None) -> Dict[str, Any]:
    """The NVH report (JSON-ready apart from keys starting with '_'); PNGs into out_dir."""
    if inp.t.size < 16:
        raise AnalysisError('too few samples for an order analysis')
    fs = inp.fs
    w0 = float(inp.omega_h[0])
    skip = TRANSIENT_PERIODS * 2 * math.pi / (w0 * inp.omega_n)
    t0 = inp.t[0] + min(skip, 0.25 * (inp.t[-1] - inp.t[0]))
    keep = inp.t >= t0
    report: Dict[str, Any] = {
        'source': inp.source, 'signal': inp.signal_name, 'angle_source': inp.angle_source,
        'sample_rate_hz': fs, 't_start_s': float(inp.t[0]), 't_end_s': float(inp.t[-1]),
        'order_analysis_from_s': float(t0),
        'omega_h_min': float(inp.omega_h.min()), 'omega_h_max': float(inp.omega_h.max()),
        'shafts': {}, 'run_up': None,
    }
    for (name, teeth, spr), angle in zip(SHAFTS, (inp.pinion_angle, inp.gear_angle)):
        report['shafts'][name] = _shaft(inp, angle, teeth, spr, keep)
    report['envelope'] = _envelope(inp, keep, envelope_band, out_dir, stem)
    lo, hi = report['omega_h_min'], report['omega_h_max']
    if lo > 0 and hi / lo > RUN_UP_SPAN and inp.t.size >= WATERFALL_SEGMENT:
        report['run_up'] = _run_up(inp, fs, out_dir, stem)
    return report


def _run_up(inp: NvhInput, fs: float, out_dir: Optional[str], stem: str) -> Dict[str, Any]:
    wf = campbell.waterfall(inp.signal, fs, inp.omega_h, WATERFALL_SEGMENT, 0.5,
                            t0=float(inp.t[0]))
    slope = inp.omega_n / (2 * math.pi)         # Hz of mesh order 1 per unit omega_h
    lines = [(f'mesh x{k}', k * slope) for k in range(1, MESH_HARMONICS + 1)]
    out = {'segments': int(wf.speed.size), 'segment_samples': WATERFALL_SEGMENT,
           'mesh_orders': {label: {'peak_omega_h': wf.peak_speed(s),
                                   'peak_amplitude': float(wf.along(s).max())}
                           for label, s in lines}}
    if out_dir is not None:
        png = os.path.join(out_dir, f'{stem}_campbell.png')
        campbell.campbell_png(png, wf, lines, signal_label=inp.signal_name,
                              title=f'{stem}: housing acceleration against omega_h')
        out['campbell_png'] = os.path.basename(png)
    return out


def _envelope(inp: NvhInput, keep: np.ndarray, band: Optional[Tuple[float, float]],
              out_dir: Optional[str], stem: str) -> Optional[Dict[str, Any]]:
    """Envelope analysis per bearing on its own sensors (after the start-up transient)."""
    if not inp.channels or int(keep.sum()) < 1024:
        return None
    t = inp.t[keep]
    rates = envelope.shaft_rates(t, {'pinion': inp.pinion_angle[keep],
                                     'gear': inp.gear_angle[keep]})
    chans = {k: np.asarray(v)[keep] for k, v in inp.channels.items()}
    rep, figs = envelope.diagnose(chans, inp.fs, rates, inp.values or {}, band,
                                  mesh_hz=rates['pinion'] * PINION_TEETH)
    out: Dict[str, Any] = {'bearings': rep, 'from_s': float(t[0]),
                           'tolerance': envelope.TOLERANCE, 'detect_db': envelope.DETECT_DB}
    if out_dir is not None and figs:
        from ..plots.envelope_figure import envelope_png
        png = os.path.join(out_dir, f'{stem}_envelope.png')
        envelope_png(png, figs, rep, envelope.HARMONICS,
                     title=f'{stem}: squared-envelope spectra of the housing sensors')
        out['envelope_png'] = os.path.basename(png)
        out['_figures'] = figs
    return out


def public(report: Dict[str, Any]) -> Dict[str, Any]:
    """Without the arrays (keys starting with '_')."""
    if isinstance(report, dict):
        return {k: public(v) for k, v in report.items() if not str(k).startswith('_')}
    return report
