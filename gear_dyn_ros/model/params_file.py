"""Read ``config/gear_params.yaml`` (ROS 2 parameter-file format) into a :class:`GearParams`.

The same file drives the node (``--ros-args --params-file``) and the offline tools, so the
offline tools read it the way rcl does: ``<node name or /**>: ros__parameters: {...}``, the
scalars typed as rcl types them and within the limits of :mod:`.yaml_file`.
"""

from dataclasses import dataclass
import os
import re
from typing import Any, Dict, IO, Iterable, List, Optional, Tuple, Union

from ..contract import NODE_NAME
from . import spec, yaml_file
from .errors import ParameterError
from .params import GearParams, PARAM_NAMES

PACKAGE = 'gear_dyn_ros'
PARAMS_KEY = 'ros__parameters'


def load_yaml(source: Union[str, IO[str]], name: str = '<value>') -> Any:
    """Parse YAML text (or a stream) as rcl types it, within the reader's limits."""
    text = source if isinstance(source, str) else source.read()
    return yaml_file.parse(text, name)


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


@dataclass(frozen=True)
class Assignment:
    """One value given for a parameter, and where: ``order`` is its place on the command line
    (file or rule index, then line), ``source`` says it to a user (``p.yaml:5``)."""

    value: Any
    source: str
    order: Tuple[int, int]


class RosParams:
    """The table rcl builds from every ``--params-file`` and ``-p`` rule, in command-line order.

    Why a copy of rcl's rules: rcl_yaml_param_parser merges all files and rules into one list
    of node-name entries, each added where its name first appears (a later file's
    ``gear_dyn:`` overwrites values inside the first ``gear_dyn`` entry, in place), and rclpy
    then applies every entry that matches the node in that list's order.  So a value's winner
    is not simply the last one given: the shipped file opens with ``gear_dyn:``, so any later
    ``/**`` value (a plain ``-p`` rule is one) wins over any ``gear_dyn:`` value.  The start-up
    check must validate the value the node will get, so it merges the same way.
    """

    def __init__(self) -> None:
        self.entries: Dict[str, Dict[str, Assignment]] = {}     # first-appearance order
        self.sections: List[Tuple[str, str]] = []               # (node name, file) per file

    def add(self, node: str, name: str, value: Any, source: str, order: Tuple[int, int]) -> None:
        """A rule ``node:name:=value`` (rcl's node name for a plain ``-p`` is ``/**``)."""
        self.entries.setdefault(node, {})[name] = Assignment(value, source, order)

    def add_file(self, path: str, index: int, deadline: Optional[float] = None) -> None:
        """Every section of one parameter file; YamlFileError naming ``file:line``."""
        doc, _ = yaml_file.load_file(path, deadline=deadline)
        if doc is None:
            raise yaml_file.YamlFileError(path, 1, 'empty: expected "<node>: ros__parameters: '
                                          '{...}"')
        if not isinstance(doc, dict):
            raise yaml_file.YamlFileError(path, 1, 'expected "<node>: ros__parameters: '
                                          f'{{...}}" at the top, got {_kind(doc)}')
        self._walk(doc, [], path, index)

    def _walk(self, level: dict, names: List[str], path: str, index: int) -> None:
        for key, value in level.items():
            line = level.lines.get(key, level.line)
            if key == PARAMS_KEY:
                if not names:
                    raise yaml_file.YamlFileError(path, line, f'no node name before {PARAMS_KEY}')
                if not isinstance(value, dict):
                    raise yaml_file.YamlFileError(path, line, f'section {"/".join(names)!r} has '
                                                  f'no {PARAMS_KEY} mapping')
                node = '/'.join(names)
                self.entries.setdefault(node, {})
                self.sections.append((node, path))
                self._params(value, '', node, path, index)
            elif isinstance(value, dict):
                self._walk(value, names + [str(key)], path, index)
            else:
                raise yaml_file.YamlFileError(path, line, f'section {key!r} has no {PARAMS_KEY} '
                                              f'mapping (a {_kind(value)} before {PARAMS_KEY})')

    def _params(self, level: dict, prefix: str, node: str, path: str, index: int) -> None:
        for key, value in level.items():
            line = level.lines.get(key, level.line)
            name = prefix + str(key)
            if isinstance(value, dict):                  # a namespace: rcl's dotted names
                self._params(value, name + '.', node, path, index)
                continue
            if isinstance(value, list):
                kinds = {_kind(v) for v in value}
                if kinds & {'mapping', 'sequence'}:
                    raise yaml_file.YamlFileError(path, line, f'{name}: a list of scalars only')
                if len(kinds) > 1:
                    raise yaml_file.YamlFileError(
                        path, line, f'{name}: every entry of a list must have the same type '
                        f'(got {", ".join(sorted(kinds))}; write 1.0, not 1, in a list of '
                        'floats)')
            self.add(node, name, value, f'{path}:{line}', (index, line))

    def matching(self, node_name: str) -> List[str]:
        """The entries rclpy applies to ``/node_name``, in the order it applies them."""
        return [n for n in self.entries if matches(n, node_name)]

    def assignments(self, node_name: str) -> Dict[str, List[Assignment]]:
        """{parameter: every matching assignment, the winner last}."""
        out: Dict[str, List[Assignment]] = {}
        for node in self.matching(node_name):
            for name, a in self.entries[node].items():
                out.setdefault(name, []).append(a)
        return out

    def values(self, node_name: str) -> Dict[str, Any]:
        """What the node named ``node_name`` gets."""
        return {n: a[-1].value for n, a in self.assignments(node_name).items()}


def matches(entry: str, node_name: str) -> bool:
    """rclpy's rule (``_populate_node_parameters_from_rcl_params``): the entry's name with a
    leading ``/``, ``/*`` read as one name level and ``/**`` as any, matched in full."""
    name = entry if entry.startswith('/') else '/' + entry
    pattern = name.replace('/*', r'(/\w+)')
    try:
        return re.fullmatch(pattern, '/' + node_name.lstrip('/')) is not None
    except re.error:
        return False


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return 'mapping'
    if isinstance(value, list):
        return 'sequence'
    return {bool: 'bool', int: 'integer', float: 'double', str: 'string'}.get(
        type(value), type(value).__name__)


def read_ros_parameters(path: str, node_name: str = NODE_NAME) -> Dict[str, Any]:
    """All ``ros__parameters`` ``node_name`` gets from one file, merged as rcl merges them;
    ValueError (one line naming the file) if it cannot be read or has no such section."""
    table = RosParams()
    table.add_file(path, 0)
    if not table.matching(node_name):
        raise ParameterError(f'{path}: no "{node_name}: ros__parameters:" section')
    return table.values(node_name)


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
