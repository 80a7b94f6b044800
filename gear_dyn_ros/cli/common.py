"""What every executable shares: the parameter options and the one-line exit-2 convention.

Bad input gets one line on stderr, ``<exe>: <message>``, and exit code 2, never a traceback:

* argparse's own refusals (an unknown option, a value of the wrong type or out of range) and
  the checks ``main()`` makes before any work starts go through :meth:`Parser.error`, which
  raises ``SystemExit(2)`` as argparse always does;
* an error raised while working, when it is one of the package's error roots (parameters,
  scenario, recording, analysis) or an ``OSError``/``ValueError``/YAML error from bad input,
  is turned into that line and a return value of 2 by :func:`exits_2`, which wraps every
  ``main()``.  Anything else is a bug and keeps its traceback.

Ctrl-C ends any executable with exit code 130 and one line.  The other codes a tool documents
itself (``recover``: 1 when nothing could be saved; ``replay``: 1 when the recording cannot be
replayed).  docs/cli.md lists them with every executable's ``--help``.

Why the roots are looked up in ``sys.modules`` instead of imported: a root whose module was
never imported cannot have been raised, and ``recover`` must not pay for importing numba (the
model) just to name ``ParameterError``.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import sys
from typing import Any, Callable, List, NoReturn, Optional, Sequence, Tuple

MainFn = Callable[[Optional[Sequence[str]]], int]

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

# (module, class) of each room's error root; the generic bad-input errors come on top.
ROOTS: Tuple[Tuple[str, str], ...] = (
    ('gear_dyn_ros.model.errors', 'ParameterError'),
    ('gear_dyn_ros.scenario.errors', 'ScenarioError'),
    ('gear_dyn_ros.recording.errors', 'RecordingError'),
    ('gear_dyn_ros.analysis.errors', 'AnalysisError'),
    ('yaml', 'YAMLError'),
)
GENERIC: Tuple[type, ...] = (OSError, ValueError, MemoryError, RecursionError)


def error_roots() -> Tuple[type, ...]:
    """The exception classes that mean bad input (those of the modules imported so far)."""
    found: List[type] = list(GENERIC)
    for module, name in ROOTS:
        cls = getattr(sys.modules.get(module), name, None)
        if isinstance(cls, type):
            found.append(cls)
    return tuple(found)


def one_line(text: str) -> str:
    """``text`` on one line (a YAML error spans three)."""
    return ' '.join(part.strip() for part in str(text).splitlines() if part.strip())


def error_text(exc: BaseException) -> str:
    """What to tell the user about ``exc``, on one line."""
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        text = f'{exc.filename}: {exc.strerror}'
    elif isinstance(exc, RecursionError):
        text = 'input nested too deeply to read (recursion limit)'
    elif isinstance(exc, MemoryError):
        text = f'out of memory: {exc}' if str(exc) else 'out of memory'
    else:
        text = str(exc) or type(exc).__name__
    return one_line(text)


def fail(exe: str, message: str) -> int:
    """Print ``<exe>: <message>`` on stderr; returns 2 (``return fail(...)`` in a main)."""
    print(f'{exe}: {one_line(message)}', file=sys.stderr)
    return EXIT_BAD_INPUT


def exits_2(exe: str) -> Callable[[MainFn], MainFn]:
    """Decorate a ``main(argv)``: an error root becomes one line and 2, Ctrl-C one line and
    130."""
    def wrap(fn: MainFn) -> MainFn:
        @functools.wraps(fn)
        def main(argv: Optional[Sequence[str]] = None) -> int:
            try:
                return fn(argv)
            except KeyboardInterrupt:
                print(f'\n{exe}: interrupted', file=sys.stderr)
                return EXIT_INTERRUPTED
            except Exception as exc:  # noqa: B902 - filtered right below; the rest re-raised
                if not isinstance(exc, error_roots()):
                    raise
                return fail(exe, error_text(exc))
        return main
    return wrap


class Parser(argparse.ArgumentParser):
    """argparse with a one-line refusal (``<prog>: <message>``, exit 2) instead of the usage
    block: the usage is one ``--help`` away, and a script's log gets one line to grep."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f'{self.prog}: {one_line(message)}\n')


# -- the parameter options (--params-file, -p name:=value) -----------------------------------
def add_params_args(ap: argparse.ArgumentParser, example: str = 'omega_h:=1.6') -> None:
    """``--params-file`` and ``-p NAME:=VALUE``, read the way the node reads them."""
    ap.add_argument('--params-file', default=None,
                    help='ROS parameter YAML (default: the installed config/gear_params.yaml)')
    ap.add_argument('-p', '--set', action='append', default=[], metavar='NAME:=VALUE',
                    help=f'override a parameter (SI units), e.g. -p {example}')


def params_path(args: argparse.Namespace) -> str:
    """The parameter file the options name (the installed default when none)."""
    from ..model.params_file import default_params_file
    return args.params_file or default_params_file()


def load_params(args: argparse.Namespace) -> Any:
    """The :class:`~gear_dyn_ros.model.params.GearParams` of the parameter options;
    ParameterError, OSError or a YAML error on bad input (one line through exits_2)."""
    from ..model.params_file import load_gear_params
    return load_gear_params(params_path(args), overrides=args.set)


# -- argument types: numbers with their range, refused by argparse in one line ---------------
def int_in(lo: int, hi: Optional[int] = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``lo..hi``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
        if value < lo or (hi is not None and value > hi):
            span = f'>= {lo}' if hi is None else f'in {lo}..{hi}'
            raise argparse.ArgumentTypeError(f'must be an integer {span}, got {value}')
        return value
    return parse


def float_in(lo: Optional[float] = None, hi: Optional[float] = None,
             lo_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type``: a finite number, ``>= lo`` (``> lo`` if ``lo_open``), ``<= hi``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f'must be a finite number, got {text}')
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise argparse.ArgumentTypeError(f"must be {'>' if lo_open else '>='} {lo:g}, "
                                             f'got {text}')
        if hi is not None and value > hi:
            raise argparse.ArgumentTypeError(f'must be <= {hi:g}, got {text}')
        return value
    return parse


def writable_dir(path: str, option: str = '--out') -> str:
    """Create ``path`` if needed and prove it writable (a probe file) before any work starts,
    so that a long computation never ends in an unwritable folder; OSError naming ``option``."""
    import tempfile
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise OSError(f'cannot write in {option} {path}: {exc.strerror or exc}') from None
    return path
