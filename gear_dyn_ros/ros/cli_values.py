"""Parameter values as the ``ros2 param`` CLI sends them, in the types the node declares.

Why: ``ros2 param load`` (and ``ros2 param set``) turn each YAML value into a ParameterValue
by printing it with ``str()`` and guessing its type again (rclpy's
``parameter_dict_from_yaml_file`` -> ``get_parameter_value``).  PyYAML reads YAML 1.1, where a
float needs a dot: ``str(4e-05)`` is ``'4e-05'`` and comes back as the *string* '4e-05'.  So a
dump's ``half_backlash: 4.0e-05`` arrives as a string, ``bearing_half_clearance: [1.0e-05,
...]`` as a string array (or, mixed with plain floats, as one string '[1e-05, 0.05]'), an
empty ``bearing_damping_ratios: []`` as a bool array, and ``1`` for a double as an integer;
rclpy refuses each with a type error before the node sees it.

Here, in the node's pre-set callback, a value whose declared type is double or double array
and that *is* such a number written another way (a float literal in a string, an integer that
a double holds exactly, an empty array of any type) is given the declared type, with the very
double the literal spells (``float('4e-05') == 4e-05`` bit for bit).  Anything else passes
unchanged and is refused as before.
"""

from __future__ import annotations

import re
from typing import Any, Dict, List, Optional, Sequence

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
import yaml

DOUBLE = ParameterType.PARAMETER_DOUBLE
DOUBLE_ARRAY = ParameterType.PARAMETER_DOUBLE_ARRAY
# What Python's repr() of a double looks like (no '_' digit groups, no hex).
_FLOAT = re.compile(r'[-+]?((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|nan)', re.IGNORECASE)
_ARRAYS = (Parameter.Type.BOOL_ARRAY, Parameter.Type.INTEGER_ARRAY,
           Parameter.Type.STRING_ARRAY, Parameter.Type.BYTE_ARRAY)


def _double(value: Any) -> Optional[float]:
    """The double ``value`` spells exactly, or None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, float):
        return value
    if isinstance(value, int):
        as_float = float(value)
        return as_float if int(as_float) == value else None
    if isinstance(value, str) and _FLOAT.fullmatch(value.strip()):
        return float(value)
    return None


def _doubles(values: Sequence[Any]) -> Optional[List[float]]:
    out = [_double(v) for v in values]
    return None if any(v is None for v in out) else out


def _as_double_array(p: Parameter) -> Optional[List[float]]:
    if p.type_ in _ARRAYS:
        return [] if len(p.value) == 0 else _doubles(list(p.value))
    if p.type_ == Parameter.Type.STRING:      # a mixed list: rclpy kept its str() whole
        try:
            parsed = yaml.safe_load(p.value)
        except yaml.YAMLError:
            return None
        return _doubles(parsed) if isinstance(parsed, list) else None
    return None


def as_declared(params: List[Parameter], expected: Dict[str, int]) -> List[Parameter]:
    """``params`` with every CLI-mangled double or double array in its declared type."""
    out = []
    for p in params:
        want = expected.get(p.name)
        fixed = None
        if want == DOUBLE and p.type_ in (Parameter.Type.STRING, Parameter.Type.INTEGER):
            value = _double(p.value)
            if value is not None:
                fixed = Parameter(p.name, Parameter.Type.DOUBLE, value)
        elif want == DOUBLE_ARRAY:
            values = _as_double_array(p)
            if values is not None:
                fixed = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, values)
        out.append(fixed or p)
    return out
