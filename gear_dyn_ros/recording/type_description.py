"""ROS 2 type descriptions and their ``RIHS01_`` type hashes (REP 2011), from ``.msg`` text.

Why compute them: rosbag2 writes each channel's ``topic_type_hash``, which it gets from the
type support; a type installed from a wheel brings that hash in its ``share/<pkg>/msg/
<Type>.json``, but tf2_msgs has no wheel here, so ``/tf_static`` would go without one.  The hash
is defined on the type's description, not its code: rosidl_generator_type_description builds
a TypeDescription (the type's fields, then every type it references, transitively, sorted by
name; each field as name + type id, capacity, string capacity and nested type name, default
values left out), dumps it as JSON with ``', '``/``': '`` separators in that key order, and
hashes the UTF-8 bytes with SHA-256.  This module does the same from the ``.msg`` texts
(:func:`.schemas.msg_file_text`, which knows tf2_msgs/TFMessage's one line); a test checks it
against every ``.json`` installed in the environment.

The mapping from ``.msg`` to type ids is rosidl_adapter's ``.msg`` -> IDL one: ``bool`` is
boolean, ``byte`` octet, ``char`` uint8, ``float32``/``float64`` float/double; a message with
no fields gets rosidl's one ``uint8 structure_needs_at_least_one_member``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
from typing import Any, Dict, List

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

from . import schemas
from .errors import SchemaError

RIHS01_PREFIX = 'RIHS01_'

# .msg primitive -> type_description_interfaces/msg/FieldType id of the scalar
_TYPE_IDS = {
    'int8': 2, 'uint8': 3, 'int16': 4, 'uint16': 5, 'int32': 6, 'uint32': 7, 'int64': 8,
    'uint64': 9, 'float32': 10, 'float64': 11, 'char': 3, 'bool': 15, 'byte': 16,
    'string': 17, 'wstring': 18,
}
_NESTED = 1
_BOUNDED = {'string': 21, 'wstring': 22}            # string<=N, wstring<=N
_ARRAY, _BOUNDED_SEQUENCE, _SEQUENCE = 48, 96, 144  # added to the scalar's id
_EMPTY_MEMBER = 'structure_needs_at_least_one_member'


def _field(m: 're.Match[str]', package: str) -> Dict[str, Any]:
    """One matched field line -> its hashable field description."""
    kind, bound, array, upto, size, name = m.group(1, 2, 3, 4, 5, 6)
    nested = ''
    if kind in _TYPE_IDS:
        type_id = _BOUNDED[kind] if bound and kind in _BOUNDED else _TYPE_IDS[kind]
    else:
        type_id = _NESTED
        nested = schemas.normalize_type_name(kind if '/' in kind else f'{package}/{kind}')
    capacity = 0
    if array:
        if not size:
            type_id += _SEQUENCE
        else:
            type_id += _BOUNDED_SEQUENCE if upto else _ARRAY
            capacity = int(size)
    return {'name': name, 'type': {'type_id': type_id, 'capacity': capacity,
                                   'string_capacity': int(bound) if bound else 0,
                                   'nested_type_name': nested}}


def individual_description(type_name: str, text: str) -> Dict[str, Any]:
    """One type's own description (fields only, constants and comments dropped)."""
    package = schemas.split_type_name(type_name)[0]
    fields = []
    for m in schemas.field_lines(text, f'{type_name}: '):
        if not m.group(7):
            fields.append(_field(m, package))
    if not fields:
        fields.append({'name': _EMPTY_MEMBER, 'type': {
            'type_id': _TYPE_IDS['uint8'], 'capacity': 0, 'string_capacity': 0,
            'nested_type_name': ''}})
    return {'type_name': schemas.normalize_type_name(type_name), 'fields': fields}


def type_description(type_name: str) -> Dict[str, Any]:
    """The full (hashable) TypeDescription of ``type_name``: its own description and every
    type it references, transitively, sorted by name (the .msg texts from the ament index)."""
    root = schemas.normalize_type_name(type_name)
    found: Dict[str, Dict[str, Any]] = {}
    pending: List[str] = [root]
    while pending:
        name = pending.pop()
        if name in found:
            continue
        if len(found) > 1000:
            raise SchemaError(f'{root}: more than 1000 referenced types')
        found[name] = individual_description(name, schemas.msg_file_text(name))
        pending += [f['type']['nested_type_name'] for f in found[name]['fields']
                    if f['type']['nested_type_name']]
    return {'type_description': found[root],
            'referenced_type_descriptions': [found[n] for n in sorted(found) if n != root]}


def rihs01(description: Dict[str, Any]) -> str:
    """``RIHS01_<sha256>`` of a full TypeDescription (default values must be absent)."""
    text = json.dumps(description, skipkeys=False, ensure_ascii=True, check_circular=True,
                      allow_nan=False, indent=None, separators=(', ', ': '), sort_keys=False)
    return RIHS01_PREFIX + hashlib.sha256(text.encode('utf-8')).hexdigest()


def installed_type_hash(type_name: str) -> str:
    """The hash in the installed ``share/<pkg>/<ns>/<Type>.json`` ('' if there is none)."""
    pkg, ns, name = schemas.split_type_name(type_name)
    try:
        path = os.path.join(get_package_share_directory(pkg), ns, name + '.json')
        with open(path, 'r', encoding='utf-8') as f:
            desc = json.load(f)
    except (PackageNotFoundError, OSError, ValueError):
        return ''
    full = f'{pkg}/{ns}/{name}'
    for entry in desc.get('type_hashes', ()):
        if entry.get('type_name') == full:
            return str(entry.get('hash_string', ''))
    return ''


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """``RIHS01_...`` of a type: the installed one, else computed from the ``.msg`` texts
    ('' when neither the type nor a dependency can be found)."""
    installed = installed_type_hash(type_name)
    if installed:
        return installed
    try:
        return rihs01(type_description(type_name))
    except SchemaError:
        return ''
