"""The house's shape, read from the installed package's own imports and lengths.

Every module of the installed ``gear_dyn_ros`` is parsed (ast, nothing is imported) and every
import statement in it is resolved to the package module it loads: absolute and relative,
``import a.b`` and ``from a import b``, at module level and inside functions.  On that graph:

* no import circle between modules;
* rooms import only rooms below them, in the order contract < model < {sensors, recording,
  scenario, dynamics} < {analysis, ros} < cli < testing.  Rooms of one level do not import
  each other: the order among them is not part of the design, and an import would make one;
* ``contract/`` imports nothing of the package, ``model/`` only ``contract/`` and the top
  level (``numba_cache``), ``recording/`` only ``contract/`` and neither numba nor rclpy;
* only ``ros/`` (and the rooms above it) speaks ROS: below it nothing imports rclpy or a
  message package;
* no module is over 400 lines unless docs/design.md's section "Modules over 400 lines" names
  it with its reason.

A package's ``__init__`` that its own submodules are loaded through (``from . import x``) is not
an edge: Python loads a parent package before its child, and that is no circle of ours.
"""

import ast
import importlib.metadata
import importlib.util
import math
from pathlib import Path
import re
import subprocess
import sys
from typing import Dict, FrozenSet, List, Optional, Set, Tuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = 'gear_dyn_ros'
MAX_LINES = 400
TOP = 'top level'           # gear_dyn_ros/__init__.py and numba_cache.py: the numba cache set-up

RANKS = {'contract': 0, TOP: 0, 'model': 1,
         'sensors': 2, 'recording': 2, 'scenario': 2, 'dynamics': 2,
         'analysis': 3, 'ros': 3, 'cli': 4, 'testing': 5}
# Rooms with a stricter rule than "only rooms below": what each may import of the package.
ONLY = {'contract': frozenset(), 'model': frozenset({'contract', TOP}),
        'recording': frozenset({'contract'})}
# Third-party imports a room must not make (top-level module names; ROS: see _is_ros).
FORBIDDEN_LIBS = {'recording': frozenset({'numba'})}
BELOW_ROS = ('contract', TOP, 'model', 'sensors', 'recording', 'scenario', 'dynamics',
             'analysis')

# Arrows that run the wrong way today, in rooms other engineers are changing at the time this
# test was written, as (importing module, imported module).  Empty: the walk found none.  The
# lead clears an entry once its arrow is gone; an entry whose arrow no longer exists fails.
KNOWN_ARROWS: FrozenSet[Tuple[str, str]] = frozenset()

# Modules over 400 lines in rooms being cut by other engineers at the time this test was written
# (ros/node, recording, scenario, ros/encoders, ros/foxglove).  Not a design decision, so not in
# docs/design.md: the lead clears each entry after merging the cut; an entry that is no longer
# over 400 lines fails, so the list cannot go stale.
KNOWN_LONG: frozenset = frozenset()


class Module:
    """One module of the walked package: its dotted name, file, and the imports it makes."""

    def __init__(self, name: str, path: Path, rel: str, is_package: bool) -> None:
        self.name, self.path, self.is_package = name, path, is_package
        self.rel = rel                          # 'gear_dyn_ros/model/kernel.py'
        self.text = path.read_text(encoding='utf-8')
        self.tree = ast.parse(self.text, filename=str(path))

    @property
    def lines(self) -> int:
        return len(self.text.splitlines())


def walk_package(pkg_dir: Path, pkg: str = PKG,
                 only: Optional[Set[str]] = None) -> Dict[str, Module]:
    """Every module under ``pkg_dir`` (the directory of package ``pkg``) by dotted name; with
    ``only``, just those whose path relative to ``pkg_dir`` it holds."""
    mods = {}
    for path in sorted(pkg_dir.rglob('*.py')):
        if only is not None and path.relative_to(pkg_dir).as_posix() not in only:
            continue
        parts = list(path.relative_to(pkg_dir).with_suffix('').parts)
        is_package = parts[-1] == '__init__'
        if is_package:
            parts = parts[:-1]
        name = '.'.join([pkg] + parts)
        mods[name] = Module(name, path, f'{pkg}/{path.relative_to(pkg_dir).as_posix()}',
                            is_package)
    return mods


def _absolute(mod: Module, node: ast.ImportFrom) -> str:
    """The absolute module name a ``from ... import`` statement reads from."""
    if not node.level:
        return node.module or ''
    base = mod.name.split('.') if mod.is_package else mod.name.split('.')[:-1]
    base = base[:len(base) - (node.level - 1)]
    return '.'.join(base + ([node.module] if node.module else []))


def _deepest(name: str, mods: Dict[str, Module]) -> Optional[str]:
    """The deepest module of the package that ``import name`` loads (None: not ours)."""
    while name and name not in mods:
        name = name.rpartition('.')[0]
    return name or None


def imported_modules(mod: Module, mods: Dict[str, Module]) -> Dict[str, int]:
    """The package modules ``mod`` imports anywhere in its code -> first line doing so."""
    out: Dict[str, int] = {}

    def add(target: Optional[str], line: int) -> None:
        if target and target != mod.name:
            out.setdefault(target, line)
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(_deepest(alias.name, mods), node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(mod, node)
            for alias in node.names:
                if f'{base}.{alias.name}' in mods:      # a submodule: the edge goes to it
                    add(f'{base}.{alias.name}', node.lineno)
                else:                                   # a name defined in base itself
                    add(_deepest(base, mods), node.lineno)
    return out


def third_party(mod: Module, pkg: str = PKG) -> Dict[str, int]:
    """Top-level names of the modules outside the package that ``mod`` imports."""
    out: Dict[str, int] = {}
    for node in ast.walk(mod.tree):
        names: List[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names = [node.module]
        for name in names:
            top = name.split('.')[0]
            if top != pkg:
                out.setdefault(top, node.lineno)
    return out


def import_graph(mods: Dict[str, Module]) -> Dict[str, Dict[str, int]]:
    return {name: imported_modules(mod, mods) for name, mod in mods.items()}


def circles(graph: Dict[str, Dict[str, int]]) -> List[List[str]]:
    """The import circles: strongly connected components of more than one module (Tarjan,
    iterative so that a deep package cannot exhaust the recursion limit)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack: Set[str] = set()
    found: List[List[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph.get(w, {})))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def room_of(name: str, pkg: str = PKG) -> str:
    parts = name.split('.')
    if len(parts) == 1 or (len(parts) == 2 and parts[1] == 'numba_cache'):
        return TOP
    return parts[1]


def wrong_arrows(graph: Dict[str, Dict[str, int]]) -> List[Tuple[str, str, int, str]]:
    """(importer, imported, line, why) of every import a room may not make."""
    bad = []
    for src, targets in sorted(graph.items()):
        a = room_of(src)
        for dst, line in sorted(targets.items()):
            b = room_of(dst)
            if a == b:
                continue
            if a in ONLY:
                if b not in ONLY[a]:
                    bad.append((src, dst, line, f'{a}/ may import only {sorted(ONLY[a])}'))
            elif RANKS.get(b, math.inf) >= RANKS.get(a, -math.inf):
                bad.append((src, dst, line, f'{b} is not below {a}'))
    return bad


def _is_ros(lib: str) -> bool:
    return lib in ('rclpy', 'rosidl_runtime_py', 'launch', 'launch_ros') or \
        lib.endswith(('_msgs', '_srvs', '_interfaces'))


def modules_over_limit_in_design(design: Path) -> Dict[str, str]:
    """docs/design.md's "Modules over 400 lines": module path -> the reason given for it.

    The section runs to the next heading of its level or above; each entry is a list item
    that starts with the module's path in backticks, followed by the reason."""
    text = design.read_text(encoding='utf-8') if design.exists() else ''
    body, level = [], 0
    for line in text.splitlines():
        head = re.match(r'(#+) ', line)
        if head and level and len(head.group(1)) <= level:
            break
        if level:
            body.append(line)
        elif head and line[len(head.group(0)):].strip() == 'Modules over 400 lines':
            level = len(head.group(1))
    out = {}
    for item in re.split(r'^- ', '\n'.join(body), flags=re.M)[1:]:
        head = re.match(r'`([^`]+\.py)`[:,.]?\s*(.*)', item, flags=re.S)
        if head:
            out[head.group(1)] = ' '.join(head.group(2).split())
    return out


# -- the installed package -------------------------------------------------------------------

@pytest.fixture(scope='module')
def installed() -> Dict[str, Module]:
    """The modules the installed distribution holds.

    Only the files its metadata lists: a copying colcon install keeps the files of a module
    that has since moved or gone, and those are no part of the package."""
    spec = importlib.util.find_spec(PKG)
    assert spec is not None and spec.submodule_search_locations, 'gear_dyn_ros not installed'
    pkg_dir = Path(list(spec.submodule_search_locations)[0])
    listed = importlib.metadata.files(PKG)
    only = None if listed is None else {
        f.as_posix()[len(PKG) + 1:] for f in listed
        if f.as_posix().startswith(PKG + '/') and f.suffix == '.py'}
    mods = walk_package(pkg_dir, only=only)
    assert only is None or len(mods) == len(only), sorted(
        only - {m.rel[len(PKG) + 1:] for m in mods.values()})
    return mods


@pytest.fixture(scope='module')
def graph(installed) -> Dict[str, Dict[str, int]]:
    return import_graph(installed)


def test_every_module_lies_in_a_known_room(installed):
    unknown = sorted({room_of(n) for n in installed} - set(RANKS))
    assert not unknown, f'rooms without a place in the order: {unknown} (give them a rank)'


def test_the_walk_sees_imports_of_every_form(graph):
    # Witnesses in today's code: names from a sibling, names from a sibling inside a function,
    # a module of a package two levels up inside a function, a submodule named in a
    # ``from package import``, and the top level's own.
    analyze = graph['gear_dyn_ros.analysis.run.analyze']
    assert 'gear_dyn_ros.analysis.run.segments' in analyze
    assert 'gear_dyn_ros.analysis.run.compact' in analyze
    assert 'gear_dyn_ros.recording.reader' in analyze
    assert 'gear_dyn_ros.analysis.plots.figures' in graph['gear_dyn_ros.analysis.reproduce.runs']
    assert 'gear_dyn_ros.numba_cache' in graph['gear_dyn_ros']


def unresolved_imports(mods: Dict[str, Module], pkg: str = PKG) -> List[str]:
    """Imports of the package that name none of its modules (Python refuses them at import;
    the walk would take them for imports of the package's top)."""
    bad = []
    for mod in mods.values():
        for node in ast.walk(mod.tree):
            names: List[str] = []
            if isinstance(node, ast.ImportFrom):
                base = _absolute(mod, node)
                if node.level or base == pkg or base.startswith(pkg + '.'):
                    names = [base]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names
                         if a.name == pkg or a.name.startswith(pkg + '.')]
            bad += [f'{mod.name} line {node.lineno}: {name or "."} is no module of the package'
                    for name in names if name not in mods]
    return bad


def test_every_import_of_the_package_names_one_of_its_modules(installed):
    bad = unresolved_imports(installed)
    assert not bad, '\n'.join(bad)


def test_no_import_circle(graph):
    found = circles(graph)
    assert not found, 'import circles: ' + '; '.join(' <-> '.join(c) for c in found)


def test_no_room_imports_one_above_or_beside_it(graph):
    bad = wrong_arrows(graph)
    new = [b for b in bad if (b[0], b[1]) not in KNOWN_ARROWS]
    assert not new, '\n'.join(f'{s} -> {d} (line {n}): {why}' for s, d, n, why in new)
    gone = KNOWN_ARROWS - {(b[0], b[1]) for b in bad}
    assert not gone, f'these arrows are gone: drop them from KNOWN_ARROWS: {sorted(gone)}'


@pytest.mark.parametrize('room', sorted(ONLY))
def test_the_bottom_rooms_import_only_what_they_may(graph, room):
    for src, targets in graph.items():
        if room_of(src) == room:
            outside = {room_of(t) for t in targets} - {room} - ONLY[room]
            assert not outside, f'{src} imports {sorted(outside)}'


def test_rooms_import_no_forbidden_library(installed):
    bad = []
    for name, mod in installed.items():
        libs = third_party(mod)
        bad += [f'{name} imports {lib} (line {libs[lib]})'
                for lib in sorted(FORBIDDEN_LIBS.get(room_of(name), ())) if lib in libs]
    assert not bad, '\n'.join(bad)


def test_importing_all_of_recording_loads_neither_numba_nor_the_model(installed):
    # What the walk cannot see: a package's __init__ run on the way (gear_dyn_ros's own sets up
    # the numba cache without importing numba).
    names = sorted(n for n in installed if room_of(n) == 'recording')
    code = ('import importlib, sys\n'
            f'for name in {names!r}:\n'
            '    importlib.import_module(name)\n'
            'print(sorted(m for m in sys.modules if m.split(".")[0] == "numba"\n'
            '             or m.startswith("gear_dyn_ros.model") or m.split(".")[0] == "rclpy"))\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == '[]', proc.stdout


def test_only_ros_and_above_speak_ros(installed):
    bad = []
    for name, mod in installed.items():
        if room_of(name) in BELOW_ROS:
            bad += [f'{name} imports {lib} (line {n})'
                    for lib, n in third_party(mod).items() if _is_ros(lib)]
    assert not bad, '\n'.join(bad)


def test_no_module_over_400_lines_unless_design_says_why(installed):
    listed = modules_over_limit_in_design(ROOT / 'docs' / 'design.md')
    long = {m.rel: m.lines for m in installed.values() if m.lines > MAX_LINES}
    unexplained = sorted(set(long) - set(listed) - KNOWN_LONG)
    assert not unexplained, (
        f'over {MAX_LINES} lines, not in docs/design.md "Modules over 400 lines": '
        + ', '.join(f'{p} ({long[p]})' for p in unexplained))
    for path, reason in listed.items():
        assert path in long, f'docs/design.md lists {path}, which is not over {MAX_LINES} lines'
        assert len(reason.split()) >= 8, f'docs/design.md gives no reason for {path}'
    stale = sorted(KNOWN_LONG - set(long))
    assert not stale, f'no longer over {MAX_LINES} lines: drop them from KNOWN_LONG: {stale}'
    both = sorted(KNOWN_LONG & set(listed))
    assert not both, f'in docs/design.md and KNOWN_LONG: {both}'


# -- the walk itself, on a package made to fail ----------------------------------------------

def _make_package(root: Path, files: Dict[str, str]) -> Dict[str, Module]:
    for rel, text in files.items():
        path = root / 'gear_dyn_ros' / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding='utf-8')
    return walk_package(root / 'gear_dyn_ros')


def test_the_checks_find_a_circle_through_a_function_import_and_an_upward_arrow(tmp_path):
    mods = _make_package(tmp_path, {
        '__init__.py': 'from . import numba_cache as _c\n',
        'numba_cache.py': '',
        'contract/__init__.py': '',
        'model/__init__.py': 'from .sim import Simulator\n',
        'model/sim.py': 'from ..contract import x\nSimulator = 1\n',
        'analysis/__init__.py': '',
        'analysis/a.py': 'def f():\n    from .b import g\n    return g\n',
        'analysis/b.py': 'import gear_dyn_ros.analysis.c as c\ng = 1\n',
        'analysis/c.py': 'from gear_dyn_ros.analysis import a\n',
        'recording/__init__.py': '',
        'recording/reader.py': 'import numba\nfrom ..model import Simulator\n',
        'sensors/__init__.py': '',
        'sensors/daq.py': 'from ..analysis.a import f\nfrom ..scenario import s\n',
        'scenario/__init__.py': '',
        'scenario/s.py': 'import rclpy\n',
        'scenario/t.py': ('from ...model import sim\nfrom ..model.gone import x\n'
                          'import gear_dyn_ros.model.sim.y\n'),
    })
    graph = import_graph(mods)
    assert circles(graph) == [['gear_dyn_ros.analysis.a', 'gear_dyn_ros.analysis.b',
                               'gear_dyn_ros.analysis.c']]
    # `from . import numba_cache` and `from .sim import ...` in a package's own __init__: fine.
    assert graph['gear_dyn_ros'] == {'gear_dyn_ros.numba_cache': 1}
    bad = {(s, d) for s, d, _, _ in wrong_arrows(graph)}
    assert bad == {('gear_dyn_ros.recording.reader', 'gear_dyn_ros.model'),
                   ('gear_dyn_ros.sensors.daq', 'gear_dyn_ros.analysis.a'),
                   ('gear_dyn_ros.sensors.daq', 'gear_dyn_ros.scenario.s')}
    assert 'numba' in third_party(mods['gear_dyn_ros.recording.reader'])
    assert _is_ros(next(iter(third_party(mods['gear_dyn_ros.scenario.s']))))
    assert [b.split(':')[0] for b in unresolved_imports(mods)] == [
        'gear_dyn_ros.scenario.t line 1', 'gear_dyn_ros.scenario.t line 2',
        'gear_dyn_ros.scenario.t line 3']


def test_the_design_section_is_read_with_its_reasons(tmp_path):
    design = tmp_path / 'design.md'
    design.write_text('# Design\n\n## Rooms\n\n- `gear_dyn_ros/x.py`: not this section\n\n'
                      '## Modules over 400 lines\n\nWhy.\n\n'
                      '- `gear_dyn_ros/model/kernel.py`: one step of one trajectory,\n'
                      '  whole, with its equations.\n'
                      '- `gear_dyn_ros/model/lanes.py`\n\n'
                      '## Data flow\n\n- `gear_dyn_ros/y.py`: nor this one\n', encoding='utf-8')
    assert modules_over_limit_in_design(design) == {
        'gear_dyn_ros/model/kernel.py': 'one step of one trajectory, whole, with its equations.',
        'gear_dyn_ros/model/lanes.py': ''}
