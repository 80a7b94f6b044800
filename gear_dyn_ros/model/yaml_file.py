"""Bounded reading of the YAML files a parameter names: scenarios and ROS parameter files.

Why one reader: a file path given with ``-p scenario:=...`` or ``--params-file`` comes from a
user, and a FIFO, ``/dev/zero``, a 50 MB file, an alias bomb or 3000 nested brackets used to
block the node, eat its memory or end it with a RecursionError.  Both kinds of file go through
:func:`load_file`, which

- opens regular files only, without blocking (``os.stat`` before opening, then ``O_NONBLOCK``
  and ``fstat`` on the open descriptor), and reads at most ``max_bytes``;
- decodes strict UTF-8 and refuses the characters YAML forbids, naming the line;
- parses with libyaml's event parser where PyYAML has it (else PyYAML's own) and composes in
  Python with a nesting-depth limit, a deadline, and no aliases (``*name``): rcl refuses them
  in parameter files ("Will not support aliasing"), so they are refused in scenarios too;
- types plain scalars as rcl types a parameter file (:class:`RosResolver`): ``1e-3`` is a
  number, ``y`` and ``on`` are booleans, ``null``, ``1_000`` and ``1:30`` are strings;
- keeps the line of every mapping key and sequence item (:class:`LineMap`, :class:`LineSeq`);
- reports every problem as one :class:`YamlFileError` line, ``file:line: reason``.

Only PyYAML, the standard library and the room's error root: the model room imports nothing
above it.
"""

from __future__ import annotations

from fractions import Fraction
import math
import os
import re
import stat
import time
from typing import Any, Dict, List, Optional, Tuple, Type

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.resolver import BaseResolver

from .errors import ParameterError

try:                                    # libyaml's event parser: about 4x faster
    from yaml.cyaml import CParser as _EventParser
except ImportError:                     # pragma: no cover - PyYAML built without libyaml
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _EventParser(Reader, Scanner, Parser):    # type: ignore[no-redef]
        """PyYAML's own reader, scanner and parser: the same events, slower."""

        def __init__(self, stream: Any) -> None:
            Reader.__init__(self, stream)
            Scanner.__init__(self)
            Parser.__init__(self)

MAX_BYTES = 128 * 1024          # a file larger than this is refused before it is read
MAX_DEPTH = 32                  # nesting of mappings and sequences (a scenario needs 5)
READ_TIMEOUT_S = 2.0            # parsing is abandoned after this long (start-up default)
_CHECK_EVERY = 256              # nodes composed between two looks at the clock
# The characters YAML 1.1 does not allow in a stream (PyYAML's Reader.NON_PRINTABLE).
_NON_PRINTABLE = re.compile('[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD'
                            '\U00010000-\U0010ffff]')
_KINDS = ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO'), (stat.S_ISSOCK, 'a socket'),
          (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'))


class YamlFileError(ParameterError):
    """A file that cannot be used: ``source:line: reason`` (``source: reason`` without a
    line, e.g. when it cannot be opened)."""

    def __init__(self, source: str, line: Optional[int], reason: str) -> None:
        super().__init__(f'{source}:{line}: {reason}' if line else f'{source}: {reason}')
        self.source, self.line, self.reason = source, line, reason


# -- the bytes ------------------------------------------------------------------------------
def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return 'not a regular file'


def read_text(path: str, max_bytes: int = MAX_BYTES) -> str:
    """The text of a regular file of at most ``max_bytes``; never blocks on a FIFO or device."""
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise YamlFileError(path, None, f'is {_kind(st.st_mode)}, not a regular file')
        if st.st_size > max_bytes:
            raise YamlFileError(path, None, f'{st.st_size} bytes: larger than the '
                                f'{max_bytes // 1024} KiB limit')
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as e:
        raise YamlFileError(path, None, f'cannot read: {(e.strerror or str(e)).lower()}') \
            from None
    try:
        st = os.fstat(fd)                  # the file opened may not be the one stat()ed
        if not stat.S_ISREG(st.st_mode):
            raise YamlFileError(path, None, f'is {_kind(st.st_mode)}, not a regular file')
        data = os.read(fd, max_bytes + 1)
    except OSError as e:
        raise YamlFileError(path, None, f'cannot read: {(e.strerror or str(e)).lower()}') \
            from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise YamlFileError(path, None, f'larger than the {max_bytes // 1024} KiB limit')
    return decode(data, path)


def decode(data: bytes, source: str) -> str:
    """Strict UTF-8; an undecodable byte is named with its line and column."""
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as e:
        line = data.count(b'\n', 0, e.start) + 1
        column = e.start - (data.rfind(b'\n', 0, e.start) + 1) + 1
        raise YamlFileError(source, line, f'not UTF-8 (byte 0x{data[e.start]:02x} at column '
                            f'{column})') from None


def check_printable(text: str, source: str) -> None:
    """YAML forbids control characters (other than tab and line ends): name the first one."""
    bad = _NON_PRINTABLE.search(text)
    if bad:
        line = text.count('\n', 0, bad.start()) + 1
        raise YamlFileError(source, line, f'character U+{ord(bad.group()):04X} is not '
                            'allowed in YAML')


# -- scalars as rcl types them ---------------------------------------------------------------
_INT64 = 2 ** 63
_DBL_MIN = 2.2250738585072014e-308


class RosResolver(BaseResolver):
    """Plain scalars typed the way rcl_yaml_param_parser types them (its ``get_value``):
    rcl's boolean words, then an integer as ``strtoll(s, 0)`` reads it whole (decimal, 0x
    hex, leading-0 octal), then a number as ``strtod`` reads it whole (``1e-3``, ``5.``,
    ``inf``, ``nan``, hex floats, YAML's ``.inf``/``.nan``), else a string.  No null: rcl
    reads ``null`` and ``~`` as text."""


RosResolver.add_implicit_resolver(
    'tag:yaml.org,2002:bool',
    re.compile(r'^(?:y|Y|yes|Yes|YES|true|True|TRUE|on|On|ON'
               r'|n|N|no|No|NO|false|False|FALSE|off|Off|OFF)$'),
    list('yYnNtTfFoO'))
RosResolver.add_implicit_resolver(
    'tag:yaml.org,2002:int',
    re.compile(r'^[-+]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)$'),
    list('-+0123456789'))
RosResolver.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?
                  |[-+]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][-+]?[0-9]+)?
                  |[-+]?(?:[iI][nN][fF](?:[iI][nN][iI][tT][yY])?|[nN][aA][nN](?:\([0-9A-Za-z_]*\))?)
                  |[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.iInN'))


def _ros_bool(loader: SafeConstructor, node: yaml.ScalarNode) -> bool:
    """rcl's words: y, yes, true, on (and their capitalised forms) are true."""
    return str(loader.construct_scalar(node)).lower() in ('y', 'yes', 'true', 'on')


def _ros_int(loader: SafeConstructor, node: yaml.ScalarNode) -> Any:
    """``strtoll`` base 0; out of int64 range rcl falls through to ``strtod``: a double."""
    text = str(loader.construct_scalar(node))
    sign, body = (-1, text[1:]) if text[0] == '-' else (1, text.lstrip('+'))
    if body[:2] in ('0x', '0X'):
        value = int(body[2:], 16)
    elif len(body) > 1 and body[0] == '0':
        value = int(body, 8)
    else:
        value = int(body)
    value *= sign
    return value if -_INT64 <= value < _INT64 else float(text)


def _ros_float(loader: SafeConstructor, node: yaml.ScalarNode) -> Any:
    """``strtod``, with YAML's ``.inf`` and ``.nan`` spellings.  Where strtod reports ERANGE
    (overflow, or an inexact result below the smallest normal double) rcl keeps the text."""
    text = str(loader.construct_scalar(node))
    low = text.lower().lstrip('+')
    if low in ('.inf', '-.inf'):
        return -math.inf if low[0] == '-' else math.inf
    if low.lstrip('-').startswith(('.nan', 'nan')):
        return math.nan
    if 'inf' in low:
        return float(low)
    try:
        hexa = 'x' in low
        value = float.fromhex(text) if hexa else float(text)
    except OverflowError:
        return text
    if math.isinf(value) or (abs(value) < _DBL_MIN and _inexact(value, low, hexa)):
        return text
    return value


def _inexact(value: float, low: str, hexa: bool) -> bool:
    """Is ``value`` not exactly what ``low`` spells (a decimal subnormal always is not)?"""
    mantissa = low.split('p' if hexa else 'e')[0]
    if value == 0.0:
        return any(c not in '+-0x.' for c in mantissa)
    if not hexa:
        return True
    whole, _, frac = mantissa.lstrip('-').replace('0x', '', 1).partition('.')
    exp = int(low.split('p')[1]) if 'p' in low else 0
    exact = Fraction(int(whole + frac or '0', 16), 16 ** len(frac)) * Fraction(2) ** exp
    return Fraction(abs(value)) != exact


# -- composing with limits -------------------------------------------------------------------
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


class BoundedLoader(Composer, _EventParser, SafeConstructor, RosResolver):
    """libyaml's events, composed in Python under a depth limit and a deadline, no aliases;
    rcl's scalar types; line-numbered mappings and sequences."""

    refuse_duplicates = False           # rcl keeps the last of two equal keys

    def __init__(self, stream: str, source: str, deadline: Optional[float] = None,
                 max_depth: int = MAX_DEPTH) -> None:
        _EventParser.__init__(self, stream)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        RosResolver.__init__(self)
        self.source, self.deadline, self.max_depth = source, deadline, max_depth
        self._depth = 0
        self._composed = 0

    def fail(self, mark: Any, reason: str) -> YamlFileError:
        return YamlFileError(self.source, mark.line + 1 if mark is not None else 1, reason)

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            raise self.fail(event.start_mark, f'alias *{event.anchor}: YAML aliases are not '
                            'supported (as in ROS parameter files)')
        self._composed += 1
        if self.deadline is not None and self._composed % _CHECK_EVERY == 0 \
                and time.monotonic() > self.deadline:
            raise self.fail(event.start_mark, 'reading stopped here: it took too long (the '
                            'file is too large or too complex)')
        nested = isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent))
        if nested:
            self._depth += 1
            if self._depth > self.max_depth:
                raise self.fail(event.start_mark, f'nested more than {self.max_depth} levels '
                                'deep')
        try:
            return super().compose_node(parent, index)
        finally:
            if nested:
                self._depth -= 1

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        """An explicit tag whose text does not fit (``!!int x``, ``!!timestamp y``) fails
        with the node's line, not with a bare ValueError."""
        try:
            return super().construct_object(node, deep)
        except (YamlFileError, yaml.YAMLError, RecursionError):
            raise
        except Exception:  # noqa: BLE001 - any constructor's failure is the file's
            tag = str(node.tag).replace('tag:yaml.org,2002:', '!!')
            text = node.value if isinstance(node, yaml.ScalarNode) else node.id
            raise self.fail(node.start_mark, f'{tag} {text!r} cannot be read') from None

    def construct_mapping(self, node: Any, deep: bool = False) -> LineMap:
        out = LineMap(line=node.start_mark.line + 1)
        for key_node, value_node in node.value:
            # a key is its text, as rcl reads it (``y:`` and ``on:`` are names, not booleans)
            key = self.construct_scalar(key_node) if isinstance(key_node, yaml.ScalarNode) \
                else self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise self.fail(key_node.start_mark, 'a key must be a plain name') from None
            if key in out and self.refuse_duplicates:
                raise self.fail(key_node.start_mark, f'duplicate key {key!r}')
            out[key] = self.construct_object(value_node, deep=True)
            out.lines[key] = key_node.start_mark.line + 1
        return out

    def construct_sequence(self, node: Any, deep: bool = False) -> LineSeq:
        out = LineSeq((self.construct_object(child, deep=True) for child in node.value),
                      line=node.start_mark.line + 1)
        out.lines = [child.start_mark.line + 1 for child in node.value]
        return out


BoundedLoader.add_constructor('tag:yaml.org,2002:bool', _ros_bool)
BoundedLoader.add_constructor('tag:yaml.org,2002:int', _ros_int)
BoundedLoader.add_constructor('tag:yaml.org,2002:float', _ros_float)
BoundedLoader.add_constructor(BaseResolver.DEFAULT_MAPPING_TAG, BoundedLoader.construct_mapping)
BoundedLoader.add_constructor(BaseResolver.DEFAULT_SEQUENCE_TAG,
                              BoundedLoader.construct_sequence)


def _mark_line(exc: yaml.YAMLError, text: str) -> int:
    mark = getattr(exc, 'problem_mark', None) or getattr(exc, 'context_mark', None)
    if mark is not None:
        return mark.line + 1
    position = getattr(exc, 'position', None)           # a ReaderError: an offset
    return text.count('\n', 0, position) + 1 if isinstance(position, int) else 1


def parse(text: str, source: str, loader: Type[BoundedLoader] = BoundedLoader,
          deadline: Optional[float] = None, max_depth: int = MAX_DEPTH) -> Any:
    """The single document of ``text``; YamlFileError ``source:line: ...`` if it is not
    valid YAML, nests too deep, uses an alias or passes ``deadline`` (``time.monotonic``)."""
    check_printable(text, source)
    ld = loader(text, source, deadline, max_depth)
    try:
        return ld.get_single_data()
    except YamlFileError:
        raise
    except yaml.YAMLError as e:
        problem = getattr(e, 'problem', None) or str(e).split('\n')[0]
        raise YamlFileError(source, _mark_line(e, text), f'not valid YAML: {problem}') \
            from None
    except RecursionError:                  # pragma: no cover - the depth limit comes first
        raise YamlFileError(source, 1, 'nested too deep') from None
    finally:
        ld.dispose()


def load_file(path: str, loader: Type[BoundedLoader] = BoundedLoader,
              max_bytes: int = MAX_BYTES, timeout: float = READ_TIMEOUT_S,
              deadline: Optional[float] = None) -> Tuple[Any, str]:
    """(document, text) of a YAML file read within every limit (``deadline`` overrides
    ``timeout``)."""
    if deadline is None:
        deadline = time.monotonic() + timeout
    text = read_text(path, max_bytes)
    return parse(text, path, loader, deadline), text
