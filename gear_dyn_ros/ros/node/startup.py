"""Start-up checks of the node's command line: parameter files and ``-p`` overrides.

Why: rcl and rclpy accept a parameter file they cannot use in surprising ways.  A missing,
malformed or directory file ends in an RCLError traceback, a FIFO blocks rcl for ever; an
override of the wrong ROS type (``steps_per_period: 512.0`` for an integer) and a misspelt
name are silently ignored, so the node runs with values the user did not ask for.  Here every
file is read first within the limits of :mod:`gear_dyn_ros.model.yaml_file`, the overrides
are merged as rcl merges them (:class:`~gear_dyn_ros.model.params_file.RosParams`), and the
value each parameter will get is checked against its specification *before* rclpy starts,
the same way a live change is checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Any, Dict, List, Sequence

from ...model import spec
from ...model.params_file import load_yaml, matches, RosParams
from ...model.yaml_file import READ_TIMEOUT_S, YamlFileError
from .. import qos_overrides


@dataclass
class Overrides:
    """What the command line asks for, and what is wrong with it."""

    values: Dict[str, Any] = field(default_factory=dict)     # name -> the value the node gets
    sources: Dict[str, str] = field(default_factory=dict)    # name -> where it was given
    errors: List[str] = field(default_factory=list)          # fatal: exit 2
    unknown: List[str] = field(default_factory=list)         # names no spec knows: warn
    warnings: List[str] = field(default_factory=list)        # sections ignored, values shadowed


def ros_arguments(argv: Sequence[str]) -> List[str]:
    """The arguments inside ``--ros-args ... [--]`` blocks."""
    out: List[str] = []
    inside = False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside:
            out.append(arg)
    return out


def _rule(table: RosParams, text: str, index: int, errors: List[str]) -> None:
    """One ``-p [node:]name:=value`` rule, stored under rcl's node name for it."""
    name, sep, raw = text.partition(':=')
    if not sep:
        errors.append(f'-p {text}: expected NAME:=VALUE')
        return
    node = '/**'
    if ':' in name:                              # node-prefixed: gear_dyn:omega_h
        node, _, name = name.rpartition(':')
    try:
        value = load_yaml(raw, f'-p {text}')
    except YamlFileError:
        value = raw
    table.add(node, name, value, f'-p {text}', (index, 0))


def _read(argv: Sequence[str], errors: List[str]) -> RosParams:
    """rcl's table of every --params-file and -p rule, in command-line order."""
    table = RosParams()
    args = ros_arguments(argv)
    deadline = time.monotonic() + READ_TIMEOUT_S         # for all files together
    i = 0
    while i < len(args):
        if args[i] in ('--params-file', '-p', '--param') and i + 1 < len(args):
            if args[i] == '--params-file':
                try:
                    table.add_file(args[i + 1], i, deadline)
                except YamlFileError as exc:
                    errors.append(f'parameter file {exc}')
            else:
                _rule(table, args[i + 1], i, errors)
            i += 2
            continue
        i += 1
    return table


def _warnings(table: RosParams, node_name: str) -> List[str]:
    """Sections no node of this name reads, and values given later that an earlier-placed
    section overrides (rcl's order, :class:`~gear_dyn_ros.model.params_file.RosParams`)."""
    out = []
    seen = set()
    for node, path in table.sections:
        if not matches(node, node_name) and (node, path) not in seen:
            seen.add((node, path))
            out.append(f'parameter file {path}: section {node!r} is not for this node '
                       f'(/{node_name}): ignored')
    for name, given in table.assignments(node_name).items():
        winner = given[-1]
        later = [a for a in given[:-1] if a.order > winner.order and a.value != winner.value]
        if later:
            out.append(f'{name}: {later[-1].value!r} (from {later[-1].source}) is overridden '
                       f'by {winner.value!r} (from {winner.source}): rcl applies the sections '
                       'of all parameter files in the order their node names first appear')
    return out


def collect(argv: Sequence[str], node_name: str) -> Overrides:
    """Every parameter override on the command line: the values the node will get."""
    out = Overrides()
    table = _read(argv, out.errors)
    for name, given in table.assignments(node_name).items():
        out.values[name] = given[-1].value
        out.sources[name] = given[-1].source
    out.warnings = _warnings(table, node_name)
    return out


def check(argv: Sequence[str], node_name: str, classes: Sequence[Any],
          extra_names: Sequence[str] = ()) -> Overrides:
    """Collect the overrides and check each against its specification (types as ROS types).

    ``extra_names`` are parameters rclpy itself declares (``use_sim_time``) or that other
    parts of the node own: known, but not checked here.
    """
    out = collect(argv, node_name)
    known = {name: (default, s) for name, default, s in spec.iter_specs(classes)}
    topics = qos_overrides.publisher_topics(node_name,
                                            qos_overrides.namespace(ros_arguments(argv)))
    for name, value in out.values.items():
        if name.startswith('qos_overrides'):        # the publishers' QoS (rclpy declares them)
            errors, unknown = qos_overrides.check(name, value, topics)
            out.errors += [f'{reason} (from {out.sources[name]})' for reason in errors]
            out.unknown += unknown
            out.sources.update({leaf: out.sources[name] for leaf in unknown})
            continue
        if name not in known:
            if name not in extra_names:
                out.unknown.append(name)
            continue
        default, s = known[name]
        reason = _type_error(name, value, spec.kind_of(default))
        if reason is None:
            try:
                spec.check_value(name, spec.coerce(name, value, spec.kind_of(default)),
                                 spec.kind_of(default), s)
            except ValueError as exc:
                reason = str(exc)
        if reason:
            out.errors.append(f'{reason} (from {out.sources[name]})')
    return out


def _type_error(name: str, value: Any, kind: str) -> Any:
    """The reason a value has the wrong ROS type for ``kind`` (None if it fits)."""
    if kind == 'int' and isinstance(value, float):
        return (f'{name}: {value!r} is a floating-point value but the parameter is an '
                f'integer; write {int(value)}' if value.is_integer() else
                f'{name}: {value!r} is not an integer')
    if kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
        return (f'{name}: {value!r} is an integer but the parameter is floating point; '
                f'write {float(value)!r} (ROS parameters are typed)')
    if kind == 'float_array' and isinstance(value, list) and \
            any(isinstance(v, int) and not isinstance(v, bool) for v in value):
        return f'{name}: write every entry as a floating-point number (e.g. 1.0, not 1)'
    return None
