"""Start-up checks of the node's command line: parameter files and ``-p`` overrides.

Why: rcl and rclpy accept a parameter file they cannot use in surprising ways.  A missing,
malformed or directory file ends in an RCLError traceback; an override of the wrong ROS type
(``steps_per_period: 512.0`` for an integer) and a misspelt name are silently ignored, so the
node runs with values the user did not ask for.  Here every override is checked against the
parameter specifications *before* rclpy starts, the same way a live change is checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import fnmatch
import os
from typing import Any, Dict, List, Sequence, Tuple

import yaml

from ...model import spec
from ...model.params_file import load_yaml
from .. import qos_overrides


@dataclass
class Overrides:
    """What the command line asks for, and what is wrong with it."""

    values: Dict[str, Any] = field(default_factory=dict)     # name -> value (last one wins)
    sources: Dict[str, str] = field(default_factory=dict)    # name -> where it was given
    errors: List[str] = field(default_factory=list)          # fatal: exit 2
    unknown: List[str] = field(default_factory=list)         # names no spec knows: warn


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


def _matches(key: str, node_name: str) -> bool:
    """Does a parameter-file section key (``/**``, ``gear_dyn``, ``/ns/gear_dyn``) apply?"""
    full = '/' + node_name
    key = key if key.startswith('/') else '/' + key
    return key in ('/**', '/*', full) or fnmatch.fnmatchcase(full, key.replace('**', '*'))


def read_params_file(path: str, node_name: str) -> Tuple[Dict[str, Any], List[str]]:
    """(values for ``node_name``, errors) of one ROS parameter file."""
    if not os.path.exists(path):
        return {}, [f'parameter file {path}: no such file']
    if os.path.isdir(path):
        return {}, [f'parameter file {path}: is a directory, not a YAML file']
    try:
        with open(path, 'r', encoding='utf-8') as stream:
            doc = load_yaml(stream)
    except (OSError, UnicodeDecodeError) as exc:
        return {}, [f'parameter file {path}: cannot read: {exc}']
    except yaml.YAMLError as exc:
        return {}, [f'parameter file {path}: not valid YAML: {exc}'.replace('\n', ' ')]
    if not isinstance(doc, dict):
        return {}, [f'parameter file {path}: expected "<node>: ros__parameters: {{...}}" '
                    f'at the top, got {type(doc).__name__}']
    values: Dict[str, Any] = {}
    errors: List[str] = []
    for key, section in doc.items():
        if not _matches(str(key), node_name):
            continue
        params = section.get('ros__parameters') if isinstance(section, dict) else None
        if not isinstance(params, dict):
            errors.append(f'parameter file {path}: section {key!r} has no ros__parameters '
                          'mapping')
            continue
        values.update(params)
    return values, errors


def collect(argv: Sequence[str], node_name: str) -> Overrides:
    """Every parameter override on the command line, in the order rcl applies them."""
    out = Overrides()
    args = ros_arguments(argv)
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == '--params-file' and i + 1 < len(args):
            values, errors = read_params_file(args[i + 1], node_name)
            out.errors += errors
            for name, value in values.items():
                out.values[name] = value
                out.sources[name] = args[i + 1]
            i += 2
            continue
        if arg in ('-p', '--param') and i + 1 < len(args):
            text = args[i + 1]
            name, sep, raw = text.partition(':=')
            if not sep:
                out.errors.append(f'-p {text}: expected NAME:=VALUE')
            else:
                if ':' in name:                  # node-prefixed: gear_dyn:omega_h
                    node, _, name = name.rpartition(':')
                    if node.lstrip('/') != node_name:
                        i += 2
                        continue
                try:
                    out.values[name] = load_yaml(raw)
                except yaml.YAMLError:
                    out.values[name] = raw
                out.sources[name] = f'-p {text}'
            i += 2
            continue
        i += 1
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
