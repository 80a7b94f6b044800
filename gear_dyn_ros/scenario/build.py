"""Building and validating a scenario: the document's keys, entries and channels.

Why apart from :mod:`.format`: this is the one place that knows the file's vocabulary (the keys,
the entry kinds, the reserved names) and the rules a file must obey; the loaded
:class:`~gear_dyn_ros.scenario.format.Scenario` only evaluates what was built here.
"""

from __future__ import annotations

import math
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..model.derived import f_m_from_torque
from ..model.params import GearParams, SPECS
from ..model.spec import kind_of, Spec
from .channel import Channel
from .errors import ScenarioError
from .yaml_lines import LineMap, LineSeq, parse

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
# What one scenario may cost (docs/nvh.md "Limits").  Every boundary of the update grid costs
# the node a parameter set (about 0.5 ms), so the grid is at most 10 kHz; random knots are
# 8 bytes each and every value evaluation walks all additive terms.
MIN_UPDATE_INTERVAL = 1e-4            # s
MAX_RANDOM_KNOTS = 1_000_000          # over all random entries together (8 MB)
MAX_TERMS = 32                        # sine and random entries together


class Builder:
    """Validates a scenario document entry by entry; every refusal names its line."""

    def __init__(self, source: str, params: GearParams,
                 deadline: Optional[float] = None) -> None:
        self.source = source
        self.params = params
        self.torque_scale = f_m_from_torque(params, 1.0)
        self.update_interval = DEFAULT_UPDATE_INTERVAL
        self.deadline = deadline            # time.monotonic() past which building stops
        self.knots = 0                      # random knots drawn so far
        self.terms = 0                      # additive entries so far

    def fail(self, line: int, msg: str) -> ScenarioError:
        return ScenarioError(f'{self.source}:{line}: {msg}')

    def build(self, text: str) -> Dict[str, Any]:
        """The keyword arguments of :class:`~gear_dyn_ros.scenario.format.Scenario`."""
        doc = parse(text, self.source, self.deadline)
        if not isinstance(doc, LineMap):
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
        if not min(MIN_UPDATE_INTERVAL, duration) <= dt <= duration:
            raise self.fail(doc.lines.get('update_interval', doc.line),
                            f'update_interval must be in [{MIN_UPDATE_INTERVAL:g} s, duration], '
                            f'got {dt:g}')
        self.update_interval = dt
        seed = doc.get('seed', 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.fail(doc.lines.get('seed', doc.line), 'seed must be an integer >= 0')
        initial = doc.get('initial', LineMap())
        timeline = doc.get('timeline', LineMap())
        for key, val in (('initial', initial), ('timeline', timeline)):
            if not isinstance(val, LineMap):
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
                entries = LineSeq(line=line)
            if not isinstance(entries, LineSeq):
                raise self.fail(timeline.lines[name], f'{name}: expected a list of entries')
            ch = self.channel(name, model_name, kind, spec, scale, start, line, entries,
                              duration, seed, i)
            channels[model_name] = ch
            if name in RESERVED_FAULTS:
                reserved.append(name)
        return dict(name=str(doc.get('name', '')), description=str(doc.get('description', '')),
                    duration=duration, update_interval=dt, seed=seed, channels=channels,
                    source=self.source, reserved=tuple(reserved), params=self.params)

    def number(self, m: LineMap, key: str, line: int, required: bool = False,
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

    def start_value(self, name: str, model_name: str, initial: LineMap, kind: str, spec: Spec,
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
                start: float, start_line: int, entries: LineSeq, duration: float, seed: int,
                index: int) -> Channel:
        kt, kv, kl = [0.0], [start], [start_line]       # knots (time, value, line)
        slope, slope_until = 0.0, math.inf
        last_t = 0.0
        sines, randoms, adds = [], [], []
        described: List[List[Any]] = []                   # [from, until, text, base?]
        last_base: Optional[List[Any]] = None

        def current(at: float) -> float:
            return kv[-1] + slope * (min(at, slope_until) - kt[-1])

        for j, e in enumerate(entries):
            line = entries.lines[j]
            self.in_time(line)
            if not isinstance(e, LineMap):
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
                # A base entry ends the one before it.  Times never decrease, so every
                # earlier base entry already ends at or before the last one's start: only
                # the last can still be open.
                if last_base is not None and last_base[1] > t:
                    last_base[1] = t
                end_t = t + e['over'] if what == 'ramp_to' else \
                    (until if what in ('rate', 'rate_per_hour') and 'until' in e else duration)
                last_base = [t, end_t, f'line {line}: {what} {body_text}', True]
                described.append(last_base)
                last_t = t
            else:
                body = e[what]
                if not isinstance(body, LineMap):
                    raise self.fail(e.lines[what], f'{name}: {what} takes a mapping')
                self.terms += 1
                if self.terms > MAX_TERMS:
                    raise self.fail(line, f'{name}: more than {MAX_TERMS} sine and random '
                                    'entries in one scenario')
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

    def sine(self, body: LineMap, name: str, t: float, until: float) -> tuple:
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

    def random(self, body: LineMap, name: str, t: float, until: float,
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
        if self.knots + n > MAX_RANDOM_KNOTS:
            raise self.fail(body.line, f'{name}: {n} random knots, with the other random '
                            f'entries more than {MAX_RANDOM_KNOTS} ((until - t) / '
                            'correlation_time); raise correlation_time')
        self.knots += n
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

    def in_time(self, line: int) -> None:
        """Refuse once the deadline has passed (a live load must not hold the node)."""
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise self.fail(line, 'reading stopped here: it took too long (the file is too '
                            'large or too complex)')

    def only(self, body: LineMap, keys: Sequence[str], name: str, what: str) -> None:
        for key in body:
            if key not in keys:
                raise self.fail(body.lines[key], f'{name}: {what} has no key {key!r} '
                                f'(expected {", ".join(keys)})')
