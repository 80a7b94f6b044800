"""numba's on-disk cache keyed on the package's jitted sources.

numba stamps a cache entry with the source of the file that holds the decorated function and
nothing else.  ``dynamics/stepper.py``, ``dynamics/lyapunov.py`` and
``analysis/explore/sweep.py`` inline the kernel of ``model/kernel.py``, so after a change to
the kernel (or an upgrade: colcon and pip keep source modification times) those entries still
held the old kernel.  Here the cache directory is
``<base>/<hash>``, the hash covering every package module that jit-compiles and every package
module those import, so that any change to compiled code lands in a fresh directory.

``<base>`` is the user's ``NUMBA_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/gear_dyn_ros/numba``
(``~/.cache/...``), else, when that cannot be written (read-only home in CI, sandboxes), a
per-user directory under the system temporary directory.  The installed package's own
directory is never used, so a read-only install works and two installs never share entries
with different kernels.  Children inherit the choice through the environment.

Inside ``<base>/<hash>`` an entry is found by the module's path inside the package
(``model_kernel/``), not by the absolute path of the source directory as numba's own locator
does: the hash already pins every compiled source, so a fresh clone, a second worktree or a
reinstall of the same sources loads the entries instead of compiling everything again
(numba itself still checks each file's content hash, its version and the CPU).
"""

from __future__ import annotations

import ast
import hashlib
import importlib.abc
import importlib.util
import os
from pathlib import Path
import re
import sys
import tempfile
from typing import Dict, Iterable, Optional, Set

PACKAGE_DIR = Path(__file__).resolve().parent
# The directory chosen by configure() (set in os.environ so that subprocesses agree), and the
# base it was derived from (so that a child does not nest the hash twice).
ENV_DIR = 'GEAR_DYN_ROS_NUMBA_CACHE_DIR'
ENV_BASE = 'GEAR_DYN_ROS_NUMBA_CACHE_BASE'
HASH_LENGTH = 16
# A module compiles code when it imports numba and decorates with one of its compilers.
_IMPORTS_NUMBA = re.compile(r'^\s*(import numba|from numba)\b', re.MULTILINE)
_JIT_DECORATOR = re.compile(
    r'^\s*@\s*(?:\w+\.)*(?:njit|jit|vectorize|guvectorize|cfunc|stencil)\b', re.MULTILINE)


def _module_file(package_dir: Path, dotted: Iterable[str]) -> Optional[Path]:
    """``a/b.py`` or ``a/b/__init__.py`` under package_dir for ['a', 'b'] (None if neither)."""
    path = package_dir.joinpath(*dotted)
    if path.with_suffix('.py').is_file():
        return path.with_suffix('.py')
    if (path / '__init__.py').is_file():
        return path / '__init__.py'
    return None


def _package_imports(path: Path, source: str, package_dir: Path) -> Set[Path]:
    """Files of this package that ``path`` imports (relative or absolute imports)."""
    root = package_dir.name
    here = list(path.relative_to(package_dir).parent.parts)
    targets = []
    for node in ast.walk(ast.parse(source, str(path))):
        if isinstance(node, ast.Import):
            targets += [a.name.split('.')[1:] for a in node.names
                        if a.name.split('.')[0] == root]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module.split('.') if node.module else []
            if node.level:
                mod = here[:len(here) - node.level + 1] + mod
            elif mod and mod[0] == root:
                mod = mod[1:]
            else:
                continue
            # 'from . import kernel' names a module, 'from .params import X' a name in one.
            subs = [mod + [a.name] for a in node.names
                    if _module_file(package_dir, mod + [a.name]) is not None]
            targets += subs or [mod]
    found = (_module_file(package_dir, dotted) for dotted in targets if dotted)
    return {f for f in found if f is not None}


def jitted_sources(package_dir: Path = PACKAGE_DIR) -> Dict[str, bytes]:
    """Relative path -> content of every module that jit-compiles, and of what it imports."""
    contents: Dict[Path, bytes] = {}
    todo = []
    for path in sorted(package_dir.rglob('*.py')):
        if '__pycache__' in path.parts:
            continue
        data = path.read_bytes()
        text = data.decode('utf-8', 'replace')
        if _IMPORTS_NUMBA.search(text) and _JIT_DECORATOR.search(text):
            contents[path] = data
            todo.append(path)
    while todo:
        path = todo.pop()
        for dep in _package_imports(path, contents[path].decode('utf-8', 'replace'),
                                    package_dir):
            if dep not in contents:
                contents[dep] = dep.read_bytes()
                todo.append(dep)
    return {p.relative_to(package_dir).as_posix(): d for p, d in sorted(contents.items())}


def sources_hash(package_dir: Path = PACKAGE_DIR) -> str:
    """Hex digest over the names and contents of :func:`jitted_sources`."""
    h = hashlib.sha256()
    for name, data in jitted_sources(package_dir).items():
        h.update(name.encode() + b'\0' + hashlib.sha256(data).digest())
    return h.hexdigest()[:HASH_LENGTH]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix='.probe-')
        probe.close()
        return True
    except OSError:
        return False


def default_bases() -> list:
    """Candidate base directories, best first (used when NUMBA_CACHE_DIR is not set)."""
    xdg = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    uid = os.getuid() if hasattr(os, 'getuid') else os.getpid()
    return [Path(xdg) / 'gear_dyn_ros' / 'numba',
            Path(tempfile.gettempdir()) / f'gear_dyn_ros-{uid}' / 'numba']


def user_base(environ=os.environ) -> Optional[Path]:
    """The user's own NUMBA_CACHE_DIR (not the one configure() exported), if any."""
    current = environ.get('NUMBA_CACHE_DIR')
    if current and current == environ.get(ENV_DIR):
        current = environ.get(ENV_BASE) or None
    return Path(current) if current else None


def cache_dir(package_dir: Path = PACKAGE_DIR, environ=os.environ) -> Path:
    """``<base>/<sources hash>``; the first writable base of user's, XDG, tmp."""
    digest = sources_hash(package_dir)
    base = user_base(environ)
    bases = [base] if base is not None else default_bases()
    for candidate in bases:
        if _writable(candidate / digest):
            return candidate / digest
    # Nothing writable: numba then compiles without caching (its locator fails quietly).
    return bases[-1] / digest


def configure(package_dir: Path = PACKAGE_DIR) -> Path:
    """Point numba's cache at :func:`cache_dir` (before or after numba is imported)."""
    base = user_base()
    path = cache_dir(package_dir)
    os.environ[ENV_BASE] = str(base) if base is not None else ''
    os.environ[ENV_DIR] = os.environ['NUMBA_CACHE_DIR'] = str(path)
    config = sys.modules.get('numba.core.config')
    if config is not None:
        # Already imported: its CACHE_DIR was read from the old environment.  The compiler's
        # reload_config() re-reads the environment, which now agrees.
        config.CACHE_DIR = str(path)
    if 'numba.core.caching' in sys.modules:
        install_locator()
    elif not any(isinstance(f, _AfterNumbaImport) for f in sys.meta_path):
        # Not imported yet (a tool that never compiles does not pay numba's import here).
        sys.meta_path.insert(0, _AfterNumbaImport())
    return path


def _locator_class():
    """numba's user-directory locator, with the entry directory named inside the package."""
    from numba.core import caching, config
    # Public names in the numba pinned here (0.68); older releases had them underscored.
    base = getattr(caching, 'UserProvidedCacheLocator', None) \
        or getattr(caching, '_UserProvidedCacheLocator')

    class PackageCacheLocator(base):
        """``<NUMBA_CACHE_DIR>/<module path in the package>``: one for every copy."""

        def __init__(self, py_func, py_file) -> None:
            super().__init__(py_func, py_file)
            rel = Path(py_file).resolve().relative_to(PACKAGE_DIR).with_suffix('')
            self._cache_path = os.path.join(config.CACHE_DIR, '_'.join(rel.parts))

        @classmethod
        def from_function(cls, py_func, py_file):
            # Only under the keyed directory: elsewhere the hash does not pin the sources.
            if not config.CACHE_DIR or config.CACHE_DIR != os.environ.get(ENV_DIR):
                return None
            try:
                Path(py_file).resolve().relative_to(PACKAGE_DIR)
            except (OSError, ValueError):
                return None
            return super().from_function(py_func, py_file)

    return PackageCacheLocator


def install_locator() -> None:
    """Put the package's locator first in numba's list (once per process)."""
    from numba.core import caching
    impl = getattr(caching, 'CacheImpl', None) or getattr(caching, '_CacheImpl')
    if not any(getattr(c, '__name__', '') == 'PackageCacheLocator'
               for c in impl._locator_classes):
        impl._locator_classes = [_locator_class()] + list(impl._locator_classes)


class _AfterNumbaImport(importlib.abc.MetaPathFinder):
    """Runs :func:`install_locator` as soon as ``import numba`` has finished."""

    def find_spec(self, fullname, path, target=None):
        if fullname != 'numba':
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec('numba')
        if spec is None or spec.loader is None or not hasattr(spec.loader, 'exec_module'):
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_install(module) -> None:
            exec_module(module)
            install_locator()

        spec.loader.exec_module = exec_then_install
        return spec
