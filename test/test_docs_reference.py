"""The docs say what the code is: a user's reference, current, with no lab notes.

* docs/reference/topics.md is generated from the contract and current;
* the executable lists (docs/README.md, ``run``'s usage) are setup.py's console scripts;
* docs/design.md's room table is the imports between the rooms, computed from the source;
* every Python file a doc names exists;
* no doc holds an issue number, a branch name or a lab note;
* every relative link in README.md and docs/ resolves, to a file and to a heading.
"""

import ast
import re
import sys
from pathlib import Path
from typing import Dict, List, Set

import pytest

from gear_dyn_ros.cli import topic_table

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / 'gear_dyn_ros'
DOCS = sorted([ROOT / 'README.md', ROOT / 'CHANGELOG.md', *(ROOT / 'docs').rglob('*.md')])
LAB_NOTES = re.compile(r'issue [0-9]|#[0-9]+|branch `|being written|for the lead|engineers')
# Explanations that are written alongside this index and linked from it before they land; a
# link to one of them from docs/README.md is accepted while the file is absent.
PENDING = {'docs/explanation/readings.md', 'docs/explanation/bearings.md',
           'docs/explanation/housing.md', 'docs/explanation/classification.md'}


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


# -- generated reference ---------------------------------------------------------------------

def test_topic_reference_is_generated_from_the_contract():
    committed = (ROOT / 'docs' / 'reference' / 'topics.md').read_text(encoding='utf-8')
    assert committed == topic_table.markdown(), \
        'regenerate: python -m gear_dyn_ros.cli.topic_table > docs/reference/topics.md'


def test_every_topic_of_the_contract_has_a_summary():
    assert set(topic_table.SUMMARIES) == set(topic_table.all_topics())
    for key in topic_table.all_topics():
        assert f'| `{key}` |' in topic_table.markdown(), key


# -- executables -----------------------------------------------------------------------------

def _console_scripts() -> Set[str]:
    """The console_scripts of setup.py, read from its source (not the installed metadata)."""
    tree = ast.parse((ROOT / 'setup.py').read_text(encoding='utf-8'))
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            entry_points = ast.literal_eval(node.value)
            return {s.split('=')[0].strip() for s in entry_points['console_scripts']}
    raise AssertionError('setup.py has no entry_points')


def test_the_index_lists_every_executable():
    text = (ROOT / 'docs' / 'README.md').read_text(encoding='utf-8')
    line = next(ln for ln in text.split('\n\n') if ln.startswith('Executables'))
    listed = re.findall(r'`([a-z_]+)`', line.split(':', 1)[1])
    assert sorted(listed) == sorted(_console_scripts()), line
    assert len(listed) == len(set(listed))


def test_the_readme_names_every_executable():
    text = ' '.join((ROOT / 'README.md').read_text(encoding='utf-8').split())
    sentence = text[text.index('The other executables run the same way:'):]
    sentence = sentence[:sentence.index(';')]
    named = set(re.findall(r'`(?:\./run )?([a-z_]+)`', sentence)) | {'sim'}
    assert named == _console_scripts(), sorted(named ^ _console_scripts())


def test_the_run_usage_lists_every_executable():
    usage = [ln for ln in (ROOT / 'run').read_text(encoding='utf-8').splitlines()[1:9]]
    text = ' '.join(ln.lstrip('#') for ln in usage)
    named = set(re.findall(r'\./run (\w+)', text)) - {'test', 'shell', 'env'}
    tail = text[text.index('any installed executable:') + len('any installed executable:'):]
    named |= set(re.findall(r'\b(\w+)\b', tail.split('./run')[0]))
    assert named == _console_scripts(), sorted(named ^ _console_scripts())


# -- the rooms and their imports -------------------------------------------------------------

def _module_parts(path: Path) -> List[str]:
    parts = ['gear_dyn_ros', *path.relative_to(PKG).with_suffix('').parts]
    return parts[:-1] if parts[-1] == '__init__' else parts


def room_imports() -> Dict[str, Set[str]]:
    """room -> the other rooms its modules import (any import, at any depth, in any function)."""
    rooms = {p.name for p in PKG.iterdir() if p.is_dir() and (p / '__init__.py').exists()}
    out: Dict[str, Set[str]] = {r: set() for r in rooms}
    for path in PKG.rglob('*.py'):
        rel = path.relative_to(PKG).parts
        if len(rel) < 2:
            continue
        room = rel[0]
        here = _module_parts(path)
        package = here if path.name == '__init__.py' else here[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level:
                base = package[:len(package) - node.level + 1]
                names = ['.'.join(base + [node.module])] if node.module else \
                    ['.'.join(base + [a.name]) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or '']
            else:
                continue
            for name in names:
                parts = name.split('.')
                if parts[0] == 'gear_dyn_ros' and len(parts) > 1 and parts[1] in rooms:
                    out[room].add(parts[1])
        out[room].discard(room)
    return out


def design_table() -> Dict[str, Set[str]]:
    """docs/design.md's room table: room -> the rooms it names in its "imports" column."""
    text = (ROOT / 'docs' / 'design.md').read_text(encoding='utf-8')
    lines = text.splitlines()
    head = next(i for i, ln in enumerate(lines)
                if ln.startswith('|') and 'imports of the package' in ln)
    column = [c.strip() for c in lines[head].strip('|').split('|')].index(
        'imports of the package')
    out: Dict[str, Set[str]] = {}
    for ln in lines[head + 2:]:
        if not ln.startswith('|'):
            break
        cells = [c.strip() for c in ln.strip().strip('|').split('|')]
        room = re.fullmatch(r'`([a-z_]+)/`', cells[0])
        assert room, f'docs/design.md: a row must start with `room/`: {ln}'
        out[room.group(1)] = set(re.findall(r'`([a-z_]+)/`', cells[column]))
    return out


def test_the_design_table_is_the_imports_between_rooms():
    table, actual = design_table(), room_imports()
    assert set(table) == set(actual), sorted(set(table) ^ set(actual))
    wrong = {room: (sorted(table[room]), sorted(actual[room]))
             for room in actual if table[room] != actual[room]}
    assert not wrong, f'docs/design.md says (stated, imported): {wrong}'


def test_the_room_walk_sees_a_relative_and_a_function_import(tmp_path, monkeypatch):
    pkg = tmp_path / 'gear_dyn_ros'
    for rel, text in {'__init__.py': '', 'model/__init__.py': '', 'contract/__init__.py': '',
                      'model/a.py': 'def f():\n    from ..contract import x\n',
                      'contract/b.py': 'import gear_dyn_ros.model.a\nimport numpy\n'}.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text, encoding='utf-8')
    monkeypatch.setattr(sys.modules[__name__], 'PKG', pkg)
    assert room_imports() == {'model': {'contract'}, 'contract': {'model'}}


# -- files the docs name -------------------------------------------------------------------

def _python_files() -> Set[str]:
    skip = {'.venv', 'build', 'install', 'log', '.git'}
    return {p.relative_to(ROOT).as_posix() for p in ROOT.rglob('*.py')
            if not skip & set(p.relative_to(ROOT).parts)}


@pytest.mark.parametrize('path', [p for p in DOCS if p.exists()], ids=_rel)
def test_every_python_file_a_doc_names_exists(path):
    """``model/kernel.py``, ``gear_dyn_ros/cli/sim.py``, ``test/x.py`` or a bare ``sim_node.py``:
    a path names the end of a real file's path, a bare name some real file."""
    files = _python_files()
    names = {f.rsplit('/', 1)[-1] for f in files}
    missing = sorted({m for m in re.findall(r'(?<![\w./-])((?:[\w-]+/)*\w+\.py)\b',
                                            path.read_text(encoding='utf-8'))
                      if not (m in names if '/' not in m else
                              any(f == m or f.endswith('/' + m) for f in files))})
    assert not missing, f'{_rel(path)} names files that do not exist: {missing}'


ROOMS = sorted(p.name for p in PKG.iterdir() if (p / '__init__.py').exists())
FILE_SUFFIXES = {'md', 'py', 'yaml', 'json', 'mcap', 'npz', 'png', 'csv', 'txt', 'xml'}
DOTTED = re.compile(r'`((?:gear_dyn_ros\.)?(?:%s)(?:\.\w+)+)' % '|'.join(ROOMS))


def _package_namespace(package: Path) -> List[Path]:
    """A package's ``__init__.py`` and the modules it star-imports (``contract``)."""
    init = package / '__init__.py'
    stars = re.findall(r'^from \.(\w+) import \*', init.read_text(encoding='utf-8'), flags=re.M)
    return [init] + [package / f'{name}.py' for name in stars]


def _names_a_real_thing(dotted: str) -> bool:
    """``analysis.run.analyze.analyze_arrays``: the longest module prefix exists, and the next
    name is defined or imported there (for a package: in its ``__init__``)."""
    parts = dotted.split('.')
    parts = parts if parts[0] == 'gear_dyn_ros' else ['gear_dyn_ros', *parts]
    for k in range(len(parts), 1, -1):
        base = ROOT.joinpath(*parts[:k])
        files = ([base.with_suffix('.py')] if base.with_suffix('.py').exists() else
                 _package_namespace(base) if (base / '__init__.py').exists() else [])
        if files:
            return k == len(parts) or any(
                re.search(r'\b%s\b' % re.escape(parts[k]), f.read_text(encoding='utf-8'))
                for f in files)
    return False


@pytest.mark.parametrize('path', [p for p in DOCS if p.exists()], ids=_rel)
def test_every_module_a_doc_names_exists(path):
    wrong = sorted({m for m in DOTTED.findall(path.read_text(encoding='utf-8'))
                    if m.rsplit('.', 1)[1] not in FILE_SUFFIXES and not _names_a_real_thing(m)})
    assert not wrong, f'{_rel(path)} names what the package does not have: {wrong}'


def test_the_module_check_tells_real_from_gone():
    assert _names_a_real_thing('analysis.run.analyze.analyze_arrays')
    assert _names_a_real_thing('contract.BLOCK_FIELDS')
    assert not _names_a_real_thing('analysis.analyze.analyze_arrays')
    assert not _names_a_real_thing('analysis.run.analyze.no_such_function')


# -- no lab notes ----------------------------------------------------------------------------

@pytest.mark.parametrize('path', DOCS, ids=_rel)
def test_no_lab_notes(path):
    found = [f'{_rel(path)}:{n}: {ln.strip()}'
             for n, ln in enumerate(path.read_text(encoding='utf-8').splitlines(), 1)
             if LAB_NOTES.search(ln)]
    assert not found, '\n'.join(found)


def test_the_lab_note_pattern_finds_what_it_must():
    for line in ('see issue 12', 'fixed in #12', 'on branch `nvh`', '(being written)',
                 'a note for the lead', 'other engineers'):
        assert LAB_NOTES.search(line), line
    assert not LAB_NOTES.search('the issue is silent; a branch of the solution')


# -- links -----------------------------------------------------------------------------------

FENCE = re.compile(r'^(```|~~~)')
LINK = re.compile(r'(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)')


def _prose(text: str) -> List[str]:
    """The lines outside fenced code blocks."""
    out, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            out.append(line)
    return out


def anchors(path: Path) -> Set[str]:
    """GitHub's heading anchors of a markdown file (lower case, punctuation dropped, spaces to
    hyphens, -1, -2 for repeats)."""
    seen: Dict[str, int] = {}
    out = set()
    for line in _prose(path.read_text(encoding='utf-8')):
        m = re.match(r'#{1,6} +(.*?) *#*$', line)
        if not m:
            continue
        slug = re.sub(r'[^\w\- ]', '', m.group(1).replace('`', '').lower()).replace(' ', '-')
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f'{slug}-{n}')
    return out


def test_the_index_links_every_page():
    index = ROOT / 'docs' / 'README.md'
    linked = set()
    for line in _prose(index.read_text(encoding='utf-8')):
        for m in LINK.finditer(line):
            target = (m.group(1) or m.group(2)).partition('#')[0]
            if target and not re.match(r'[a-z][a-z0-9+.-]*:', target):
                linked.add((index.parent / target).resolve())
    pages = {p.resolve() for p in (ROOT / 'docs').rglob('*.md')} - {index.resolve()}
    unlinked = sorted(_rel(p) for p in pages - linked)
    assert not unlinked, f'link these from docs/README.md: {unlinked}'


def test_the_anchor_rule_is_githubs(tmp_path):
    md = tmp_path / 'a.md'
    md.write_text('# The `sim` node\n\n## Time, and pacing\n\n## Time, and pacing\n\n'
                  '```\n# not a heading\n```\n', encoding='utf-8')
    assert anchors(md) == {'the-sim-node', 'time-and-pacing', 'time-and-pacing-1'}


@pytest.mark.parametrize('path', [p for p in DOCS if p.exists()], ids=_rel)
def test_every_relative_link_resolves(path):
    bad = []
    for line in _prose(path.read_text(encoding='utf-8')):
        for m in LINK.finditer(re.sub(r'`[^`]*`', '', line)):
            target = m.group(1) or m.group(2)
            if re.match(r'[a-z][a-z0-9+.-]*:', target):
                continue                                    # http:, https:, mailto:
            file_part, _, anchor = target.partition('#')
            dest = (path.parent / file_part).resolve() if file_part else path
            rel = dest.relative_to(ROOT).as_posix() if ROOT in dest.parents else str(dest)
            if not dest.exists():
                if not (rel in PENDING and path == ROOT / 'docs' / 'README.md'):
                    bad.append(f'{target}: no such file')
                continue
            if anchor and dest.suffix == '.md' and anchor not in anchors(dest):
                bad.append(f'{target}: no heading #{anchor} in {rel}')
    assert not bad, f'{_rel(path)}:\n' + '\n'.join(bad)
