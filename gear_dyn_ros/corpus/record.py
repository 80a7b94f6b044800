"""One corpus run on the scalar Simulator, written as a compact MCAP (bytes in memory).

What a ``record_topics = compact`` recording of the node holds, made offline: the ``~/daq``
cloud (the node's DAQ chain at the design's settings, only its chosen channels), ``~/events``
(contact events and tacho pulses), ``~/poincare``, ``/clock``, ``/tf_static`` and one
``/parameter_events`` message per scripted change, with the metadata records the reader,
``analyze`` and ``replay`` look for (parameters, recording, ground truth).  The scenario is run
by :func:`gear_dyn_ros.scenario.offline.iter_scenario`, the chunks the node would make.

Why the bytes are deterministic: chunks close on size only (the flush interval is never
reached), the log time is simulation time, and no record holds wall-clock time or a host
name, so a run is the same file on every worker.  ``/diagnostics`` (wall-clock rates in the
node) is left out.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
import io
import json
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .. import contract
from ..model import GearParams, Simulator
from ..model.layout import MESH, PHI
from ..model.params import FAULTS
from ..model.shafts import PhaseTracker, TWO_PI
from ..recording.writer import McapRecorder
from ..ros.encoders import cloud, frames, messages
from ..ros.encoders.parameter_event import (encode_parameter_event, P_BOOL, P_DOUBLE,
                                            P_DOUBLE_ARRAY, P_INTEGER, P_STRING)
from ..ros.node.publishing import daq_config, daq_fields
from ..ros.node.shaft_stream import tacho_events
from ..ros.settings import NodeSettings
from ..scenario.format import Scenario
from ..scenario.offline import iter_scenario
from ..sensors.daq import channel_inputs, Daq
from ..model import Events
from ..model.shafts import TACHO_KINDS
from .plan import RunSpec

PC2 = contract.POINTCLOUD2
NODE = contract.NODE
CHUNK_BYTES = 1 << 20
LIBRARY_RECORD = {'node': NODE, 'writer': 'gear_dyn_ros dataset (offline, scalar Simulator)',
                  'compression': 'zstd', 'log_time': 'simulation time [ns]',
                  'ros_distro': 'jazzy'}


@dataclass
class RunOutput:
    """A finished run: its MCAP bytes, the DAQ arrays, the ground truth, the counts."""

    mcap: bytes
    daq_t: np.ndarray
    daq: Dict[str, np.ndarray]
    truth: Dict[str, Any]
    counts: Dict[str, int]
    diverged: bool


def _type_code(value: Any) -> Tuple[int, Any]:
    if isinstance(value, bool):
        return P_BOOL, value
    if isinstance(value, int):
        return P_INTEGER, value
    if isinstance(value, float):
        return P_DOUBLE, value
    if isinstance(value, (list, tuple)):
        return P_DOUBLE_ARRAY, [float(v) for v in value]
    return P_STRING, str(value)


def parameter_record(params: GearParams, settings: NodeSettings) -> Dict[str, str]:
    """The node's parameters record: every model and node value at t = 0, JSON each."""
    values: Dict[str, Any] = dict(params.to_dict())
    values.update({k: getattr(settings, k) for k in settings.__dataclass_fields__})
    values['record_topics'] = 'compact'
    return {k: json.dumps(v) for k, v in sorted(values.items())}


def _sorted_events(ev: Events, st: np.ndarray, sd: np.ndarray) -> Dict[str, np.ndarray]:
    """The node's ~/events columns: time order, bearing and tacho deltas interpolated."""
    order = np.argsort(ev.t, kind='stable')
    t, kind, channel = ev.t[order], ev.kind[order], ev.channel[order]
    velocity, position = ev.velocity[order], ev.position[order]
    delta = position.copy()
    other = (channel != 0) | np.isin(kind, TACHO_KINDS)
    if other.any() and len(st):
        delta[other] = np.interp(t[other], st, sd)
    return {'t': t, 'velocity': velocity, 'position': position, 'delta': delta,
            'kind': kind, 'channel': channel}


class _Writer:
    """The run's topics into one McapRecorder on a memory stream."""

    def __init__(self, spec: RunSpec, settings: NodeSettings, daq_names: Tuple[str, ...],
                 params: GearParams) -> None:
        self.stream = io.BytesIO()
        self.rec = McapRecorder(self.stream, compression='zstd', flush_interval=1e9,
                                chunk_size=CHUNK_BYTES, fsync=False, parameter_node=NODE)
        pair, _, _ = frames.frame_names('')
        self.enc = {'daq': cloud.CloudEncoder(pair, cloud.daq_layout(daq_names)),
                    'events': cloud.CloudEncoder(pair, cloud.EVENT_LAYOUT),
                    'poincare': cloud.CloudEncoder(pair, cloud.POINCARE_LAYOUT)}
        self.clock = messages.ClockEncoder()
        self.clock_rate = settings.clock_rate
        self.next_tick = 0
        self.topics = {k: contract.absolute(k) for k in ('daq', 'events', 'poincare')}
        rec = self.rec
        for key in ('daq', 'events', 'poincare', 'clock'):
            topic, type_name, qos = contract.TOPICS[key]
            rec.add_channel(contract.absolute(key), type_name, _qos(qos))
        rec.add_channel(contract.TF_STATIC, contract.TF_MESSAGE_TYPE,
                        _qos(contract.TF_STATIC_QOS))
        rec.add_channel(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE, None)
        rec.write(contract.TF_STATIC, contract.TF_MESSAGE_TYPE, None,
                  frames.encode_tf_message(frames.static_transforms(params, '')), 0)

    def clock_to(self, t_end: float) -> None:
        k_end = math.floor(t_end * self.clock_rate + 1e-9)
        if k_end < self.next_tick:
            return
        ks = np.arange(self.next_tick, k_end + 1, dtype=np.int64)
        stamps = np.rint(ks * (1e9 / self.clock_rate)).astype(np.int64)
        self.rec.write_many(contract.absolute('clock'), 'rosgraph_msgs/msg/Clock', None,
                            self.clock.encode(stamps), stamps.tolist())
        self.next_tick = k_end + 1

    def cloud(self, key: str, stamp: int, cols: Dict[str, np.ndarray]) -> None:
        self.rec.write(self.topics[key], PC2, None, self.enc[key].encode(stamp, cols), stamp)

    def changes(self, stamp: int, changes: Dict[str, Any]) -> None:
        triples = [(n, *_type_code(v)) for n, v in sorted(changes.items())]
        self.rec.write(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE, None,
                       encode_parameter_event(stamp, NODE, changed=triples), stamp)


_PRISTINE: Dict[str, Daq] = {}


def new_daq(cfg: Any) -> Daq:
    """A fresh DAQ chain for ``cfg``: a copy of one designed once per worker and configuration
    but the seed (the filter design costs about 0.2 s, a 2 s run about 1 s), as the node keeps
    a pristine copy.  The copy's noise generator is the one ``Daq(cfg)`` would make
    (``PCG64(noise_seed)``), so the samples are those of a DAQ built for the run."""
    template = replace(cfg, noise_seed=0)
    key = repr(template)
    if key not in _PRISTINE:
        _PRISTINE.clear()
        _PRISTINE[key] = Daq(template)
    daq = copy.deepcopy(_PRISTINE[key])
    daq.config = cfg
    daq._rng = np.random.Generator(np.random.PCG64(cfg.noise_seed))
    return daq


def _qos(spec: Tuple[Any, ...]) -> Any:
    from ..recording import schemas
    return schemas.qos_from_tuple(spec)


class _Replicate:
    """One run of a batch: its DAQ chain (its own noise seed), its file, its DAQ arrays."""

    def __init__(self, spec: RunSpec, params: GearParams) -> None:
        self.spec = spec
        self.settings = NodeSettings().with_changes(**spec.settings)
        cfg = daq_config(self.settings)
        self.cfg = replace(cfg, channels=tuple(c for c in cfg.channels
                                               if c.name in spec.channels))
        self.daq = new_daq(self.cfg)
        self.out = _Writer(spec, self.settings, daq_fields(self.cfg), params)
        self.t: List[np.ndarray] = []
        self.v: List[np.ndarray] = []

    def sense(self, chunk: Any, inputs: Optional[np.ndarray], stamp: int) -> int:
        cols: Dict[str, np.ndarray] = {'t': np.empty(0)}
        vals = np.empty((0, len(self.cfg.channels)))
        if inputs is not None:
            b = self.daq.push(float(chunk.samples.t[0]), inputs)
            cols['t'], vals = b.t, b.values
        for j, c in enumerate(self.cfg.channels):
            cols[c.name] = vals[:, j]
        self.t.append(cols['t'])
        self.v.append(vals)
        self.out.cloud('daq', stamp, cols)
        return len(cols['t'])


def run(spec: RunSpec) -> RunOutput:
    """Simulate one run and write its compact MCAP; the ground truth comes from the run."""
    return run_batch([spec])[0]


def run_batch(specs: Sequence[RunSpec]) -> List[RunOutput]:
    """Runs of one condition that differ only in their seed (replicates): the simulation is
    the same for all of them (the seed is the DAQ noise's), so it runs once and each run gets
    its own DAQ chain and file, the same bytes as when it is run alone."""
    first = specs[0]
    if any(s.condition != first.condition or s.settings.keys() != first.settings.keys()
           for s in specs):
        raise ValueError('a batch holds replicates of one condition')
    scenario = Scenario.from_text(first.condition.scenario_text, first.base, source=first.name)
    params = scenario.start_params()
    reps = [_Replicate(s, params) for s in specs]
    sim = Simulator(params, sample_rate=reps[0].settings.fine_rate)
    tracker = PhaseTracker(float(sim.state[PHI]), sim.tau)
    d = sim.derived
    applied: List[Tuple[float, Dict[str, Any]]] = []
    counts = {'daq_samples': 0, 'events': 0, 'poincare': 0, 'tacho_pulses': 0, 'chunks': 0}
    last = (np.empty(0), np.empty(0))
    cycle_starts: List[np.ndarray] = []
    diverged = False
    for chunk, t0, changes in iter_scenario(scenario, sim, first.duration):
        stamp = int(messages.to_ns(np.array([chunk.t_start]))[0])
        if changes:
            applied.append((chunk.t_start, dict(changes)))
        fine = chunk.samples
        inputs = (channel_inputs(fine, reps[0].cfg.channels)
                  if len(fine) and not chunk.diverged else None)
        p = chunk.poincare
        cycle_starts.append(np.column_stack([p.t, np.rint(p.phi_total / TWO_PI)]))
        y = sim.state
        _, pulses = tracker.advance(sim.tau, float(y[PHI]), sim.params.omega_h, d.omega_n,
                                    exact=float(TWO_PI * y[MESH] + y[PHI]))
        ev = Events.concat([chunk.events, tacho_events(pulses)])
        st = np.concatenate([last[0], fine.t]) if len(fine) else last[0]
        sd = np.concatenate([last[1], fine.delta]) if len(fine) else last[1]
        pcols = cloud.poincare_columns(p, d.b_c, d.omega_n)
        ecols = _sorted_events(ev, st, sd)
        n_daq = 0
        for rep in reps:
            if changes:
                rep.out.changes(stamp, changes)
            rep.out.clock_to(chunk.t_end)
            n_daq = rep.sense(chunk, inputs, stamp)
            rep.out.cloud('poincare', stamp, pcols)
            rep.out.cloud('events', stamp, ecols)
        if len(fine):
            last = (fine.t[-1:], fine.delta[-1:])
        counts['daq_samples'] += n_daq
        counts['events'] += len(ev)
        counts['poincare'] += len(p)
        counts['tacho_pulses'] += len(pulses)
        counts['chunks'] += 1
        diverged = diverged or chunk.diverged
    starts = np.concatenate(cycle_starts) if cycle_starts else np.empty((0, 2))
    return [_finish(rep, scenario, params, applied, starts, sim, dict(counts), diverged)
            for rep in reps]


def _finish(rep: _Replicate, scenario: Scenario, params: GearParams,
            applied: List[Tuple[float, Dict[str, Any]]], starts: np.ndarray, sim: Simulator,
            counts: Dict[str, int], diverged: bool) -> RunOutput:
    truth = ground_truth(rep.spec, applied, starts, sim)
    rec = rep.out.rec
    rec.add_metadata(contract.PARAMETERS_RECORD, parameter_record(params, rep.settings))
    rec.add_metadata(contract.RECORDING_RECORD, LIBRARY_RECORD)
    rec.add_metadata(contract.GROUND_TRUTH_RECORD, truth_record(rep.spec, scenario, truth, sim))
    rec.close()
    n = len(rep.cfg.channels)
    t = np.concatenate(rep.t) if rep.t else np.empty(0)
    v = np.concatenate(rep.v) if rep.v else np.empty((0, n))
    channels = {c.name: v[:, j].astype(np.float32) for j, c in enumerate(rep.cfg.channels)}
    return RunOutput(rep.out.stream.getvalue(), t, channels, truth, counts, diverged)


def ground_truth(spec: RunSpec, applied: List[Tuple[float, Dict[str, Any]]],
                 starts: np.ndarray, sim: Simulator) -> Dict[str, Any]:
    """The labels: fault, severity at the end, tooth, and the onset: the time from which a
    mesh cycle of the faulty tooth runs with the fault in force (the fault's first change to
    a non-zero magnitude, or the start of that tooth's next mesh cycle if it is not in mesh
    then); a fault without a tooth (run-out) starts with its change."""
    c = spec.condition
    truth: Dict[str, Any] = {'fault': c.fault, 'severity_end': 0.0, 'tooth': c.tooth,
                             'fault_onset_s': math.nan, 'fault_parameter': c.magnitude,
                             'fault_set_s': math.nan}
    if not c.magnitude:
        return truth
    truth['severity_end'] = float(getattr(sim.params, c.magnitude))
    t_set = next((t for t, ch in applied if ch.get(c.magnitude, 0.0) != 0.0), math.nan)
    if math.isnan(t_set):
        return truth
    truth['fault_set_s'] = t_set
    if not c.tooth_parameter:
        truth['fault_onset_s'] = t_set
        return truth
    z = 8 if c.tooth_parameter.startswith('pinion') else 41
    before = starts[starts[:, 0] <= t_set]
    m_now = before[-1, 1] if len(before) else None
    if m_now is not None and int(m_now) % z == c.tooth:
        truth['fault_onset_s'] = t_set
        return truth
    later = starts[(starts[:, 0] > t_set) & (np.mod(starts[:, 1], z) == c.tooth)]
    if len(later):
        truth['fault_onset_s'] = float(later[0, 0])
    return truth


def plain(values: Dict[str, Any]) -> Dict[str, Any]:
    """NaN (no fault, or none set) as None: the records and the index are strict JSON."""
    return {k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in values.items()}


def truth_record(spec: RunSpec, scenario: Scenario, truth: Dict[str, Any],
                 sim: Simulator) -> Dict[str, str]:
    """The node's ground-truth record, with the corpus's labels added."""
    return {
        'written_at_sim_time_s': repr(sim.t),
        'faults': json.dumps({n: getattr(sim.params, n) for n in FAULTS}),
        'scenario_path': '', 'scenario_name': scenario.name, 'scenario_started_at_s': '0.0',
        'scenario_text': spec.condition.scenario_text,
        'scripted': json.dumps(list(scenario.names)), 'not_applied': '[]',
        'scripted_reserved': '{}',
        'labels': json.dumps({**plain(truth), 'condition': spec.condition.label,
                              'condition_index': spec.condition.index, 'run': spec.name,
                              'seed': spec.seed, 'split': spec.split}, sort_keys=True),
    }
