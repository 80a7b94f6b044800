"""Read ``config/gear_params.yaml`` (ROS 2 parameter-file format) into a :class:`GearParams`.

The same file drives the node (``--ros-args --params-file``) and the offline tools, so the
offline tools read it the way rcl does: ``<node name or /**>: ros__parameters: {...}``.
"""

import os
from typing import Any, Dict, Iterable, Optional

import yaml

from .model.params import GearParams, PARAM_NAMES

NODE_NAME = 'gear_dyn'
PACKAGE = 'gear_dyn_ros'


def default_params_file() -> str:
    """The installed ``share/gear_dyn_ros/config/gear_params.yaml``, else the source copy."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory(PACKAGE), 'config', 'gear_params.yaml')
        if os.path.exists(path):
            return path
    except Exception:  # noqa: BLE001 - not installed through colcon: fall back to the source
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(os.path.dirname(here), 'config', 'gear_params.yaml')


def read_ros_parameters(path: str, node_name: str = NODE_NAME) -> Dict[str, Any]:
    """All ``ros__parameters`` for ``node_name`` (wildcard ``/**`` entries first)."""
    with open(path, 'r', encoding='utf-8') as stream:
        doc = yaml.safe_load(stream) or {}
    merged: Dict[str, Any] = {}
    for key in ('/**', node_name, '/' + node_name):
        section = doc.get(key)
        if isinstance(section, dict):
            merged.update(section.get('ros__parameters', {}) or {})
    if not merged:
        raise ValueError(f'{path}: no "{node_name}: ros__parameters:" section')
    return merged


def parse_override(text: str) -> Dict[str, Any]:
    """``name:=value`` as ``ros2 run ... -p`` takes it (value parsed as YAML)."""
    if ':=' not in text:
        raise ValueError(f'override {text!r} is not of the form name:=value')
    name, value = text.split(':=', 1)
    return {name.strip(): yaml.safe_load(value)}


def to_gear_params(values: Dict[str, Any], base: Optional[GearParams] = None) -> GearParams:
    """Pick the model's fields out of a parameter dict (a params file, a recording's metadata).

    Entries that are not model fields (node settings such as sample_rate) are ignored; numbers
    are coerced to the field's type, so a YAML or JSON ``2`` is accepted where a float lives.
    """
    base = base or GearParams()
    kwargs: Dict[str, Any] = {}
    for name in PARAM_NAMES:
        if name not in values:
            continue
        value = values[name]
        template = getattr(base, name)
        if isinstance(template, bool):
            value = bool(value)
        elif isinstance(template, float) and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            value = float(value)
        elif isinstance(template, list):
            value = [float(v) for v in value]
        elif isinstance(template, int) and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            value = int(value)
        kwargs[name] = value
    return base.with_changes(**kwargs)


def load_gear_params(path: Optional[str] = None, overrides: Iterable[str] = (),
                     node_name: str = NODE_NAME) -> GearParams:
    values = read_ros_parameters(path or default_params_file(), node_name)
    for text in overrides:
        values.update(parse_override(text))
    return to_gear_params(values)
