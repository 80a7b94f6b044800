"""ROS parameters <-> Foxglove ws-protocol parameters, named as foxglove_bridge names them.

A parameter ``omega_h`` of node ``/gear_dyn`` is ``/gear_dyn.omega_h`` on the protocol (the
convention of the C++ foxglove_bridge, so existing Foxglove layouts and habits carry over); the
bare name is accepted on set/get too.  JSON has one number type, so a whole number sent for a
double parameter becomes a double (as the C++ bridge does); nothing else is coerced, so a wrong
type reaches the node's validation and is refused there with the same reason as over DDS.
"""

from __future__ import annotations

from typing import Any, Optional, Tuple

import foxglove
from foxglove import ParameterType as FoxType
from rclpy.parameter import Parameter


class ConversionError(ValueError):
    """A Foxglove value that has no ROS parameter form."""


def protocol_name(prefix: str, name: str) -> str:
    """'omega_h' -> '/gear_dyn.omega_h' (prefix = node's fully qualified name)."""
    return f'{prefix}.{name}'


def ros_name(prefix: str, name: str) -> Optional[str]:
    """'/gear_dyn.omega_h' or 'omega_h' -> 'omega_h'; None for another node's parameter."""
    head = prefix + '.'
    if name.startswith(head):
        return name[len(head):]
    if name.startswith('/'):
        return None
    return name


def to_foxglove(name: str, param: Parameter) -> foxglove.Parameter:
    """A ROS parameter as the protocol shows it (type hints keep doubles doubles)."""
    t = param.type_
    value = param.value
    if t == Parameter.Type.NOT_SET:
        return foxglove.Parameter(name)
    if t == Parameter.Type.DOUBLE:
        return foxglove.Parameter(name, value=float(value), type=FoxType.Float64)
    if t == Parameter.Type.DOUBLE_ARRAY:
        return foxglove.Parameter(name, value=[float(v) for v in value],
                                  type=FoxType.Float64Array)
    if t == Parameter.Type.BYTE_ARRAY:
        return foxglove.Parameter(name, value=bytes(bytearray(value)), type=FoxType.ByteArray)
    if t in (Parameter.Type.BOOL_ARRAY, Parameter.Type.INTEGER_ARRAY,
             Parameter.Type.STRING_ARRAY):
        return foxglove.Parameter(name, value=list(value))
    return foxglove.Parameter(name, value=value)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def from_foxglove(name: str, param: foxglove.Parameter, declared: Parameter.Type) -> Parameter:
    """A protocol value as the ROS parameter the DDS SetParameters request would carry."""
    try:
        value = param.get_value()
    except ValueError as exc:         # bad base64 of a byte array
        raise ConversionError(f'{name}: {exc}') from exc
    if value is None:
        return Parameter(name, Parameter.Type.NOT_SET)
    if declared == Parameter.Type.DOUBLE and _is_number(value):
        return Parameter(name, Parameter.Type.DOUBLE, float(value))
    if declared == Parameter.Type.DOUBLE_ARRAY and isinstance(value, list) \
            and all(_is_number(v) for v in value):
        return Parameter(name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value])
    if declared == Parameter.Type.BYTE_ARRAY and isinstance(value, (bytes, bytearray)):
        return Parameter(name, Parameter.Type.BYTE_ARRAY, [bytes([b]) for b in value])
    if isinstance(value, dict):
        raise ConversionError(f'{name}: a dictionary value has no ROS parameter type')
    try:
        return Parameter(name, value=value)
    except (TypeError, ValueError) as exc:
        raise ConversionError(f'{name}: {value!r} has no ROS parameter type ({exc})') from exc


def split(prefix: str, params) -> Tuple[list, list]:
    """(this node's (protocol name, ros name, param)), (protocol names of other nodes)."""
    mine, other = [], []
    for p in params:
        rn = ros_name(prefix, p.name)
        if rn is None:
            other.append(p.name)
        else:
            mine.append((p.name, rn, p))
    return mine, other
