"""YAML with line numbers: every mapping and sequence remembers where its items are.

Why: a scenario error must name the line of the offending key or entry, and PyYAML's plain
dicts and lists forget the marks of the nodes they were built from.
"""

from __future__ import annotations

from typing import Any, Dict, List

import yaml

from .errors import ScenarioError


class LineMap(dict):
    """A mapping with the line of each key (``lines``) and of itself (``line``)."""

    def __init__(self, *args: Any, line: int = 1) -> None:
        super().__init__(*args)
        self.line = line
        self.lines: Dict[Any, int] = {}


class LineSeq(list):
    """A sequence with the line of each item (``lines``) and of itself (``line``)."""

    def __init__(self, *args: Any, line: int = 1) -> None:
        super().__init__(*args)
        self.line = line
        self.lines: List[int] = []


class LineLoader(yaml.SafeLoader):
    """SafeLoader whose mappings and sequences remember the (1-based) line of each item."""

    source = '<string>'

    def construct_mapping(self, node, deep=False):
        out = LineMap(line=node.start_mark.line + 1)
        for key_node, value_node in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise ScenarioError(f'{self.source}:{key_node.start_mark.line + 1}: a key must '
                                    'be a plain name') from None
            if key in out:
                raise ScenarioError(f'{self.source}:{key_node.start_mark.line + 1}: '
                                    f'duplicate key {key!r}')
            out[key] = self.construct_object(value_node, deep=True)
            out.lines[key] = key_node.start_mark.line + 1
        return out

    def construct_sequence(self, node, deep=False):
        out = LineSeq((self.construct_object(child, deep=True) for child in node.value),
                      line=node.start_mark.line + 1)
        out.lines = [child.start_mark.line + 1 for child in node.value]
        return out


LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                           LineLoader.construct_mapping)
LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG,
                           LineLoader.construct_sequence)


def parse(text: str, source: str) -> Any:
    """The document of ``text`` with line-numbered mappings; ScenarioError naming
    ``source:line`` if it is not valid YAML."""
    try:
        return yaml.load(text, Loader=type('L', (LineLoader,), {'source': source}))
    except ScenarioError:
        raise
    except yaml.YAMLError as e:
        mark = getattr(e, 'problem_mark', None)
        line = mark.line + 1 if mark is not None else 1
        raise ScenarioError(f'{source}:{line}: not valid YAML: '
                            f'{getattr(e, "problem", e)}') from None
