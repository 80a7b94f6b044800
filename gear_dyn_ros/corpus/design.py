"""A corpus design: the YAML file ``dataset`` reads, checked whole before any run starts.

Format (times in s of simulation time, values in the parameter's unit)::

    name: crack_corpus
    description: healthy and cracked pinion at three speeds
    duration: 2.0               # s per run, required
    seed: 1                     # the first replicate's seed (run seeds follow from it)
    replicates: 2               # runs per condition
    parameters_file: gear.yaml  # optional ROS parameter file (relative to the design)
    parameters: {zeta: 0.08}    # fixed live values for every run
    factors:                    # crossed: every combination is a condition
      speed: [0.8, {ramp: [0.6, 1.2]}, {steps: [0.8, 1.0]}]     # omega_h profiles
      load: [0.1, {torque: 20.0}]                               # f_m, or pinion torque [N m]
      fault: [none, pinion_crack]
      severity: [0.1, 0.3]      # of the fault's magnitude parameter, at the end of the run
      tooth: [0, 3]
      zeta: [0.05, 0.08]        # any other live parameter: constant levels
    fault_onset: 0.5            # s: healthy before (default 0: faulty from the start)
    fault_growth: step          # step (default) or ramp (linear from 0 at the onset)
    update_interval: 0.01       # s: chunk length, and how often ramps are re-applied
    sensors:                    # DAQ settings of the node (docs/parameters.md)
      daq_rate: 51200
      accel_noise_density: 1.0e-3
      channels: [pinion_accel_x, gear_accel_z, mesh_force]
      parquet: false            # also one Parquet file of the DAQ channels per run
    split: {by: seed, train: 0.6, validation: 0.2, test: 0.2}   # or by: condition

The fault factors (severity, tooth) apply to faulty conditions only: one healthy condition per
combination of the other factors.  Every refusal names the file and line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from typing import Any, Dict, List, Optional, Tuple

from ..model.derived import f_m_from_torque
from ..model.errors import ParameterError
from ..model.params import GearParams
from ..model.params_file import load_gear_params
from ..model.spec import check_value, defaults, kind_of, specs
from ..model.yaml_file import BoundedLoader, LineMap, LineSeq, load_file, YamlFileError
from ..ros.settings import NodeSettings
from . import levels
from .errors import CorpusError
from .levels import fail

TOP_KEYS = ('name', 'description', 'duration', 'seed', 'replicates', 'parameters_file',
            'parameters', 'factors', 'fault_onset', 'fault_growth', 'sensors', 'split',
            'update_interval')
SPECIAL_FACTORS = ('speed', 'load', 'fault', 'severity', 'tooth')
SENSOR_KEYS = tuple(n for n in specs(NodeSettings)
                    if n.startswith(('daq_', 'accel_', 'force_')))
SPLITS = ('train', 'validation', 'test')
GROWTHS = ('step', 'ramp')
MAX_DURATION_S = 3600.0
UPDATE_INTERVAL_S = 0.01      # the node's chunk_duration: profiles re-applied every 10 ms
_SENSOR_KINDS = {n: kind_of(v) for n, v in defaults(NodeSettings).items()}


class DesignLoader(BoundedLoader):
    """The bounded reader, a key given twice refused (a design has no 'last one wins')."""

    refuse_duplicates = True


@dataclass(frozen=True)
class Factor:
    """One factor: its name, its line and its levels as (level, line)."""

    name: str
    line: int
    levels: Tuple[Tuple[Any, int], ...]


@dataclass(frozen=True)
class Design:
    """A validated design (use :func:`read_design`)."""

    source: str
    text: str
    name: str
    description: str
    duration: float
    seed: int
    replicates: int
    base: GearParams
    fixed: Dict[str, Any]
    factors: Tuple[Factor, ...]
    fault_onset: float
    fault_growth: str
    sensors: NodeSettings
    channels: Tuple[str, ...]
    parquet: bool
    split_by: str
    fractions: Tuple[float, float, float]
    update_interval: float
    lines: Dict[str, int] = field(default_factory=dict)

    def line(self, key: str) -> int:
        return self.lines.get(key, 1)


class _Reader:
    """Reads one design document key by key; every refusal names its line."""

    def __init__(self, source: str, doc: LineMap) -> None:
        self.source, self.doc = source, doc

    def fail(self, line: int, msg: str) -> CorpusError:
        return fail(self.source, line, msg)

    def at(self, key: str) -> int:
        return self.doc.lines.get(key, self.doc.line)

    def number(self, key: str, default: Optional[float] = None, lo: float = 0.0,
               lo_open: bool = False, hi: float = math.inf) -> float:
        if key not in self.doc:
            if default is None:
                raise self.fail(self.doc.line, f'missing {key!r}')
            return default
        v = self.doc[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(self.at(key), f'{key} must be a finite number, got {v!r}')
        if v < lo or (lo_open and v == lo) or v > hi:
            raise self.fail(self.at(key), f'{key}: {v} outside {"(" if lo_open else "["}'
                            f'{lo:g}, {hi:g}]')
        return float(v)

    def integer(self, key: str, default: int, lo: int) -> int:
        v = self.doc.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise self.fail(self.at(key), f'{key} must be an integer >= {lo}, got {v!r}')
        return v

    def mapping(self, key: str) -> LineMap:
        v = self.doc.get(key, LineMap(line=self.at(key)))
        if not isinstance(v, LineMap):
            raise self.fail(self.at(key), f'{key} must be a mapping')
        return v

    def base(self) -> GearParams:
        """The gear of the corpus: defaults, or the parameters file (relative to the design)."""
        if 'parameters_file' not in self.doc:
            return GearParams()
        value = self.doc['parameters_file']
        line = self.at('parameters_file')
        if not isinstance(value, str) or not value:
            raise self.fail(line, 'parameters_file must be a path')
        path = os.path.join(os.path.dirname(os.path.abspath(self.source)),
                            os.path.expanduser(value))
        if not os.path.isfile(path):
            raise self.fail(line, f'parameters_file {value!r}: no such file ({path})')
        try:
            return load_gear_params(path)
        except (ParameterError, ValueError) as e:
            raise self.fail(line, f'parameters_file: {e}') from None

    def fixed(self, base: GearParams) -> Dict[str, Any]:
        m = self.mapping('parameters')
        out = {}
        for name, value in m.items():
            line = m.lines[name]
            levels.live_parameter(name, self.source, line)
            out[name] = levels.check(name, value, self.source, line)
        try:
            base.with_changes(**out)
        except ParameterError as e:
            raise self.fail(m.line, f'parameters: {e}') from None
        return out

    def factors(self, base: GearParams) -> Tuple[Factor, ...]:
        m = self.mapping('factors')
        scale = f_m_from_torque(base, 1.0)
        out = []
        for name, values in m.items():
            line = m.lines[name]
            if not isinstance(values, LineSeq):
                values = LineSeq([values], line=line)
                values.lines = [line]
            if not values:
                raise self.fail(line, f'factor {name!r} is empty: list at least one level')
            parsed = [(self.level(name, v, ln, scale), ln) for v, ln in zip(values, values.lines)]
            seen: Dict[Any, int] = {}
            for value, ln in parsed:
                key = (value.magnitude, value.tooth) if isinstance(value, levels.Fault) \
                    else repr(value)
                if key in seen:
                    raise self.fail(ln, f'duplicate condition: {name} level {value!r} is '
                                    f'already listed at line {seen[key]}')
                seen[key] = ln
            out.append(Factor(name, line, tuple(parsed)))
        names = [f.name for f in out]
        if ('severity' in names or 'tooth' in names) and 'fault' not in names:
            raise self.fail(m.line, 'severity and tooth need a fault factor')
        return tuple(out)

    def level(self, name: Any, value: Any, line: int, scale: float) -> Any:
        if name == 'speed':
            return levels.profile(value, 'omega_h', self.source, line, scale)
        if name == 'load':
            return levels.profile(value, 'f_m', self.source, line, scale)
        if name == 'fault':
            return levels.fault(value, self.source, line)
        if name in ('severity', 'tooth'):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0:
                raise self.fail(line, f'{name}: expected a number >= 0, got {value!r}')
            if name == 'tooth' and not float(value).is_integer():
                raise self.fail(line, f'tooth: expected an integer, got {value!r}')
            return int(value) if name == 'tooth' else float(value)
        if name in ('omega_h', 'f_m'):
            raise self.fail(line, f'{name}: script it with the speed or load factor')
        levels.live_parameter(name, self.source, line, 'factor')
        if name in self.doc.get('parameters', {}):
            raise self.fail(line, f'{name} is both fixed in parameters and a factor')
        return levels.check(name, value, self.source, line)

    def sensors(self) -> Tuple[NodeSettings, Tuple[str, ...], bool]:
        m = self.mapping('sensors')
        changes: Dict[str, Any] = {}
        channels: Optional[Tuple[str, ...]] = None
        parquet = False
        for key, value in m.items():
            line = m.lines[key]
            if key == 'channels':
                channels = self.channels(value, line)
            elif key == 'parquet':
                if not isinstance(value, bool):
                    raise self.fail(line, 'parquet: true or false')
                parquet = value
            elif key in SENSOR_KEYS:
                kind = _SENSOR_KINDS[key]
                if kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                try:
                    check_value(key, value, kind, specs(NodeSettings)[key])
                except ParameterError as e:
                    raise self.fail(line, str(e)) from None
                changes[key] = value
            else:
                raise self.fail(line, f'unknown sensor setting {key!r} (one of channels, '
                                f'parquet, {", ".join(SENSOR_KEYS)})')
        try:
            settings = NodeSettings().with_changes(**changes)
        except ValueError as e:
            raise self.fail(m.line, f'sensors: {e}') from None
        return settings, channels or all_channels(), parquet

    def channels(self, value: Any, line: int) -> Tuple[str, ...]:
        known = all_channels()
        if not isinstance(value, list) or not value:
            raise self.fail(line, f'channels: a non-empty list of {", ".join(known)}')
        for v in value:
            if v not in known:
                raise self.fail(line, f'unknown channel {v!r} (one of {", ".join(known)})')
        if len(set(value)) != len(value):
            raise self.fail(line, 'channels: a channel listed twice')
        return tuple(c for c in known if c in value)

    def split(self, n_factors: int) -> Tuple[str, Tuple[float, float, float]]:
        m = self.mapping('split')
        for key in m:
            if key not in ('by',) + SPLITS:
                raise self.fail(m.lines[key], f'unknown split key {key!r} (by, train, '
                                'validation, test)')
        by = m.get('by', 'seed')
        if by not in ('seed', 'condition'):
            raise self.fail(m.lines.get('by', m.line), f'split by seed or condition, got '
                            f'{by!r}')
        given = {k: m[k] for k in SPLITS if k in m}
        for k, v in given.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 1:
                raise self.fail(m.lines[k], f'{k}: a fraction in [0, 1], got {v!r}')
        fr = tuple(float(given.get(k, d)) for k, d in zip(SPLITS, (1.0, 0.0, 0.0))) \
            if given else (1.0, 0.0, 0.0)
        if abs(sum(fr) - 1.0) > 1e-9:
            raise self.fail(m.line, f'split fractions sum to {sum(fr):g}, not 1')
        return by, fr  # type: ignore[return-value]


def all_channels() -> Tuple[str, ...]:
    """The DAQ's channels in the node's order (six housing accelerations, the mesh force)."""
    return tuple(f'{b}_accel_{a}' for b in ('pinion', 'gear') for a in 'xyz') + ('mesh_force',)


def read_design(path: str) -> Design:
    """Read and validate a design file (CorpusError ``file:line: reason``)."""
    try:
        doc, text = load_file(path, DesignLoader)
    except YamlFileError as e:
        raise CorpusError(str(e)) from None
    if not isinstance(doc, LineMap):
        raise CorpusError(f'{path}:1: a design is a mapping with duration and factors')
    r = _Reader(path, doc)
    for key in doc:
        if key not in TOP_KEYS:
            raise r.fail(doc.lines[key], f'unknown key {key!r} (one of {", ".join(TOP_KEYS)})')
    duration = r.number('duration', lo=0.0, lo_open=True, hi=MAX_DURATION_S)
    onset = r.number('fault_onset', 0.0, hi=duration)
    if onset >= duration and 'fault_onset' in doc:
        raise r.fail(r.at('fault_onset'), f'fault_onset {onset:g} s is not before the end of '
                     f'the run ({duration:g} s)')
    growth = doc.get('fault_growth', 'step')
    if growth not in GROWTHS:
        raise r.fail(r.at('fault_growth'), f'fault_growth: step or ramp, got {growth!r}')
    base = r.base()
    fixed = r.fixed(base)
    factors = r.factors(base.with_changes(**fixed))
    sensors, channels, parquet = r.sensors()
    by, fractions = r.split(len(factors))
    dt = r.number('update_interval', min(UPDATE_INTERVAL_S, duration), lo=1e-4, hi=duration)
    return Design(
        source=path, text=text, name=str(doc.get('name', os.path.splitext(
            os.path.basename(path))[0])), description=str(doc.get('description', '')),
        duration=duration, seed=r.integer('seed', 0, 0),
        replicates=r.integer('replicates', 1, 1), base=base, fixed=fixed, factors=factors,
        fault_onset=onset, fault_growth=growth, sensors=sensors, channels=channels,
        parquet=parquet, split_by=by, fractions=fractions, update_interval=dt,
        lines={k: doc.lines[k] for k in doc} | {'top': doc.line})


def factor_names(design: Design) -> List[str]:
    return [f.name for f in design.factors]
