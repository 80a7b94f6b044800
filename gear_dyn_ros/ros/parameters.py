"""ROS parameters of the ``gear_dyn`` node: declarations, descriptors, validation.

Every :class:`GearParams` field is a ROS parameter of the same name and SI unit; the node adds
a few of its own (rates, pacing).  Validation runs on copies (``GearParams.with_changes``)
so that a rejected change never touches the running simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math
from typing import Any, Dict, List, Optional, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..model import GearParams, PARAM_NAMES, static_equilibrium, STRUCTURAL
from ..model.params import BOUNDS, DESCRIPTIONS, UNITS

# Largest full-rate block (points per message): ~50 MB of CDR, beyond that the rate/chunk
# combination is certainly a typo.
MAX_BLOCK_POINTS = 200_000


@dataclass(frozen=True)
class NodeSettings:
    """The node's own parameters (not part of the model)."""

    sample_rate: float = 51200.0        # Hz of simulation time
    live_rate: float = 400.0            # Hz of simulation time (0 = live streams off)
    clock_rate: float = 100.0           # Hz of simulation time
    chunk_duration: float = 0.01        # s of simulation time per integration chunk
    real_time_factor: float = 1.0       # sim s per wall s, 0 = as fast as possible
    paused: bool = False
    stop_time: float = 0.0              # s of simulation time, 0 = run forever
    divergence_limit: float = 1.0e3     # |state| bound in b_c units (read-only)


# name -> (description, unit, (lo, hi) or None, read_only)
NODE_PARAMS: Dict[str, Tuple[str, str, Optional[Tuple[float, float]], bool]] = {
    'sample_rate': ('output rate of the full-rate ~/samples blocks, in simulation time',
                    'Hz', (1.0, 1.0e6), False),
    'live_rate': ('rate of the live streams (mesh_state, mesh_force, *_accel): every '
                  'round(sample_rate/live_rate)-th full-rate sample, no anti-alias filter; '
                  '0 = off', 'Hz', (0.0, 1.0e6), False),
    'clock_rate': ('rate of /clock ticks, in simulation time', 'Hz', (1.0, 1.0e5), False),
    'chunk_duration': ('simulation time integrated per step of the node (one block)', 's',
                       (1.0e-4, 1.0), False),
    'real_time_factor': ('simulation seconds per wall second; 0 = as fast as possible', '1',
                         (0.0, 1.0e3), False),
    'paused': ('hold the simulation (no integration, nothing streamed but diagnostics)', '',
               None, False),
    'stop_time': ('hold the simulation once its time reaches this value; 0 = never', 's',
                  (0.0, 1.0e9), False),
    'divergence_limit': ('bound on |every state entry| in b_c units (velocities per 1/omega_n) '
                         'beyond which the run counts as diverged and is reset', 'b_c',
                         (10.0, 1.0e12), True),
}
NODE_PARAM_NAMES = tuple(NODE_PARAMS)
DOUBLE_ARRAYS = tuple(f.name for f in fields(GearParams)
                      if isinstance(getattr(GearParams(), f.name), list))


def _gear_descriptor(name: str, default: Any) -> ParameterDescriptor:
    unit = UNITS.get(name, '')
    desc = ParameterDescriptor(
        description=f'{DESCRIPTIONS[name]} [{unit}]' if unit else DESCRIPTIONS[name],
        read_only=name in STRUCTURAL)
    constraints = []
    if name in BOUNDS:
        lo, hi, lo_open = BOUNDS[name]
        if isinstance(default, int) and not isinstance(default, bool):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
        if lo_open:
            constraints.append(f'> {lo} (lower bound excluded)')
        if isinstance(default, list):
            constraints.append('range applies to each of the 6 entries')
    if name in ('bearing_stiffness', 'bearing_half_clearance'):
        constraints.append('6 values [x1, y1, z1, x2, y2, z2]')
    if name == 'bearing_damping_ratios':
        constraints.append('0 or 6 values in [0, 10]; unset/empty = bearing_damping_ratio')
    if name == 'epsilon':
        constraints.append('< 1')
    if name == 'force_sign':
        constraints.append("'consistent' or 'printed'")
    desc.additional_constraints = '; '.join(constraints)
    return desc


def _node_descriptor(name: str) -> ParameterDescriptor:
    text, unit, bounds, read_only = NODE_PARAMS[name]
    desc = ParameterDescriptor(description=f'{text} [{unit}]' if unit else text,
                               read_only=read_only)
    if bounds is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=bounds[0],
                                                        to_value=bounds[1], step=0.0)]
    if name == 'live_rate':
        desc.additional_constraints = '<= sample_rate'
    if name == 'chunk_duration':
        desc.additional_constraints = f'sample_rate * chunk_duration <= {MAX_BLOCK_POINTS}'
    return desc


def declare(node: Node) -> None:
    """Declare every model and node parameter with its descriptor (overrides apply)."""
    defaults = GearParams()
    for name in PARAM_NAMES:
        default = getattr(defaults, name)
        desc = _gear_descriptor(name, default)
        if name in DOUBLE_ARRAYS and not default:
            # An empty list has no ROS type: declare the type, then set [] unless overridden
            # (an unset parameter would make GetParameters answer nothing at all).
            param = node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY, desc)
            if param.type_ == Parameter.Type.NOT_SET:
                node.set_parameters([Parameter(name, Parameter.Type.DOUBLE_ARRAY, [])])
        else:
            node.declare_parameter(name, default, desc)
    settings = NodeSettings()
    for name in NODE_PARAM_NAMES:
        node.declare_parameter(name, getattr(settings, name), _node_descriptor(name))


def _value(node: Node, name: str) -> Any:
    try:
        value = node.get_parameter(name).value
    except ParameterUninitializedException:
        return []
    return _plain(value)


def _plain(value: Any) -> Any:
    if value is None:
        return []
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        return [float(v) for v in value]
    return value


def read_gear_params(node: Node) -> GearParams:
    """The model parameters as declared (raises ValueError naming a bad one)."""
    kw = {name: _value(node, name) for name in PARAM_NAMES}
    return GearParams().with_changes(**kw)


def read_settings(node: Node) -> NodeSettings:
    settings = NodeSettings(**{name: _value(node, name) for name in NODE_PARAM_NAMES})
    reason = check_settings(settings)
    if reason:
        raise ValueError(reason)
    return settings


def check_settings(s: NodeSettings) -> Optional[str]:
    """Combinations of node parameters that make no sense; None when fine."""
    for f in fields(s):
        v = getattr(s, f.name)
        if f.name == 'paused':
            if not isinstance(v, bool):
                return 'paused: expected a bool'
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return f'{f.name}: expected a finite number, got {v!r}'
        bounds = NODE_PARAMS[f.name][2]
        if bounds and not bounds[0] <= v <= bounds[1]:
            return f'{f.name}: {v} outside [{bounds[0]}, {bounds[1]}]'
    if s.live_rate > s.sample_rate:
        return (f'live_rate: {s.live_rate} Hz exceeds sample_rate {s.sample_rate} Hz '
                '(live samples are a subset of the full-rate samples)')
    if s.sample_rate * s.chunk_duration > MAX_BLOCK_POINTS:
        return (f'sample_rate * chunk_duration = {s.sample_rate * s.chunk_duration:.0f} '
                f'points per block exceeds {MAX_BLOCK_POINTS}')
    return None


def check_equilibrium(gear: GearParams, limit: float) -> Optional[str]:
    """The rest state must sit well inside the divergence bound, else every step 'diverges'."""
    rest = float(max(abs(static_equilibrium(gear)[:14])))
    if not rest < 0.5 * limit:
        return (f'static equilibrium at {rest:.3g} b_c is not well inside divergence_limit '
                f'{limit:g} b_c (f_m or the clearances too large)')
    return None


def split_changes(params: List[Parameter]) -> Tuple[Dict[str, Any], Dict[str, Any], List[str]]:
    """(model changes, node changes, names handled by rclpy itself such as use_sim_time)."""
    gear: Dict[str, Any] = {}
    node: Dict[str, Any] = {}
    other: List[str] = []
    for p in params:
        if p.name in PARAM_NAMES:
            gear[p.name] = p
        elif p.name in NODE_PARAMS:
            node[p.name] = p
        else:
            other.append(p.name)
    return gear, node, other


def validate(params: List[Parameter], gear: GearParams, settings: NodeSettings
             ) -> Tuple[Optional[str], Optional[GearParams], Optional[NodeSettings]]:
    """Check a batch of changes against copies of the current state.

    Returns ``(reason, new_gear, new_settings)``; reason is None when the batch is accepted.
    """
    gear_p, node_p, _ = split_changes(params)
    for p in list(gear_p.values()) + list(node_p.values()):
        if p.type_ == Parameter.Type.NOT_SET:
            return f'{p.name}: cannot be unset', None, None
        expected = _expected_type(p.name)
        if p.type_.value != expected:
            return (f'{p.name}: wrong type {p.type_.name}, expected '
                    f'{Parameter.Type(expected).name}'), None, None
    try:
        kw = {name: _plain(p.value) for name, p in gear_p.items()}
        for name, value in kw.items():
            if name in STRUCTURAL and value != getattr(gear, name):
                raise ValueError(f'{name} is structural: read-only while the node runs')
        new_gear = gear.with_changes(**kw)
    except (ValueError, TypeError) as exc:
        return str(exc), None, None
    new_settings = replace(settings, **{n: _plain(p.value) for n, p in node_p.items()})
    if 'divergence_limit' in node_p and new_settings.divergence_limit != \
            settings.divergence_limit:
        return 'divergence_limit is read-only while the node runs', None, None
    reason = check_settings(new_settings)
    if reason is None:
        reason = check_equilibrium(new_gear, new_settings.divergence_limit)
    if reason:
        return reason, None, None
    return None, new_gear, new_settings


def _expected_type(name: str) -> int:
    """The ROS type of a parameter, from the type of its default value."""
    if name in DOUBLE_ARRAYS:
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    default = getattr(GearParams() if name in PARAM_NAMES else NodeSettings(), name)
    if isinstance(default, bool):
        return ParameterType.PARAMETER_BOOL
    if isinstance(default, int):
        return ParameterType.PARAMETER_INTEGER
    if isinstance(default, str):
        return ParameterType.PARAMETER_STRING
    if isinstance(default, list):
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    return ParameterType.PARAMETER_DOUBLE


def snapshot(node: Node) -> Dict[str, Any]:
    """Every declared parameter's current value as plain Python (lists for arrays)."""
    out: Dict[str, Any] = {}
    for name in sorted(node.list_parameters([], 0).names):
        if name in DOUBLE_ARRAYS:
            out[name] = _value(node, name)
            continue
        value = node.get_parameter(name).value
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            value = list(value)
        out[name] = value
    return out
