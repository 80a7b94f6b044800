"""Corpus runs, simulated offline and written as compact MCAP files (bytes in memory).

What a ``record_topics = compact`` recording of the node holds, made offline: the ``~/daq``
cloud (the node's DAQ chain at the design's settings, only its chosen channels), ``~/events``
(contact events and tacho pulses), ``~/poincare``, ``/clock``, ``/tf_static`` and one
``/parameter_events`` message per scripted change, with the metadata records the reader,
``analyze`` and ``replay`` look for (parameters, recording, ground truth).  The scenario is run
by :func:`gear_dyn_ros.scenario.offline.iter_scenario` (or, for a task's conditions together,
``iter_lanes``), the chunks the node would make; the file is run_file.py's.

Why the bytes are deterministic: chunks close on size only (the flush interval is never
reached), the log time is simulation time, and no record holds wall-clock time or a host
name, so a run is the same file on every worker.  ``/diagnostics`` (wall-clock rates in the
node) is left out.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
import json
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .. import contract
from ..model import GearParams, Simulator
from ..model.lane_group import lane_ready, LaneGroup
from ..model.lanes import LW
from ..model.layout import MESH, PHI
from ..model.params import FAULTS
from ..model.shafts import PhaseTracker, TWO_PI
from ..ros.encoders import cloud, messages
from ..ros.node.publishing import daq_config, daq_fields
from ..ros.node.shaft_stream import tacho_events
from ..ros.settings import NodeSettings
from ..scenario.format import Scenario
from ..scenario.offline import iter_lanes, iter_scenario
from ..sensors.daq import channel_inputs, Daq
from ..model import Events
from ..model.shafts import TACHO_KINDS
from .plan import RunSpec
from .run_file import RunWriter

NODE = contract.NODE
LIBRARY_RECORD = {'node': NODE, 'writer': 'gear_dyn_ros dataset (offline)',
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
    daq._rng = Daq.new_noise(cfg.noise_seed)
    return daq


def _daq_setup(spec: RunSpec) -> Tuple[NodeSettings, Any]:
    """The run's node settings and its DAQ configuration (only the design's channels)."""
    settings = NodeSettings().with_changes(**spec.settings)
    cfg = daq_config(settings)
    return settings, replace(cfg, channels=tuple(c for c in cfg.channels
                                                 if c.name in spec.channels))


class _Replicate:
    """One run of a condition: its noise (its own seed), its file, its DAQ arrays."""

    def __init__(self, spec: RunSpec, params: GearParams) -> None:
        self.spec = spec
        self.settings, self.cfg = _daq_setup(spec)
        self.noise = Daq.new_noise(self.cfg.noise_seed)
        self.out = RunWriter(settings=self.settings, daq_names=daq_fields(self.cfg),
                             params=params)
        self.t: List[np.ndarray] = []
        self.v: List[np.ndarray] = []

    def sense(self, daq: Daq, clean: Optional[Tuple[int, np.ndarray]], stamp: int) -> int:
        """The DAQ message of one chunk: the condition's filtered block plus this run's
        noise (what this run's own Daq.push gives, Daq.push_clean)."""
        cols: Dict[str, np.ndarray] = {'t': np.empty(0)}
        vals = np.empty((0, len(self.cfg.channels)))
        if clean is not None:
            b = daq.with_noise(clean[0], clean[1], self.noise)
            cols['t'], vals = b.t, b.values
        for j, c in enumerate(self.cfg.channels):
            cols[c.name] = vals[:, j]
        self.t.append(cols['t'])
        self.v.append(vals)
        self.out.cloud('daq', stamp, cols)
        return len(cols['t'])


class _ConditionRun:
    """The replicates of one condition: one simulation, one filtered DAQ chain, the messages
    they share encoded once; per replicate only the noise and the file."""

    def __init__(self, specs: Sequence[RunSpec]) -> None:
        first = specs[0]
        if any(s.condition != first.condition or s.settings.keys() != first.settings.keys()
               for s in specs):
            raise ValueError('a batch holds replicates of one condition')
        self.scenario = Scenario.from_text(first.condition.scenario_text, first.base,
                                           source=first.name)
        self.params = self.scenario.start_params()
        self.reps = [_Replicate(s, self.params) for s in specs]
        if any(replace(r.cfg, noise_seed=0) != replace(self.reps[0].cfg, noise_seed=0)
               for r in self.reps):
            raise ValueError('the replicates of a batch differ in more than their noise seed')
        self.daq = new_daq(self.reps[0].cfg)
        self.duration = first.duration
        self.fine_rate = self.reps[0].settings.fine_rate
        self.applied: List[Tuple[float, Dict[str, Any]]] = []
        self.counts = {'daq_samples': 0, 'events': 0, 'poincare': 0, 'tacho_pulses': 0,
                       'chunks': 0}
        self.last = (np.empty(0), np.empty(0))
        self.cycle_starts: List[np.ndarray] = []
        self.diverged = False
        self.tracker: Optional[PhaseTracker] = None

    def take(self, sim: Any, chunk: Any, changes: Dict[str, Any]) -> None:
        """One chunk of the simulation (``sim``: a Simulator or a lane's view, after it)."""
        d = sim.derived
        if self.tracker is None:
            raise RuntimeError('start() first')
        stamp = int(messages.to_ns(np.array([chunk.t_start]))[0])
        if changes:
            self.applied.append((chunk.t_start, dict(changes)))
        fine = chunk.samples
        clean = (self.daq.push_clean(float(fine.t[0]), channel_inputs(fine, self.daq.config
                                                                      .channels))
                 if len(fine) and not chunk.diverged else None)
        p = chunk.poincare
        self.cycle_starts.append(np.column_stack([p.t, np.rint(p.phi_total / TWO_PI)]))
        y = sim.state
        _, pulses = self.tracker.advance(sim.tau, float(y[PHI]), sim.params.omega_h,
                                         d.omega_n, exact=float(TWO_PI * y[MESH] + y[PHI]))
        ev = Events.concat([chunk.events, tacho_events(pulses)])
        st = np.concatenate([self.last[0], fine.t]) if len(fine) else self.last[0]
        sd = np.concatenate([self.last[1], fine.delta]) if len(fine) else self.last[1]
        first = self.reps[0].out
        shared = {'poincare': first.encoded('poincare', stamp,
                                            cloud.poincare_columns(p, d.b_c, d.omega_n)),
                  'events': first.encoded('events', stamp, _sorted_events(ev, st, sd))}
        ticks = first.clock_ticks(chunk.t_end)
        n_daq = 0
        for rep in self.reps:
            if changes:
                rep.out.changes(stamp, changes)
            rep.out.write_clock(*ticks)
            n_daq = rep.sense(self.daq, clean, stamp)
            rep.out.raw('poincare', stamp, shared['poincare'])
            rep.out.raw('events', stamp, shared['events'])
        if len(fine):
            self.last = (fine.t[-1:], fine.delta[-1:])
        self.counts['daq_samples'] += n_daq
        self.counts['events'] += len(ev)
        self.counts['poincare'] += len(p)
        self.counts['tacho_pulses'] += len(pulses)
        self.counts['chunks'] += 1
        self.diverged = self.diverged or chunk.diverged

    def start(self, sim: Any) -> None:
        self.tracker = PhaseTracker(float(sim.state[PHI]), sim.tau)

    def finish(self, sim: Any) -> List['RunOutput']:
        starts = (np.concatenate(self.cycle_starts) if self.cycle_starts
                  else np.empty((0, 2)))
        return [_finish(rep, self.scenario, self.params, self.applied, starts, sim,
                        dict(self.counts), self.diverged) for rep in self.reps]


# Conditions a task needs for the lanes to pay: a block costs as much for one real lane as
# for eight, and at the DAQ's fine rate most steps of some lane are busy with a sample.
# Measured (AMD EPYC, AVX2; 204.8 kHz; omega_h 0.6-1.4, cracks): k lanes against k
# Simulators took 2.6x the CPU time for k = 1, 2.0x for 2, 1.4x for 4 and 0.85x for 8.
MIN_LANES = LW


def run(spec: RunSpec) -> RunOutput:
    """Simulate one run and write its compact MCAP; the ground truth comes from the run."""
    return run_batch([spec])[0]


def _by_condition(specs: Sequence[RunSpec]) -> List[List[RunSpec]]:
    groups: List[List[RunSpec]] = []
    for s in specs:
        if groups and groups[-1][0].condition == s.condition:
            groups[-1].append(s)
        else:
            groups.append([s])
    return groups


def run_batch(specs: Sequence[RunSpec], use_lanes: bool = True) -> List[RunOutput]:
    """The runs of a task (:func:`gear_dyn_ros.corpus.plan.batches`): consecutive replicates
    of one or more conditions, in order.

    The replicates of a condition differ only in their seed (the DAQ noise's), so their
    simulation and the DAQ chain up to the noise run once and each run gets its own noise and
    file, the same bytes as when it is run alone.  The conditions of a task run as the lanes
    of one LaneGroup (SIMD across conditions) when they fill a block of the lane kernel
    (MIN_LANES) and none has a bearing defect, else one after another on the Simulator; a
    lane equals the Simulator bit for bit, so the files do not depend on the path (nor on how
    the runs were put into tasks); ``use_lanes=False`` takes the Simulator path always (the
    tests compare the two)."""
    conds = [_ConditionRun(g) for g in _by_condition(specs)]
    rates = {c.fine_rate for c in conds}
    if (use_lanes and len(conds) >= MIN_LANES and len(rates) == 1
            and all(lane_ready(c.params) for c in conds)):
        group = LaneGroup([c.params for c in conds], sample_rate=rates.pop())
        views = [group.lane(i) for i in range(len(conds))]
        for c, v in zip(conds, views):
            c.start(v)
        for turn in iter_lanes([c.scenario for c in conds], group, specs[0].duration):
            for c, v, got in zip(conds, views, turn):
                if got is not None:
                    c.take(v, got[0], got[2])
        return [out for c, v in zip(conds, views) for out in c.finish(v)]
    outs: List[RunOutput] = []
    for c in conds:
        sim = Simulator(c.params, sample_rate=c.fine_rate)
        c.start(sim)
        for chunk, _, changes in iter_scenario(c.scenario, sim, c.duration):
            c.take(sim, chunk, changes)
        outs.extend(c.finish(sim))
    return outs


def _finish(rep: _Replicate, scenario: Scenario, params: GearParams,
            applied: List[Tuple[float, Dict[str, Any]]], starts: np.ndarray, sim: Any,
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
