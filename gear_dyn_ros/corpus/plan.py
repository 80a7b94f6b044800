"""A design expanded into runs: conditions (the factors crossed), replicates, seeds, splits.

Why all of it before any work: every run's scenario is built and validated here (bad ranges
over the whole run included), the corpus's size is estimated from the rates and checked
against the free disk, so a design that cannot finish is refused with its line before the
first run starts.  A run is a pure function of its :class:`RunSpec`, so the corpus is the same
bit for bit however the runs are spread.

Seeds: replicate r of condition c has seed ``design.seed + c * replicates + r`` (the DAQ noise
and the scenario's random terms).  Splits: ``by: seed`` shares each condition's replicates
out between train, validation and test; ``by: condition`` puts whole conditions in one split.
Counts are the largest-remainder rounding of the fractions, the order a permutation drawn from
the design's seed.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import itertools
import json
import math
import os
import shutil
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from ..model.derived import derive
from ..model.params import GearParams
from ..scenario.errors import ScenarioError
from ..scenario.format import Scenario
from .design import Design, SPLITS
from .levels import check, fail, Fault, Profile, tooth_count

MAX_RUNS = 1_000_000
FORMAT_VERSION = 1              # of the run files and the index (part of every job key)


@dataclass(frozen=True)
class Condition:
    """One combination of factor levels: its scenario and what the index shows of it."""

    index: int
    levels: Tuple[Tuple[str, str], ...]        # (factor, level label) for the index
    scenario_text: str
    fault: str                                  # fault type name ('none')
    magnitude: str                              # its magnitude parameter ('' if none)
    tooth_parameter: str
    severity: float                             # at the end of the run
    tooth: int                                  # -1: no tooth
    line: int                                   # design line of its last varying level

    @property
    def label(self) -> str:
        return '; '.join(f'{k}={v}' for k, v in self.levels)


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs for one run (small and picklable)."""

    index: int
    name: str                                   # 'run_00012' (the file stem)
    condition: Condition
    replicate: int
    seed: int
    split: str
    base: GearParams
    duration: float
    settings: Dict[str, Any]                    # NodeSettings sensor values (noise_seed too)
    channels: Tuple[str, ...]
    parquet: bool
    fault_onset: float
    key: str                                    # the job key (resume identity)


def count_runs(design: Design) -> int:
    """Runs the design asks for, without expanding it."""
    sizes = {f.name: len(f.levels) for f in design.factors}
    faults = [lv for lv, _ in next((f.levels for f in design.factors if f.name == 'fault'),
                                   ((Fault('none'), 0),))]
    sev, teeth = sizes.get('severity', 1), sizes.get('tooth', 1)
    rest = math.prod(n for k, n in sizes.items() if k not in ('fault', 'severity', 'tooth'))
    n = sum(1 if f.healthy else sev * (teeth if f.tooth else 1) for f in faults) * rest
    return n * design.replicates


def _profile_entries(p: Profile, duration: float) -> Tuple[float, List[Dict[str, Any]]]:
    if p.kind == 'constant':
        return p.values[0], []
    if p.kind == 'ramp':
        return p.values[0], [{'t': 0.0, 'ramp_to': p.values[1], 'over': duration}]
    step = duration / len(p.values)
    return p.values[0], [{'t': i * step, 'set': v} for i, v in enumerate(p.values) if i]


def scenario_text(design: Design, name: str, chosen: Dict[str, Any], fault: Fault,
                  severity: float, tooth: int) -> str:
    """The scenario of a condition, as JSON (which is YAML) for the scenario format."""
    initial: Dict[str, Any] = {}
    timeline: Dict[str, List[Dict[str, Any]]] = {}
    for key, level in chosen.items():
        if isinstance(level, Profile):
            initial[level.parameter], entries = _profile_entries(level, design.duration)
            if entries:
                timeline[level.parameter] = entries
        elif key not in ('fault', 'severity', 'tooth'):
            initial[key] = level
    if not fault.healthy:
        if fault.tooth:
            initial[fault.tooth] = tooth
        on = design.fault_onset
        if design.fault_growth == 'ramp':
            # reaching the level at the last update before the end: the value in force at
            # the end of the run is the level itself (a change due at the very end is not
            # applied, the run stops there)
            over = design.duration - on
            over = over - design.update_interval if over > 2 * design.update_interval else over
            initial[fault.magnitude] = 0.0
            timeline[fault.magnitude] = [{'t': on, 'ramp_to': severity, 'over': over}]
        elif on > 0.0:
            initial[fault.magnitude] = 0.0
            timeline[fault.magnitude] = [{'t': on, 'set': severity}]
        else:
            initial[fault.magnitude] = severity
    doc = {'name': name, 'duration': design.duration, 'update_interval': design.update_interval,
           'initial': initial, 'timeline': timeline}
    return json.dumps(doc, indent=1)


def _label(level: Any) -> str:
    if isinstance(level, Profile):
        return level.label
    if isinstance(level, Fault):
        return level.name
    return f'{level:g}' if isinstance(level, float) else str(level)


def conditions(design: Design) -> List[Condition]:
    """Every condition, each scenario built and checked (ScenarioError -> the design line)."""
    factors = list(design.factors)
    names = [f.name for f in factors]
    base = design.base.with_changes(**design.fixed)
    out: List[Condition] = []
    for combo in itertools.product(*[range(len(f.levels)) for f in factors]):
        chosen = {f.name: f.levels[i][0] for f, i in zip(factors, combo)}
        lines = [f.levels[i][1] for f, i in zip(factors, combo)]
        fault = chosen.get('fault', Fault('none'))
        if fault.healthy and any(combo[names.index(k)] for k in ('severity', 'tooth')
                                 if k in names):
            continue                    # one healthy condition per other combination
        if not fault.tooth and 'tooth' in names and combo[names.index('tooth')]:
            continue                    # a fault without a tooth: one condition per severity
        line = max(lines) if lines else design.line('factors')
        severity, tooth = 0.0, -1
        if not fault.healthy:
            if 'severity' not in chosen:
                raise fail(design.source, design.line('factors'), f'fault {fault.name} needs '
                           'a severity factor')
            sev_line = lines[names.index('severity')]
            severity = check(fault.magnitude, chosen['severity'], design.source, sev_line)
            if fault.tooth:
                tooth = int(chosen.get('tooth', 0))
                t_line = lines[names.index('tooth')] if 'tooth' in names else line
                n = tooth_count(fault.tooth)
                check(fault.tooth, tooth, design.source, t_line) if n else None
        labels = tuple((k, _label(v)) for k, v in chosen.items()
                       if not (fault.healthy and k in ('severity', 'tooth'))
                       and not (k == 'tooth' and not fault.tooth))
        name = f'condition {len(out)}'
        text = scenario_text(design, name, chosen, fault, severity, tooth)
        try:
            Scenario.from_text(text, base, source=name)
        except ScenarioError as e:
            reason = str(e).split(': ', 1)[-1]
            raise fail(design.source, line, f'condition {dict(labels)}: {reason}') from None
        out.append(Condition(len(out), labels, text, fault.name, fault.magnitude, fault.tooth,
                             severity, tooth, line))
    return out


def _counts(n: int, fractions: Sequence[float]) -> List[int]:
    """Largest-remainder rounding of n * fractions (ties to the earlier split)."""
    raw = [n * f for f in fractions]
    counts = [int(math.floor(r)) for r in raw]
    order = sorted(range(len(raw)), key=lambda i: (-(raw[i] - counts[i]), i))
    for i in order[:n - sum(counts)]:
        counts[i] += 1
    return counts


def _assign(n: int, fractions: Sequence[float], seed: int) -> List[str]:
    labels = [s for s, c in zip(SPLITS, _counts(n, fractions)) for _ in range(c)]
    perm = np.random.default_rng(seed).permutation(n)
    out = [''] * n
    for slot, i in enumerate(perm.tolist()):
        out[i] = labels[slot]
    return out


def job_key(design: Design) -> str:
    """The corpus's identity: what changes any file changes the key (resume refuses the rest)."""
    text = json.dumps({'design': design.text, 'version': FORMAT_VERSION,
                       'base': design.base.to_dict()}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def plan(design: Design) -> List[RunSpec]:
    """Every run of the design, in index order (CorpusError before any work)."""
    n = count_runs(design)
    if n > MAX_RUNS:
        raise fail(design.source, design.line('replicates'),
                   f'{n} runs: more than the {MAX_RUNS} a corpus may have')
    conds = conditions(design)
    key = job_key(design)
    reps = design.replicates
    if design.split_by == 'condition':
        by_cond = _assign(len(conds), design.fractions, design.seed)
        split = [[by_cond[c.index]] * reps for c in conds]
    else:
        split = [_assign(reps, design.fractions, design.seed + c.index) for c in conds]
    base = design.base.with_changes(**design.fixed)
    sensors = _sensor_values(design)
    runs = []
    for c in conds:
        for r in range(reps):
            i = len(runs)
            seed = design.seed + c.index * reps + r
            runs.append(RunSpec(i, f'run_{i:05d}', c, r, seed, split[c.index][r], base,
                                design.duration, dict(sensors, noise_seed=seed),
                                design.channels, design.parquet, design.fault_onset, key))
    return runs


LANES = 8           # conditions per task by default: one block of the lane kernel (lanes.LW)


def batches(runs: Sequence[RunSpec], size: int = 0,
            lanes: int = LANES) -> List[Tuple[RunSpec, ...]]:
    """The runs in tasks of consecutive runs: at most ``lanes`` conditions (they run as the
    lanes of one lane-kernel call, record.run_batch) and at most ``size`` runs (0: no limit)
    per task.  A condition's replicates share one simulation, so they go together as far as
    ``size`` allows.  A pure function of the plan, so the tile slots of a resumed build are
    those of the first."""
    out: List[Tuple[RunSpec, ...]] = []
    conds: set = set()
    for r in runs:
        fits = (out and (size <= 0 or len(out[-1]) < size)
                and (r.condition in conds or len(conds) < max(1, lanes)))
        if fits:
            out[-1] = out[-1] + (r,)
        else:
            out.append((r,))
            conds = set()
        conds.add(r.condition)
    return out


def _sensor_values(design: Design) -> Dict[str, Any]:
    from dataclasses import fields
    return {f.name: getattr(design.sensors, f.name) for f in fields(design.sensors)
            if f.name.startswith(('daq_', 'accel_', 'force_'))}


def bytes_per_run(design: Design) -> int:
    """An upper bound of one run's files, from the rates (no compression counted): the DAQ
    cloud (float64 t and float32 per channel), section points and contact events at the
    highest mesh frequency of the design, the optional Parquet copy."""
    top = max([design.base.with_changes(**design.fixed).omega_h] +
              [v for f in design.factors if f.name == 'speed'
               for lv, _ in f.levels for v in lv.values])
    f_mesh = top * derive(design.base).omega_n / (2.0 * math.pi)
    daq = design.sensors.daq_rate * (8 + 4 * len(design.channels))
    per_s = daq * (2 if design.parquet else 1) + f_mesh * (56 + 14 * 34)
    return int(design.duration * per_s) + 64 * 1024


def check_disk(design: Design, n_runs: int, folder: str) -> int:
    """The corpus's estimated size; CorpusError when the disk at ``folder`` has less free."""
    need = n_runs * bytes_per_run(design)
    probe = os.path.abspath(folder)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    free = shutil.disk_usage(probe).free
    if need > free:
        raise fail(design.source, design.line('replicates') if 'replicates' in design.lines
                   else design.line('duration'),
                   f'{n_runs} runs of {design.duration:g} s need about {need / 1e9:.3g} GB '
                   f'({bytes_per_run(design) / 1e6:.3g} MB each at the stated rates), more '
                   f'than the {free / 1e9:.3g} GB free on {probe}')
    return need
