"""A scenario's YAML: the bounded reader of :mod:`gear_dyn_ros.model.yaml_file`, its errors as
:class:`ScenarioError`, duplicate keys refused.

Why: a scenario error must name the line of the offending key or entry (so every mapping and
sequence keeps its lines), and a scenario file comes from a parameter, so it is read with the
same limits on file type, size, nesting, aliases and time as a ROS parameter file, and its
numbers are typed the same way (``over: 1e-3`` is a number).
"""

from __future__ import annotations

from typing import Any, Optional

from ..model import yaml_file
from ..model.yaml_file import BoundedLoader, LineMap, LineSeq, YamlFileError
from .errors import ScenarioError

__all__ = ['LineLoader', 'LineMap', 'LineSeq', 'parse', 'read']


class LineLoader(BoundedLoader):
    """The bounded loader, refusing a key given twice (a scenario has no 'last one wins')."""

    refuse_duplicates = True


def parse(text: str, source: str, deadline: Optional[float] = None) -> Any:
    """The document of ``text`` with line-numbered mappings; ScenarioError naming
    ``source:line`` if it is not valid YAML or breaks a limit."""
    try:
        return yaml_file.parse(text, source, LineLoader, deadline)
    except YamlFileError as e:
        raise ScenarioError(str(e)) from None


def read(path: str) -> str:
    """The text of a scenario file: a regular file within the size limit, UTF-8."""
    try:
        return yaml_file.read_text(path)
    except YamlFileError as e:
        if e.line:
            raise ScenarioError(str(e)) from None
        reason = e.reason[len('cannot read: '):] if e.reason.startswith('cannot read: ') \
            else e.reason
        raise ScenarioError(f'{path}: cannot read the scenario: {reason}') from None
