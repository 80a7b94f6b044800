"""Parameter specifications: every fact about a parameter in one place, next to its field.

A settings dataclass (the model's :class:`~gear_dyn_ros.model.params.GearParams`, the node's
own settings, the recorder's) declares each field with :func:`param`, which stores a
:class:`Spec` in the field's metadata: default, unit, bounds, whether it may change while a
node runs, a description and any constraint a range cannot say.  Validation, the ROS
declarations and descriptors, ``config/gear_params.yaml`` and ``docs/parameters.md`` are all
derived from (or tested against) these specifications, so adding a parameter is one edit plus
its physics.

Pure Python: the model room stays free of ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field, Field, fields, replace
import math
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from .errors import ParameterError

SPEC_KEY = 'gear_dyn_spec'


@dataclass(frozen=True)
class Spec:
    """What one parameter is and which values it accepts."""

    unit: str                           # SI unit, '1' for dimensionless, '' for text/flags
    description: str
    lo: Optional[float] = None          # lower bound (each entry of an array)
    hi: Optional[float] = None          # upper bound
    lo_open: bool = False               # lower bound itself excluded
    hi_open: bool = False               # upper bound itself excluded
    read_only: bool = False             # fixed once a node runs (structural)
    lengths: Tuple[int, ...] = ()       # allowed array lengths (arrays only)
    choices: Tuple[Any, ...] = ()       # allowed strings (or integers)
    note: str = ''                      # constraint the bounds cannot express (human text)

    def bounds_text(self) -> str:
        """'(0, 20]'-style interval, '' when unbounded."""
        if self.lo is None and self.hi is None:
            return ''
        lo = '-inf' if self.lo is None else f'{self.lo:g}'
        hi = 'inf' if self.hi is None else f'{self.hi:g}'
        return f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}"

    def constraints_text(self, bounds: bool = True) -> str:
        """Everything a reader needs to pick a valid value, as one line (open bounds too)."""
        parts = []
        if bounds and (self.lo_open or self.hi_open):
            parts.append(f'in {self.bounds_text()}')
        if self.lengths:
            parts.append(' or '.join(str(n) for n in self.lengths) + ' values')
        if self.lengths and (self.lo is not None or self.hi is not None):
            parts.append('range applies to each entry')
        if self.choices:
            parts.append('one of ' + ', '.join(repr(c) for c in self.choices))
        if self.note:
            parts.append(self.note)
        return '; '.join(parts)


def param(default: Any, unit: str, description: str, **spec: Any) -> Any:
    """A dataclass field carrying its :class:`Spec` (lists get a fresh copy per instance)."""
    meta = {SPEC_KEY: Spec(unit=unit, description=description, **spec)}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


def spec_of(f: Field) -> Spec:
    return f.metadata[SPEC_KEY]


def specs(cls: Any) -> Dict[str, Spec]:
    """{name: Spec} of a settings dataclass, in declaration order."""
    return {f.name: spec_of(f) for f in fields(cls) if SPEC_KEY in f.metadata}


def defaults(cls: Any) -> Dict[str, Any]:
    """{name: default value} of a settings dataclass."""
    instance = cls()
    return {name: getattr(instance, name) for name in specs(cls)}


def kind_of(value: Any) -> str:
    """'bool' | 'int' | 'float' | 'str' | 'float_array': the type a default stands for."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'float'
    if isinstance(value, str):
        return 'str'
    if isinstance(value, (list, tuple)):
        return 'float_array'
    raise TypeError(f'no parameter kind for {type(value).__name__}')


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_value(name: str, value: Any, kind: str, s: Spec) -> None:
    """Raise ParameterError (a ValueError) naming ``name`` if ``value`` is not of ``kind`` or
    breaks ``s``."""
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ParameterError(f'{name}: expected a bool')
        return
    if kind == 'str':
        if not isinstance(value, str):
            raise ParameterError(f'{name}: expected a string, got {type(value).__name__}')
        if s.choices and value not in s.choices:
            raise ParameterError(f'{name}: {value!r} not one of {s.choices}')
        return
    if kind == 'int' and not (isinstance(value, int) and not isinstance(value, bool)):
        if _is_number(value):
            raise ParameterError(f'{name}: expected an integer')
    values = list(value) if kind == 'float_array' and isinstance(value, (list, tuple)) \
        else [value]
    if kind == 'float_array' and not isinstance(value, (list, tuple)):
        raise ParameterError(f'{name}: expected a list of numbers')
    for v in values:
        if not _is_number(v):
            raise ParameterError(f'{name}: expected a number, got {type(v).__name__}')
        if not math.isfinite(v):
            raise ParameterError(f'{name}: must be finite, got {v}')
    for v in values:
        low = s.lo is not None and (v < s.lo or (s.lo_open and v == s.lo))
        high = s.hi is not None and (v > s.hi or (s.hi_open and v == s.hi))
        if low or high:
            note = f' ({s.note})' if s.note else ''
            raise ParameterError(f'{name}: {v} outside {s.bounds_text()}{note}')
    if kind == 'int' and s.choices and value not in s.choices:
        raise ParameterError(f'{name}: {value!r} not one of {s.choices}')
    if s.lengths and len(values) not in s.lengths:
        raise ParameterError(f'{name}: needs {" or ".join(map(str, s.lengths))} values, '
                             f'got {len(values)}')


def validate_fields(obj: Any) -> None:
    """Check every specified field of a settings dataclass instance (ValueError on the first)."""
    template = type(obj)()
    for name, s in specs(type(obj)).items():
        check_value(name, getattr(obj, name), kind_of(getattr(template, name)), s)


def changed(obj: Any, changes: Dict[str, Any],
            check: Optional[Callable[[Any], None]] = None) -> Any:
    """A validated copy of ``obj`` with ``changes``; ValueError names the offending parameter."""
    known = specs(type(obj))
    unknown = sorted(set(changes) - set(known))
    if unknown:
        raise ParameterError(f'unknown parameter(s): {unknown}')
    new = replace(obj, **changes)
    validate_fields(new)
    if check is not None:
        check(new)
    return new


def coerce(name: str, value: Any, kind: str) -> Any:
    """A value from YAML/JSON/ROS in the Python type of its field (2 -> 2.0 for a float)."""
    if kind == 'float' and _is_number(value):
        return float(value)
    if kind == 'int' and isinstance(value, float) and value.is_integer():
        return int(value)
    if kind == 'float_array':
        if value is None:
            return []
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            return [float(v) if _is_number(v) else v for v in value]
    return value


def iter_specs(classes: Sequence[Any]) -> Iterator[Tuple[str, Any, Spec]]:
    """(name, default, spec) over several settings classes, in order."""
    for cls in classes:
        values = defaults(cls)
        for name, s in specs(cls).items():
            yield name, values[name], s


def names(cls: Any) -> List[str]:
    return list(specs(cls))
