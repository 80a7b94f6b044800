"""Operating scenarios: parameters scripted over simulation time, read from a YAML file.

A scenario is a pure function of simulation time: ``values_at(t)`` gives every scripted
parameter at ``t`` (vectorised: :meth:`Scenario.schedule`), and ``changes_between(t0, t1)``
gives the changes a node or the offline driver (:mod:`gear_dyn_ros.scenario.offline`) applies at
step boundaries.  Random load is drawn at load time from the file's seed, so a scenario gives
the same values bit for bit on every machine and in every run.

File format (times in s of simulation time, values in the parameter's unit)::

    name: run_up
    duration: 4.2               # s, required
    update_interval: 0.001      # s, how often continuously varying values are re-applied
    seed: 7                     # random segments
    initial: {omega_h: 0.2}     # values at t = 0 (defaults: the GearParams given to load())
    timeline:
      omega_h:
        - {t: 0.1, ramp_to: 2.3, over: 4.0}          # linear ramp from the current value
        - {t: 4.1, set: 1.0}                         # step
      load_torque:                                   # [N m], scripted as f_m = T1 / (r1 F_unit)
        - {t: 0.5, sine: {amplitude: 3.0, frequency: 25.0, phase: 0.0}, until: 3.0}
        - {t: 0.5, random: {std: 1.0, correlation_time: 0.01}, until: 3.0}
      half_backlash:
        - {t: 0.0, rate_per_hour: 1.0e-6}            # wear, 1 um per simulated hour

Base entries (``set``, ``ramp_to``/``over``, ``rate``/``rate_per_hour`` [unit/s, unit/h],
optionally ``until``) define a piecewise-linear value with steps; ``sine`` and ``random``
entries add to it between ``t`` and ``until`` (default: the end).  ``random`` is Gaussian
(clipped at 3 std) at knots ``correlation_time`` apart, linearly interpolated.  Every entry of
a parameter is listed in time order.  Values are checked against the parameter specification
(:mod:`gear_dyn_ros.model.params`) over the whole run, the additive parts by their envelope
(sine amplitude, 3 std).  Errors name the file and line.

The seeded faults of issue 11 (``pinion_fault_severity``, ``gear_runout``, ...) are live
model parameters and scripted like any other (a crack severity ramp, say).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from ..model.derived import f_m_from_torque
from ..model.params import GearParams, SPECS
from ..model.spec import kind_of, Spec

# Names accepted for parameters the model does not have yet (none today: issue 11's seeded
# faults, once reserved here, are GearParams fields now).  The offline driver lists scripted
# reserved names in ScenarioRun.unapplied; strict=True refuses them.
RESERVED_FAULTS: Dict[str, Tuple[str, Spec]] = {}
LOAD_TORQUE = 'load_torque'           # [N m] pinion torque T1, scripted through f_m
TOP_KEYS = ('name', 'description', 'duration', 'update_interval', 'seed', 'initial',
            'timeline')
BASE_KINDS = ('set', 'ramp_to', 'rate', 'rate_per_hour')
ADD_KINDS = ('sine', 'random')
ENTRY_KEYS = {'t', 'until', 'over'} | set(BASE_KINDS) | set(ADD_KINDS)
DEFAULT_UPDATE_INTERVAL = 1e-3
MAX_RANDOM_KNOTS = 10_000_000


class ScenarioError(ValueError):
    """A bad scenario file: the message starts with ``file:line:``."""


# -- YAML with line numbers ------------------------------------------------------------------
class _Map(dict):
    """A mapping with the line of each key (``lines``) and of itself (``line``)."""

    def __init__(self, *args: Any, line: int = 1) -> None:
        super().__init__(*args)
        self.line = line
        self.lines: Dict[Any, int] = {}


class _Seq(list):
    """A sequence with the line of each item (``lines``) and of itself (``line``)."""

    def __init__(self, *args: Any, line: int = 1) -> None:
        super().__init__(*args)
        self.line = line
        self.lines: List[int] = []


class _Loader(yaml.SafeLoader):
    """SafeLoader whose mappings and sequences remember the (1-based) line of each item."""

    source = '<string>'

    def construct_mapping(self, node, deep=False):
        out = _Map(line=node.start_mark.line + 1)
        for key_node, value_node in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise ScenarioError(f'{self.source}:{key_node.start_mark.line + 1}: a key must '
                                    'be a plain name') from None
            if key in out:
                raise ScenarioError(f'{self.source}:{key_node.start_mark.line + 1}: '
                                    f'duplicate key {key!r}')
            out[key] = self.construct_object(value_node, deep=True)
            out.lines[key] = key_node.start_mark.line + 1
        return out

    def construct_sequence(self, node, deep=False):
        out = _Seq((self.construct_object(child, deep=True) for child in node.value),
                   line=node.start_mark.line + 1)
        out.lines = [child.start_mark.line + 1 for child in node.value]
        return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                        _Loader.construct_mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG,
                        _Loader.construct_sequence)


# -- the model of a scenario -----------------------------------------------------------------
@dataclass(frozen=True)
class Channel:
    """One scripted parameter: piecewise-linear base (with steps) plus additive terms."""

    name: str                   # the model parameter it drives (load_torque -> f_m)
    kind: str                   # 'float' or 'int'
    knot_t: np.ndarray          # non-decreasing; equal neighbours make a step
    knot_v: np.ndarray
    sines: Tuple[Tuple[float, float, float, float, float], ...] = ()  # t, until, A, f, phase
    randoms: Tuple[Tuple[float, float, float, np.ndarray], ...] = ()  # t, until, dt, knots
    scale: float = 1.0          # scripted unit -> model unit (load_torque: N m -> f_m)
    entries: Tuple[Tuple[float, float, str], ...] = ()   # (from, until, 'line N: what')

    def base(self, t: np.ndarray) -> np.ndarray:
        """Right-continuous piecewise-linear base value at times t."""
        i = np.searchsorted(self.knot_t, t, side='right') - 1
        out = np.empty(t.shape)
        before = i < 0
        out[before] = self.knot_v[0]
        j = np.clip(i, 0, self.knot_t.size - 1)
        nxt = np.minimum(j + 1, self.knot_t.size - 1)
        t0, t1 = self.knot_t[j], self.knot_t[nxt]
        v0, v1 = self.knot_v[j], self.knot_v[nxt]
        span = t1 - t0
        linear = (span > 0) & ~before
        with np.errstate(invalid='ignore', divide='ignore'):
            frac = np.where(linear, (t - t0) / np.where(span > 0, span, 1.0), 0.0)
        val = v0 + frac * (v1 - v0)
        out[~before] = val[~before]
        return out

    def values(self, t: np.ndarray) -> np.ndarray:
        """Scripted value (model units) at times t."""
        v = self.base(t)
        for t0, t1, amp, freq, phase in self.sines:
            on = (t >= t0) & (t < t1)
            v = v + np.where(on, amp * np.sin(2.0 * math.pi * freq * (t - t0) + phase), 0.0)
        for t0, t1, dt, knots in self.randoms:
            on = (t >= t0) & (t < t1)
            x = np.clip((t - t0) / dt, 0.0, knots.size - 1.0)
            v = v + np.where(on, np.interp(x, np.arange(knots.size, dtype=float), knots), 0.0)
        v = v * self.scale
        if self.kind == 'int':
            return np.rint(v).astype(np.int64)
        return v

    def breaks(self) -> np.ndarray:
        """Times where the value may jump (steps, starts and ends of additive terms)."""
        t = [a for a, b in zip(self.knot_t[:-1], self.knot_t[1:]) if a == b]
        t += [s[0] for s in self.sines] + [s[1] for s in self.sines]
        t += [r[0] for r in self.randoms] + [r[1] for r in self.randoms]
        return np.unique(np.array(t, dtype=float))


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario (use :meth:`load` or :meth:`from_text`)."""

    name: str
    description: str
    duration: float
    update_interval: float
    seed: int
    channels: Dict[str, Channel]
    source: str = '<string>'
    reserved: Tuple[str, ...] = field(default=())     # reserved fault names it scripts
    params: GearParams = field(default_factory=GearParams)   # defaults of unscripted values

    def start_params(self) -> GearParams:
        """``params`` with the model parameters' values at t = 0 (faults left out)."""
        first = {k: v for k, v in self.values_at(0.0).items() if k not in RESERVED_FAULTS}
        return self.params.with_changes(**first)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def load(cls, path: str, params: Optional[GearParams] = None) -> 'Scenario':
        """Read and validate a scenario file; ``params`` gives the starting values."""
        try:
            with open(path, 'r', encoding='utf-8') as f:
                text = f.read()
        except OSError as e:
            raise ScenarioError(f'{path}: cannot read the scenario: {e.strerror}') from None
        return cls.from_text(text, params, source=str(path))

    @classmethod
    def from_text(cls, text: str, params: Optional[GearParams] = None,
                  source: str = '<string>') -> 'Scenario':
        return _Builder(source, params or GearParams()).build(text)

    # -- evaluation -----------------------------------------------------------------------
    @property
    def names(self) -> Tuple[str, ...]:
        """The model parameters this scenario drives."""
        return tuple(self.channels)

    def values_at(self, t: float) -> Dict[str, Any]:
        """{parameter: value} at simulation time t [s] (Python float / int)."""
        arr = np.array([float(t)])
        return {n: c.values(arr)[0].item() for n, c in self.channels.items()}

    def schedule(self, t: Sequence[float]) -> Dict[str, np.ndarray]:
        """{parameter: values at each of the times t} (vectorised ``values_at``)."""
        arr = np.asarray(t, dtype=float)
        return {n: c.values(arr) for n, c in self.channels.items()}

    def active_at(self, t: float) -> Dict[str, List[str]]:
        """{parameter: ['line N: what ...']} of the entries acting at t: the ground truth a
        node reports in /diagnostics (the scenario step)."""
        out: Dict[str, List[str]] = {}
        for name, c in self.channels.items():
            now = [text for t0, t1, text in c.entries if t0 <= t < t1]
            if now:
                out[name] = now
        return out

    def breaks_between(self, t0: float, t1: float) -> np.ndarray:
        """Times in (t0, t1) where some value jumps: a chunk is split there."""
        if not self.channels:
            return np.empty(0)
        b = np.unique(np.concatenate([c.breaks() for c in self.channels.values()]))
        return b[(b > t0) & (b < t1)]

    def changes_between(self, t0: float, t1: float) -> List[Tuple[float, Dict[str, Any]]]:
        """[(t, {parameter: new value})] to apply in (t0, t1], in time order.

        Each jump inside (t0, t1) gets its own entry at its time, and ``t1`` gets every value
        that differs from the last one applied.  A value therefore holds from one boundary to
        the next (sample and hold at the update grid); parameters that did not change are not
        listed.
        """
        if not t1 > t0:
            raise ValueError(f'changes_between needs t1 > t0, got {t0}, {t1}')
        points = np.concatenate([self.breaks_between(t0, t1), [t1]])
        last = self.values_at(t0)
        out = []
        for p in points:
            now = self.values_at(float(p))
            diff = {n: v for n, v in now.items() if v != last[n]}
            if diff:
                out.append((float(p), diff))
            last = now
        return out


# -- building and validating -----------------------------------------------------------------
class _Builder:

    def __init__(self, source: str, params: GearParams) -> None:
        self.source = source
        self.params = params
        self.torque_scale = f_m_from_torque(params, 1.0)
        self.update_interval = DEFAULT_UPDATE_INTERVAL

    def fail(self, line: int, msg: str) -> ScenarioError:
        return ScenarioError(f'{self.source}:{line}: {msg}')

    def build(self, text: str) -> Scenario:
        try:
            doc = yaml.load(text, Loader=type('L', (_Loader,), {'source': self.source}))
        except ScenarioError:
            raise
        except yaml.YAMLError as e:
            mark = getattr(e, 'problem_mark', None)
            line = mark.line + 1 if mark is not None else 1
            raise self.fail(line, f'not valid YAML: {getattr(e, "problem", e)}') from None
        if not isinstance(doc, _Map):
            raise self.fail(1, 'a scenario is a mapping with a "timeline" key')
        for key in doc:
            if key not in TOP_KEYS:
                raise self.fail(doc.lines[key], f'unknown key {key!r} (expected one of '
                                f'{", ".join(TOP_KEYS)})')
        duration = self.number(doc, 'duration', doc.line, required=True)
        if not duration > 0:
            raise self.fail(doc.lines['duration'], f'duration must be > 0 s, got {duration}')
        dt = self.number(doc, 'update_interval', doc.line,
                         default=min(DEFAULT_UPDATE_INTERVAL, duration))
        if not 0 < dt <= duration:
            raise self.fail(doc.lines.get('update_interval', doc.line),
                            f'update_interval must be in (0, duration], got {dt}')
        self.update_interval = dt
        seed = doc.get('seed', 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.fail(doc.lines.get('seed', doc.line), 'seed must be an integer >= 0')
        initial = doc.get('initial', _Map())
        timeline = doc.get('timeline', _Map())
        for key, val in (('initial', initial), ('timeline', timeline)):
            if not isinstance(val, _Map):
                raise self.fail(doc.lines.get(key, doc.line), f'{key} must be a mapping')
        names = list(dict.fromkeys(list(initial) + list(timeline)))
        channels: Dict[str, Channel] = {}
        reserved = []
        for i, name in enumerate(names):
            line = initial.lines.get(name) or timeline.lines[name]
            model_name, kind, spec, scale = self.resolve(name, line)
            if model_name in channels:
                raise self.fail(line, f'{name!r} and f_m script the same parameter')
            start = self.start_value(name, model_name, initial, kind, spec, scale)
            entries = timeline.get(name)
            if entries is None:
                entries = _Seq(line=line)
            if not isinstance(entries, _Seq):
                raise self.fail(timeline.lines[name], f'{name}: expected a list of entries')
            ch = self.channel(name, model_name, kind, spec, scale, start, line, entries,
                              duration, seed, i)
            channels[model_name] = ch
            if name in RESERVED_FAULTS:
                reserved.append(name)
        return Scenario(name=str(doc.get('name', '')), description=str(doc.get('description',
                        '')), duration=duration, update_interval=dt, seed=seed,
                        channels=channels, source=self.source, reserved=tuple(reserved),
                        params=self.params)

    def number(self, m: _Map, key: str, line: int, required: bool = False,
               default: Optional[float] = None) -> float:
        if key not in m:
            if required:
                raise self.fail(line, f'missing {key!r}')
            return default
        v = m[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(m.lines[key], f'{key} must be a finite number, got {v!r}')
        return float(v)

    def resolve(self, name: Any, line: int) -> Tuple[str, str, Spec, float]:
        """(model parameter, kind, spec in scripted units, scripted -> model scale)."""
        if name == LOAD_TORQUE:
            s = SPECS['f_m']
            k = self.torque_scale
            return 'f_m', 'float', Spec('N m', 'pinion load torque T1', s.lo / k, s.hi / k), k
        if name in RESERVED_FAULTS:
            kind, spec = RESERVED_FAULTS[name]
            return name, kind, spec, 1.0
        if name not in SPECS:
            raise self.fail(line, f'unknown parameter {name!r}; scriptable: '
                            f'{", ".join(sorted(self.scriptable()))}')
        spec = SPECS[name]
        if spec.read_only:
            raise self.fail(line, f'{name} is structural (read-only while running): it '
                            'cannot be scripted')
        kind = kind_of(getattr(self.params, name))
        if kind not in ('float', 'int'):
            raise self.fail(line, f'{name} is a {kind} parameter: only numbers can be scripted')
        return name, kind, spec, 1.0

    def scriptable(self) -> List[str]:
        live = [n for n, s in SPECS.items() if not s.read_only
                and kind_of(getattr(self.params, n)) in ('float', 'int')]
        return live + [LOAD_TORQUE] + list(RESERVED_FAULTS)

    def start_value(self, name: str, model_name: str, initial: _Map, kind: str, spec: Spec,
                    scale: float) -> float:
        if name in initial:
            v = self.value(initial[name], name, initial.lines[name], kind, spec)
            return v
        if model_name in RESERVED_FAULTS:
            return float(RESERVED_FAULTS[model_name][1].lo)      # faults start off
        return float(getattr(self.params, model_name)) / scale

    def value(self, v: Any, name: str, line: int, kind: str, spec: Spec) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(line, f'{name}: expected a finite number, got {v!r}')
        if kind == 'int' and float(v) != int(v):
            raise self.fail(line, f'{name}: expected an integer, got {v}')
        self.check_range(v, 0.0, name, line, spec)
        return float(v)

    def check_range(self, v: float, envelope: float, name: str, line: int, spec: Spec) -> None:
        lo_bad = spec.lo is not None and (v - envelope < spec.lo
                                          or (spec.lo_open and v - envelope <= spec.lo))
        hi_bad = spec.hi is not None and (v + envelope > spec.hi
                                          or (spec.hi_open and v + envelope >= spec.hi))
        if lo_bad or hi_bad:
            what = f'{v:g}' if envelope == 0 else f'{v:g} +- {envelope:g}'
            unit = f' {spec.unit}' if spec.unit not in ('', '1') else ''
            raise self.fail(line, f'{name}: {what}{unit} outside {spec.bounds_text()}'
                            + (f' ({spec.note})' if spec.note else ''))

    def channel(self, name: str, model_name: str, kind: str, spec: Spec, scale: float,
                start: float, start_line: int, entries: _Seq, duration: float, seed: int,
                index: int) -> Channel:
        kt, kv, kl = [0.0], [start], [start_line]       # knots (time, value, line)
        slope, slope_until = 0.0, math.inf
        last_t = 0.0
        sines, randoms, adds = [], [], []
        described: List[List[Any]] = []                   # [from, until, text]

        def current(at: float) -> float:
            return kv[-1] + slope * (min(at, slope_until) - kt[-1])

        for j, e in enumerate(entries):
            line = entries.lines[j]
            if not isinstance(e, _Map):
                raise self.fail(line, f'{name}: an entry is a mapping like '
                                '{t: 1.0, set: 2.0}')
            for key in e:
                if key not in ENTRY_KEYS:
                    raise self.fail(e.lines[key], f'{name}: unknown entry key {key!r} '
                                    f'(expected {", ".join(sorted(ENTRY_KEYS))})')
            kinds = [k for k in BASE_KINDS + ADD_KINDS if k in e]
            if len(kinds) != 1:
                raise self.fail(line, f'{name}: an entry needs exactly one of '
                                f'{", ".join(BASE_KINDS + ADD_KINDS)}')
            what = kinds[0]
            body_text = dict(e[what]) if isinstance(e[what], dict) else e[what]
            t = self.number(e, 't', line, required=True)
            if t < last_t:
                raise self.fail(e.lines['t'], f'{name}: times must not decrease '
                                f'(t = {t:g} s after t = {last_t:g} s)')
            if t > duration:
                raise self.fail(e.lines['t'], f'{name}: t = {t:g} s is after the end '
                                f'(duration {duration:g} s)')
            until = self.number(e, 'until', line, default=duration)
            if 'until' in e and not until > t:
                raise self.fail(e.lines['until'], f'{name}: until must be > t')
            if kind == 'int' and what != 'set':
                raise self.fail(line, f'{name} is an integer: only "set" entries apply')
            if what in BASE_KINDS:
                if t < kt[-1]:
                    raise self.fail(e.lines['t'], f'{name}: starts at {t:g} s, inside the '
                                    f'ramp that ends at {kt[-1]:g} s')
                v_t = current(t)
                if slope:                       # close the running rate where it stops
                    end = min(t, slope_until)
                    kv.append(current(end))
                    kt.append(end)
                    kl.append(line)
                slope, slope_until = 0.0, math.inf
                if what == 'set':
                    v = self.value(e['set'], name, e.lines['set'], kind, spec)
                    kt += [t, t]
                    kv += [v_t, v]
                    kl += [line, line]
                elif what == 'ramp_to':
                    v = self.value(e['ramp_to'], name, e.lines['ramp_to'], kind, spec)
                    over = self.number(e, 'over', line, required=True)
                    if not over > 0:
                        raise self.fail(e.lines['over'], f'{name}: over must be > 0 s')
                    kt += [t, t + over]
                    kv += [v_t, v]
                    kl += [line, line]
                else:
                    rate = self.number(e, what, line)
                    slope = rate / 3600.0 if what == 'rate_per_hour' else rate
                    slope_until = until
                    kt.append(t)
                    kv.append(v_t)
                    kl.append(line)
                for d in described:                      # a base entry ends the last
                    if d[3] and d[1] > t:
                        d[1] = t
                end_t = t + e['over'] if what == 'ramp_to' else \
                    (until if what in ('rate', 'rate_per_hour') and 'until' in e else duration)
                described.append([t, end_t, f'line {line}: {what} {body_text}', True])
                last_t = t
            else:
                body = e[what]
                if not isinstance(body, _Map):
                    raise self.fail(e.lines[what], f'{name}: {what} takes a mapping')
                if what == 'sine':
                    sines.append(self.sine(body, name, t, until))
                    adds.append((t, until, abs(sines[-1][2]), line))
                else:
                    randoms.append(self.random(body, name, t, until, [seed, index, j]))
                    adds.append((t, until, 3.0 * self.number(body, 'std', body.line), line))
                described.append([t, until, f'line {line}: {what} {body_text}', False])
                last_t = t
        if slope:
            end = min(duration, slope_until)
            kv.append(current(end))
            kt.append(end)
            kl.append(kl[-1])
        ktn, kvn = np.array(kt), np.array(kv)
        for v, line in zip(kv, kl):
            self.check_range(v, 0.0, name, line, spec)
        self.check_envelopes(ktn, kvn, adds, name, model_name, kind, spec)
        return Channel(name=model_name, kind=kind, knot_t=ktn, knot_v=kvn, sines=tuple(sines),
                       randoms=tuple(randoms), scale=scale,
                       entries=tuple((d[0], d[1], d[2]) for d in described))

    def sine(self, body: _Map, name: str, t: float, until: float) -> tuple:
        """(t, until, amplitude, frequency, phase) of a ``sine`` entry, checked."""
        self.only(body, ('amplitude', 'frequency', 'phase'), name, 'sine')
        amp = self.number(body, 'amplitude', body.line, required=True)
        freq = self.number(body, 'frequency', body.line, required=True)
        phase = self.number(body, 'phase', body.line, default=0.0)
        nyquist = 0.5 / self.update_interval
        if not 0 <= freq < nyquist:
            raise self.fail(body.lines['frequency'], f'{name}: frequency must be '
                            f'in [0, {nyquist:g}) Hz, the Nyquist frequency of '
                            f'update_interval {self.update_interval:g} s')
        return (t, until, amp, freq, phase)

    def random(self, body: _Map, name: str, t: float, until: float,
               default_seed: List[int]) -> tuple:
        """(t, until, correlation time, knots) of a seeded ``random`` entry, checked."""
        self.only(body, ('std', 'correlation_time', 'seed'), name, 'random')
        std = self.number(body, 'std', body.line, required=True)
        tc = self.number(body, 'correlation_time', body.line, required=True)
        if std < 0 or not tc >= self.update_interval:
            raise self.fail(body.line, f'{name}: random needs std >= 0 and '
                            'correlation_time >= update_interval '
                            f'({self.update_interval:g} s)')
        n = int(math.ceil((until - t) / tc)) + 2
        if n > MAX_RANDOM_KNOTS:
            raise self.fail(body.line, f'{name}: {n} random knots; raise '
                            'correlation_time')
        own = body.get('seed', None)
        if own is not None and (isinstance(own, bool) or not isinstance(own, int)
                                or own < 0):
            raise self.fail(body.lines['seed'], f'{name}: seed must be an integer >= 0')
        ss = np.random.SeedSequence(default_seed if own is None else [int(own)])
        knots = np.clip(np.random.default_rng(ss).standard_normal(n), -3.0, 3.0)
        return (t, until, tc, knots * std)

    def check_envelopes(self, ktn: np.ndarray, kvn: np.ndarray, adds: List[tuple], name: str,
                        model_name: str, kind: str, spec: Spec) -> None:
        """The base schedule plus every additive term overlapping it stays in range."""
        for t0, t1, _, line in adds:
            inside = (ktn >= t0) & (ktn <= t1)
            edge = Channel(model_name, kind, ktn, kvn).base(np.array([t0, t1]))
            values = np.concatenate([kvn[inside], edge])
            env = sum(a for s0, s1, a, _ in adds if s0 < t1 and s1 > t0)
            self.check_range(float(values.min()), env, name, line, spec)
            self.check_range(float(values.max()), env, name, line, spec)

    def only(self, body: _Map, keys: Sequence[str], name: str, what: str) -> None:
        for key in body:
            if key not in keys:
                raise self.fail(body.lines[key], f'{name}: {what} has no key {key!r} '
                                f'(expected {", ".join(keys)})')
