"""Read ``config/gear_params.yaml`` (ROS 2 parameter-file format) into a :class:`GearParams`.

The same file drives the node (``--ros-args --params-file``) and the offline tools, so the
offline tools read it the way rcl does: ``<node name or /**>: ros__parameters: {...}``.
"""

import os
import re
from typing import Any, Dict, IO, Iterable, Optional, Union

import yaml

from ..contract import NODE_NAME
from . import spec
from .errors import ParameterError
from .params import GearParams, PARAM_NAMES

PACKAGE = 'gear_dyn_ros'


class _RosYamlLoader(yaml.SafeLoader):
    """YAML as rcl reads parameter files: ``1e-5`` is a number (YAML 1.1 wants ``1.0e-5``)."""


_RosYamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float', re.compile(r'^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$'),
    list('-+0123456789.'))


def load_yaml(source: Union[str, IO[str]]) -> Any:
    """Parse YAML text or a stream with rcl's number rules."""
    return yaml.load(source, Loader=_RosYamlLoader)  # noqa: S506 - a SafeLoader subclass


def default_params_file() -> str:
    """The installed ``share/gear_dyn_ros/config/gear_params.yaml``, else the source copy."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory(PACKAGE), 'config', 'gear_params.yaml')
        if os.path.exists(path):
            return path
    except Exception:  # noqa: BLE001 - not installed through colcon: fall back to the source
        pass
    source_root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.join(source_root, 'config', 'gear_params.yaml')


def read_ros_parameters(path: str, node_name: str = NODE_NAME) -> Dict[str, Any]:
    """All ``ros__parameters`` for ``node_name`` (wildcard ``/**`` entries first)."""
    with open(path, 'r', encoding='utf-8') as stream:
        doc = load_yaml(stream) or {}
    merged: Dict[str, Any] = {}
    for key in ('/**', node_name, '/' + node_name):
        section = doc.get(key)
        if isinstance(section, dict):
            merged.update(section.get('ros__parameters', {}) or {})
    if not merged:
        raise ParameterError(f'{path}: no "{node_name}: ros__parameters:" section')
    return merged


def parse_override(text: str) -> Dict[str, Any]:
    """``name:=value`` as ``ros2 run ... -p`` takes it (value parsed as YAML)."""
    if ':=' not in text:
        raise ParameterError(f'override {text!r} is not of the form name:=value')
    name, value = text.split(':=', 1)
    return {name.strip(): load_yaml(value)}


def to_gear_params(values: Dict[str, Any], base: Optional[GearParams] = None) -> GearParams:
    """Pick the model's fields out of a parameter dict (a params file, a recording's metadata).

    Entries that are not model fields (node settings such as sample_rate) are ignored; numbers
    are coerced to the field's type, so a YAML or JSON ``2`` is accepted where a float lives.
    """
    base = base or GearParams()
    kinds = {name: spec.kind_of(v) for name, v in spec.defaults(GearParams).items()}
    kwargs = {name: spec.coerce(name, values[name], kinds[name])
              for name in PARAM_NAMES if name in values}
    return base.with_changes(**kwargs)


def load_gear_params(path: Optional[str] = None, overrides: Iterable[str] = (),
                     node_name: str = NODE_NAME) -> GearParams:
    values = read_ros_parameters(path or default_params_file(), node_name)
    for text in overrides:
        values.update(parse_override(text))
    return to_gear_params(values)
