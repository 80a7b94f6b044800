"""Schema text, type lookup and QoS YAML as rosbag2's MCAP storage writes them.

Why by hand: rosbag2 is not installable from PyPI, yet `ros2 bag info/play`, Foxglove and any
MCAP reader must accept our files.  rosbag2 (Jazzy) builds a ``ros2msg`` schema as the root
``.msg`` text followed, depth first and in sorted order of first appearance, by every dependency
as ``'=' * 80 + '\\nMSG: pkg/Type\\n' + text`` (rosbag2_cpp LocalMessageDefinitionSource); the
channel metadata carries ``offered_qos_profiles`` (a YAML list of profiles with string policy
names, rosbag2 metadata version >= 9) and ``topic_type_hash`` (``RIHS01_<sha256>``, from
:mod:`.type_description`).
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import os
import re
from typing import Any, Dict, Iterator, List, Mapping, Tuple

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
import yaml

from .errors import SchemaError

DELIMITER = '=' * 80 + '\n'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
PROFILE = 'ros2'

# Same pattern rosbag2 uses to find field types in a .msg text (start of a line, optional array).
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'))
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TWO = re.compile(rf'^({_NAME})/({_NAME})$')
_THREE = re.compile(rf'^({_NAME})/({_NAME})/({_NAME})$')

# rmw's "infinite" duration as rosbag2 serialises it.
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807


def split_type_name(type_name: str) -> Tuple[str, str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> (pkg, 'msg', 'Type')."""
    m = _THREE.match(type_name)
    if m:
        return m.group(1), m.group(2), m.group(3)
    m = _TWO.match(type_name)
    if m:
        return m.group(1), 'msg', m.group(2)
    raise SchemaError(f'invalid ROS type name {type_name!r} (expected pkg/msg/Type)')


def _share_dir(pkg: str) -> str:
    try:
        return get_package_share_directory(pkg)
    except PackageNotFoundError as exc:
        prefix = os.environ.get('AMENT_PREFIX_PATH', '')
        raise SchemaError(f'package {pkg!r} is not in the ament index '
                          f'(AMENT_PREFIX_PATH={prefix})') from exc


# Standard types with no PyPI wheel, whose .msg text is known: used only when the package is
# not in the ament index (its dependencies still come from the index).
KNOWN_MSG_TEXTS = {
    'tf2_msgs/msg/TFMessage': 'geometry_msgs/TransformStamped[] transforms\n',
}


@functools.lru_cache(maxsize=None)
def msg_file_text(type_name: str) -> str:
    """Text of the installed ``share/<pkg>/<ns>/<Type>.msg``, read as bytes -> utf-8."""
    pkg, ns, name = split_type_name(type_name)
    try:
        share = _share_dir(pkg)
    except SchemaError:
        known = KNOWN_MSG_TEXTS.get(f'{pkg}/{ns}/{name}')
        if known is None:
            raise
        return known
    path = os.path.join(share, ns, name + '.msg')
    try:
        with open(path, 'rb') as f:
            return f.read().decode('utf-8')
    except OSError as exc:
        raise SchemaError(f'no .msg definition for {type_name} at {path}') from exc


def msg_dependencies(text: str, package: str) -> List[str]:
    """Sorted, unique non-primitive field types of a .msg text ('pkg/Type' form, as rosbag2)."""
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


# A field line of a .msg text: type, optional string bound, optional array suffix ([N], [],
# [<=N]), name, and the '=' of a constant.
FIELD_LINE = re.compile(
    r'^([a-zA-Z0-9_/]+)(?:<=(\d+))?(\[(<=)?(\d*)\])?\s+([a-zA-Z0-9_]+)\s*(=)?')


def field_lines(text: str, where: str = '') -> Iterator['re.Match[str]']:
    """The :data:`FIELD_LINE` match of every field and constant line of a .msg text (comments
    and blank lines dropped); a line that is neither is a SchemaError (``where`` leads it)."""
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        m = FIELD_LINE.match(line)
        if m is None:
            raise SchemaError(f'{where}cannot parse field line {line!r}')
        yield m


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """Full ``ros2msg`` schema text of ``type_name`` in rosbag2's concatenation order."""
    seen = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f'recursion too deep resolving {type_name}')
        text = msg_file_text(name)
        pkg = split_type_name(name)[0]
        out = text
        for dep in msg_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + DELIMITER + 'MSG: ' + dep + '\n' + append(dep, depth - 1)
        return out

    return append(type_name, 50)


def split_definition(text: str) -> List[Tuple[str, str]]:
    """Inverse of :func:`message_definition`: [(type or '' for the root, text), ...]."""
    parts = text.split('\n' + DELIMITER)
    out = [('', parts[0])]
    for part in parts[1:]:
        head, _, body = part.partition('\n')
        if not head.startswith('MSG: '):
            raise SchemaError(f'malformed schema section header {head!r}')
        out.append((head[5:], body))
    return out


def normalize_type_name(name: str) -> str:
    """'pkg/Type' -> 'pkg/msg/Type' (schema names written by ROS 1 style tools)."""
    pkg, ns, t = split_type_name(name)
    return f'{pkg}/{ns}/{t}'


# --- QoS <-> rosbag2 offered_qos_profiles YAML ------------------------------------------------
#
# QoS is plain data here (:class:`Qos`); ``gear_dyn_ros.ros.typed_reading`` makes it an rclpy
# QoSProfile.  ``qos_to_yaml`` also takes any QoSProfile-like object (attributes named as in
# rclpy, enum or int values), so the node can hand its publishers' profiles straight in.

# rmw's "infinite" duration as rosbag2 serialises it.
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807
INFINITE_NS = INFINITE_SEC * 10**9 + INFINITE_NSEC

# rmw_qos_*_policy_to_str names, indexed by the rmw enum values (same in rclpy's IntEnums).
HISTORY_NAMES = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY_NAMES = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                     4: 'best_available'}
DURABILITY_NAMES = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                    4: 'best_available'}
LIVELINESS_NAMES = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                    5: 'best_available'}


@dataclass
class Qos:
    """One offered QoS profile, policy names as rosbag2 writes them; durations in ns (0 = the
    rmw default, i.e. infinite)."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = 'system_default'
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False


def _duration_ns(d: Any) -> int:
    if d is None:
        return 0
    ns = getattr(d, 'nanoseconds', None)
    if ns is None:
        ns = int(d)
    return int(ns)


def _duration_yaml(ns: int, indent: str) -> str:
    if ns >= INFINITE_NS:
        sec, nsec = INFINITE_SEC, INFINITE_NSEC
    else:
        sec, nsec = divmod(ns, 10**9)
    return f'\n{indent}  sec: {sec}\n{indent}  nsec: {nsec}'


def _policy_name(value: Any, names: Dict[int, str]) -> str:
    if isinstance(value, str):
        return value if value in names.values() else 'unknown'
    return names.get(int(getattr(value, 'value', value)), 'unknown')


def as_qos(q: Any) -> Qos:
    """A :class:`Qos`, a mapping of its fields, or an rclpy QoSProfile-like object -> Qos."""
    if isinstance(q, Qos):
        return q
    if isinstance(q, Mapping):
        return Qos(**{k: v for k, v in q.items() if k in Qos.__dataclass_fields__})
    return Qos(history=_policy_name(q.history, HISTORY_NAMES), depth=int(q.depth),
               reliability=_policy_name(q.reliability, RELIABILITY_NAMES),
               durability=_policy_name(q.durability, DURABILITY_NAMES),
               deadline_ns=_duration_ns(q.deadline), lifespan_ns=_duration_ns(q.lifespan),
               liveliness=_policy_name(q.liveliness, LIVELINESS_NAMES),
               liveliness_lease_duration_ns=_duration_ns(q.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def qos_to_yaml(profiles: List[Any]) -> str:
    """QoS profiles -> the YAML string yaml-cpp emits for rosbag2 (version 9 encoding)."""
    items = []
    for q in map(as_qos, profiles):
        items.append(
            f'- history: {q.history}\n'
            f'  depth: {int(q.depth)}\n'
            f'  reliability: {q.reliability}\n'
            f'  durability: {q.durability}\n'
            f'  deadline:{_duration_yaml(q.deadline_ns, "  ")}\n'
            f'  lifespan:{_duration_yaml(q.lifespan_ns, "  ")}\n'
            f'  liveliness: {q.liveliness}\n'
            f'  liveliness_lease_duration:'
            f'{_duration_yaml(q.liveliness_lease_duration_ns, "  ")}\n'
            f'  avoid_ros_namespace_conventions: '
            f'{"true" if q.avoid_ros_namespace_conventions else "false"}')
    return '\n'.join(items) if items else '[]'


def _policy(v: Any, names: Dict[int, str], default: str) -> str:
    """A policy given as a name or an rmw integer -> its name ('unknown' if neither)."""
    if isinstance(v, bool) or v is None:
        return default
    if isinstance(v, int):
        return names.get(v, 'unknown')
    name = str(v).strip().lower()
    return name if name in names.values() else 'unknown'


def _yaml_duration(d: Any) -> int:
    if not isinstance(d, dict):
        return 0
    try:
        sec, nsec = int(d.get('sec', 0)), int(d.get('nsec', 0))
    except (TypeError, ValueError):
        return 0
    ns = sec * 10**9 + nsec
    return 0 if ns <= 0 or sec >= INFINITE_SEC else ns


def qos_from_yaml(text: str) -> List[Qos]:
    """Parse ``offered_qos_profiles`` (string or integer policies, any rosbag2 version).

    Malformed YAML gives an empty list (replay then uses its default profile), as rosbag2
    falls back when the metadata cannot be read.  'unknown'/system_default history with depth
    0 is what DDS discovery reports; rosbag2 play uses keep_last(10) there.
    """
    if not text or not text.strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    if isinstance(data, dict):
        data = [data]
    if not isinstance(data, list):
        return []
    out = []
    for item in data:
        if not isinstance(item, dict):
            continue
        history = _policy(item.get('history', 1), HISTORY_NAMES, 'keep_last')
        try:
            depth = int(item.get('depth', 0) or 0)
        except (TypeError, ValueError):
            depth = 0
        if history != 'keep_all':
            history, depth = 'keep_last', depth if depth > 0 else 10
        reliability = _policy(item.get('reliability', 1), RELIABILITY_NAMES, 'reliable')
        durability = _policy(item.get('durability', 2), DURABILITY_NAMES, 'volatile')
        liveliness = _policy(item.get('liveliness', 0), LIVELINESS_NAMES, 'system_default')
        out.append(Qos(
            history=history, depth=depth,
            reliability=reliability if reliability in ('reliable', 'best_effort')
            else 'reliable',
            durability=durability if durability in ('volatile', 'transient_local')
            else 'volatile',
            deadline_ns=_yaml_duration(item.get('deadline')),
            lifespan_ns=_yaml_duration(item.get('lifespan')),
            liveliness=liveliness if liveliness in ('automatic', 'manual_by_topic')
            else 'system_default',
            liveliness_lease_duration_ns=_yaml_duration(item.get('liveliness_lease_duration')),
            avoid_ros_namespace_conventions=bool(
                item.get('avoid_ros_namespace_conventions', False))))
    return out


def qos_from_tuple(spec: Tuple[str, str, int]) -> Qos:
    """contract.TOPICS QoS tuple (reliability, durability, depth) -> :class:`Qos`."""
    rel, dur, depth = spec
    return Qos(depth=int(depth), reliability=rel, durability=dur)
