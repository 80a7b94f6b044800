"""The levels of a design's factors: speed and load profiles, fault types, plain values.

Why a module of its own: :mod:`.design` reads the document's shape; this module knows what a
level may be and checks it against the parameter specification (:mod:`gear_dyn_ros.model.
params`), so a new model parameter (a bearing fault, say) is a valid factor or fault the day it
is a field, without an edit here.

* A **profile** (``speed`` scripts ``omega_h``, ``load`` scripts ``f_m``): a number (constant),
  ``{ramp: [a, b]}`` (linear from a at t = 0 to b at the end) or ``{steps: [a, b, ...]}``
  (equal-length steps).  A load may be given as a pinion torque instead: ``{torque: T}`` with
  T a profile in N m (scripted as the scenario format's ``load_torque``).
* A **fault type**: ``none``; a name whose magnitude parameter the specification has
  (``pinion_crack`` and ``gear_crack`` are the crack faults ``pinion_fault``/``gear_fault``;
  ``X`` resolves to the first live number among ``X_severity``, ``X_amplitude``, ``X_depth``,
  ``X_size``, ``X`` and to ``X_tooth`` when that exists); or a mapping
  ``{name: label, magnitude: parameter, tooth: parameter}``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Optional, Tuple

from ..model.errors import ParameterError
from ..model.params import SPECS, STRUCTURAL
from ..model.spec import check_value, kind_of, defaults
from ..model.params import GearParams
from .errors import CorpusError

PROFILE_KINDS = ('constant', 'ramp', 'steps')
FAULT_ALIASES = {'pinion_crack': 'pinion_fault', 'gear_crack': 'gear_fault'}
MAGNITUDE_SUFFIXES = ('_severity', '_amplitude', '_depth', '_size', '')
NONE = 'none'
_KINDS = {n: kind_of(v) for n, v in defaults(GearParams).items()}


@dataclass(frozen=True)
class Profile:
    """One scripted parameter over a run: ``parameter`` is a scenario name (``omega_h``,
    ``f_m`` or ``load_torque``)."""

    parameter: str
    kind: str                       # PROFILE_KINDS
    values: Tuple[float, ...]

    @property
    def label(self) -> str:
        v = ', '.join(f'{x:g}' for x in self.values)
        return {'constant': v, 'ramp': f'ramp {v.replace(", ", " -> ")}',
                'steps': f'steps {v}'}[self.kind] + \
            (' N m' if self.parameter == 'load_torque' else '')

    @property
    def end(self) -> float:
        return self.values[-1]


@dataclass(frozen=True)
class Fault:
    """A fault type: its label and the parameters its severity and tooth factors set."""

    name: str
    magnitude: str = ''             # '' for none
    tooth: str = ''                 # '' when the fault has no tooth (a run-out)

    @property
    def healthy(self) -> bool:
        return not self.magnitude


def fail(source: str, line: int, msg: str) -> CorpusError:
    return CorpusError(f'{source}:{line}: {msg}')


def live_parameter(name: Any, source: str, line: int, what: str = 'parameter') -> str:
    """``name`` if it is a live model parameter, else the design error."""
    if not isinstance(name, str) or name not in SPECS:
        raise fail(source, line, f'unknown {what} {name!r} (not a model parameter; '
                   'gear_dyn_ros describe lists them)')
    if name in STRUCTURAL:
        raise fail(source, line, f'{name} is read-only (structural): one gear pair per '
                   'corpus, set it in parameters_file')
    return name


def check(name: str, value: Any, source: str, line: int) -> Any:
    """``value`` checked against the specification of parameter ``name`` (bad range)."""
    kind = _KINDS[name]
    if kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    try:
        check_value(name, value, kind, SPECS[name])
    except ParameterError as e:
        raise fail(source, line, str(e)) from None
    return value


def _numbers(value: Any, source: str, line: int, what: str) -> Tuple[float, ...]:
    items = value if isinstance(value, list) else [value]
    out = []
    for v in items:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise fail(source, line, f'{what}: expected finite numbers, got {v!r}')
        out.append(float(v))
    return tuple(out)


def profile(value: Any, parameter: str, source: str, line: int, torque_scale: float
            ) -> Profile:
    """A speed (``omega_h``) or load (``f_m``) level; ``{torque: ...}`` for a load in N m."""
    if isinstance(value, dict) and parameter == 'f_m' and set(value) == {'torque'}:
        inner = profile(value['torque'], 'f_m', source, line, torque_scale)
        for v in inner.values:      # checked as the f_m it scripts
            check('f_m', v * torque_scale, source, line)
        return Profile('load_torque', inner.kind, inner.values)
    if isinstance(value, dict):
        if len(value) != 1 or next(iter(value)) not in ('ramp', 'steps'):
            raise fail(source, line, f'a {parameter} profile is a number, {{ramp: [a, b]}} '
                       f'or {{steps: [a, b, ...]}}' +
                       (' or {torque: profile}' if parameter == 'f_m' else '') +
                       f', got {dict(value)!r}')
        kind = next(iter(value))
        values = _numbers(value[kind], source, line, kind)
        if kind == 'ramp' and len(values) != 2:
            raise fail(source, line, f'ramp: two values [from, to], got {len(values)}')
        if kind == 'steps' and not values:
            raise fail(source, line, 'steps: at least one value')
        if kind == 'steps' and len(values) == 1:
            kind = 'constant'           # one step is a constant: the same condition
    else:
        kind, values = 'constant', _numbers(value, source, line, parameter)
        if len(values) != 1:
            raise fail(source, line, f'{parameter}: one number per level')
    if parameter != 'load_torque':
        for v in values:
            check(parameter, v, source, line)
    return Profile(parameter, kind, values)


def fault(value: Any, source: str, line: int) -> Fault:
    """A fault type (see the module's docstring); open to any parameter the model has."""
    if value == NONE or value is None:
        return Fault(NONE)
    if isinstance(value, dict):
        unknown = set(value) - {'name', 'magnitude', 'tooth'}
        if unknown or 'name' not in value or 'magnitude' not in value:
            raise fail(source, line, 'a fault given as a mapping has name, magnitude and '
                       f'optionally tooth, got {sorted(value)}')
        mag = live_parameter(value['magnitude'], source, line, 'fault parameter')
        tooth = value.get('tooth') or ''
        if tooth:
            live_parameter(tooth, source, line, 'fault parameter')
        return Fault(str(value['name']), mag, tooth)
    if not isinstance(value, str):
        raise fail(source, line, f'a fault is a name or a mapping, got {value!r}')
    prefix = FAULT_ALIASES.get(value, value)
    for suffix in MAGNITUDE_SUFFIXES:
        name = prefix + suffix
        if name in SPECS and name not in STRUCTURAL and _KINDS[name] == 'float':
            tooth = prefix + '_tooth'
            return Fault(value, name, tooth if tooth in SPECS else '')
    raise fail(source, line, f'unknown fault {value!r}: no model parameter '
               f'{prefix}_severity, _amplitude, _depth, _size or {prefix} (known: none, '
               f'{", ".join(known_faults())})')


def known_faults() -> Tuple[str, ...]:
    """The fault names the specification resolves today (for messages and the card)."""
    out = list(FAULT_ALIASES)
    for name in SPECS:
        for suffix in MAGNITUDE_SUFFIXES[:-1]:
            if name.endswith(suffix) and name not in STRUCTURAL:
                prefix = name[:-len(suffix)]
                if prefix not in FAULT_ALIASES.values():
                    out.append(prefix)
    return tuple(dict.fromkeys(out))


def tooth_count(parameter: str) -> Optional[int]:
    """Teeth of the shaft a tooth parameter indexes (its upper bound + 1)."""
    hi = SPECS[parameter].hi if parameter in SPECS else None
    return int(hi) + 1 if hi is not None else None
