"""numba's on-disk cache follows every jitted source (gear_dyn_ros.numba_cache).

numba stamps a cache entry with the decorated function's own file only, and lanes.py,
stepper.py and lyapunov.py inline the kernel: without the keyed cache directory a changed
kernel.py (with its modification time kept, as colcon and pip do) left those paths on the old
kernel.  These tests work on a temporary copy of the installed package, in subprocesses.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

import gear_dyn_ros
from gear_dyn_ros import numba_cache
import pytest

INSTALLED = Path(gear_dyn_ros.__file__).resolve().parent
KERNEL_LINE = 'k_t = 1.0 - q[P_EPS] * cos_phi'

# F(y) as the sweep's lane kernel computes it: lanes._load_block, the first thing every block
# of every sweep step runs, evaluates kernel.rhs_trig (inlined, so compiled into lanes.py's
# cache entry, which numba stamps with lanes.py alone) where a lane's F is not yet known.
# Beside it the kernel's own kernel.rhs on the same state, which numba itself recompiles when
# kernel.py changes: a stale lane entry shows as F != rhs.  (This probe compiles in ~1 s; the
# whole stepper.advance_steps path, which the test drove before, took 22-45 s to compile.)
PROBE = r'''
import json
import numba
import numpy as np
import gear_dyn_ros
from gear_dyn_ros.model import GearParams, kernel, lanes
from gear_dyn_ros.model.derived import pack, static_equilibrium
p = GearParams()
y = static_equilibrium(p).copy()
P = np.array([pack(p)])
carry = lanes.new_carry(y[None, :])
run = lanes.LaneRun(np.full(1, 2 * np.pi / 256), 0, False, False, 1e3)
block = np.zeros(lanes.N_SLOTS * lanes.LW)
grid = lanes.LaneGrid(np.zeros(1), np.zeros(1), np.zeros(1, dtype=np.int64),
                      np.zeros(1, dtype=np.int64))
lanes._load_block(carry, P, run, grid, 0, block)
F = [block[(lanes.O_K + i) * lanes.LW] for i in range(y.size)]
rhs = np.zeros_like(y)
kernel.rhs(y, P[0], rhs)
stats = lanes._load_block.stats
print(json.dumps({'F': [f.hex() for f in F], 'rhs': [f.hex() for f in rhs],
                  'file': gear_dyn_ros.__file__, 'cache': numba.config.CACHE_DIR,
                  'hits': sum(stats.cache_hits.values()),
                  'misses': sum(stats.cache_misses.values())}))
'''

WHERE = r'''
import json, os, subprocess, sys
import numba                      # imported before the package: configure() must still apply
import gear_dyn_ros
out = {'cache': numba.config.CACHE_DIR, 'env': os.environ['NUMBA_CACHE_DIR'],
       'file': gear_dyn_ros.__file__}
if len(sys.argv) > 1:             # a child inherits the choice without nesting the hash again
    out['child'] = json.loads(subprocess.check_output([sys.executable, '-c', sys.argv[1]]))
print(json.dumps(out))
'''


@pytest.fixture
def package_copy(tmp_path):
    """A copy of the installed package (no __pycache__) first on a child's sys.path."""
    root = tmp_path / 'site'
    shutil.copytree(INSTALLED, root / 'gear_dyn_ros',
                    ignore=shutil.ignore_patterns('__pycache__'))
    return root


def _env(site: Path, **extra: str) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ('NUMBA_CACHE_DIR', numba_cache.ENV_DIR, numba_cache.ENV_BASE)}
    env['PYTHONPATH'] = os.pathsep.join([str(site), env.get('PYTHONPATH', '')])
    env.update(extra)
    return env


def _run(code: str, env: dict, *args: str) -> dict:
    # cwd: not the source tree, which `python -c` would put first on sys.path.
    out = subprocess.run([sys.executable, '-c', code, *args], env=env, capture_output=True,
                         text=True, timeout=600, cwd=env['PYTHONPATH'].split(os.pathsep)[0])
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _edit_keeping_mtime(path: Path, old: str, new: str) -> None:
    """Replace ``old`` once, then restore the modification time (as colcon and pip do)."""
    st = path.stat()
    text = path.read_text()
    assert text.count(old) == 1, f'{old!r} not found once in {path}'
    path.write_text(text.replace(old, new))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))


def test_hash_covers_the_jitted_sources_and_what_they_import(package_copy):
    pkg = package_copy / 'gear_dyn_ros'
    names = set(numba_cache.jitted_sources(pkg))
    assert {'model/kernel.py', 'model/lanes.py', 'dynamics/stepper.py',
            'analysis/explore/points.py', 'dynamics/lyapunov.py', 'model/params.py',
            'model/derived.py'} <= names
    assert not any(n.startswith(('ros/', 'recording/')) for n in names), names
    h0 = numba_cache.sources_hash(pkg)
    # A module the jitted code does not import: same cache (no needless recompilation).
    with open(pkg / 'interface.py', 'a') as f:
        f.write('\n# comment\n')
    assert numba_cache.sources_hash(pkg) == h0
    # The kernel, and a module a jitted module imports (its constants are frozen in).
    _edit_keeping_mtime(pkg / 'model' / 'kernel.py', KERNEL_LINE, KERNEL_LINE.replace('-', '+'))
    h1 = numba_cache.sources_hash(pkg)
    assert h1 != h0
    with open(pkg / 'model' / 'params.py', 'a') as f:
        f.write('\n# comment\n')
    assert numba_cache.sources_hash(pkg) not in (h0, h1)


def test_cache_dir_nests_under_the_users_choice_once(package_copy, tmp_path):
    digest = numba_cache.sources_hash(package_copy / 'gear_dyn_ros')
    base = tmp_path / 'user_cache'
    got = _run(WHERE, _env(package_copy, NUMBA_CACHE_DIR=str(base)), WHERE)
    assert got['file'].startswith(str(package_copy)), got
    assert got['cache'] == got['env'] == str(base / digest)
    assert got['child']['cache'] == str(base / digest)
    # No NUMBA_CACHE_DIR: under XDG_CACHE_HOME; an unwritable one falls back to the temp dir.
    xdg = tmp_path / 'xdg'
    got = _run(WHERE, _env(package_copy, XDG_CACHE_HOME=str(xdg)))
    assert got['cache'] == str(xdg / 'gear_dyn_ros' / 'numba' / digest)
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('')
    got = _run(WHERE, _env(package_copy, XDG_CACHE_HOME=str(blocker)))
    assert not got['cache'].startswith(str(blocker))
    assert got['cache'].endswith(os.path.join('numba', digest)), got
    assert Path(got['cache']).is_dir()


def _link_tree(src: Path, dst: Path, names) -> None:
    """Hard links (else copies) of the entry directories ``names`` of ``src`` under ``dst``.

    numba replaces an index or data file by renaming a new one over it, so a link never lets
    a write in ``dst`` reach ``src``.
    """
    for name in names:
        if not (src / name).is_dir():
            continue
        for f in (src / name).iterdir():
            (dst / name).mkdir(parents=True, exist_ok=True)
            try:
                os.link(f, dst / name / f.name)
            except OSError:
                shutil.copy2(f, dst / name / f.name)


def test_a_changed_kernel_reaches_the_cached_analysis_path(package_copy, tmp_path):
    """Change the kernel and see the sweep's lane kernel follow (issue 14).

    The probe is lanes._load_block, the sweep's per-block evaluation of F(y), not the whole
    stepper path: the defect is the same for every cached function outside kernel.py that
    inlines kernel code (its entry is stamped with its own file only), and the keyed cache
    directory is what fixes it for all of them; this one compiles in ~1 s instead of 22-45 s.
    """
    # The original kernel through this session's own cache base: compiled there once per
    # machine (entries do not depend on where the package lies), found by every later run.
    base = Path(os.environ[numba_cache.ENV_DIR]).parent
    before = _run(PROBE, _env(package_copy, NUMBA_CACHE_DIR=str(base)))
    assert before['file'].startswith(str(package_copy)), before
    assert before['F'] == before['rhs'], before
    digest = Path(before['cache']).name
    assert digest == numba_cache.sources_hash(package_copy / 'gear_dyn_ros')
    # A cache of its own holding those old-kernel entries, where the changed kernel runs.
    cache = tmp_path / 'cache'
    entries = {Path(n).with_suffix('').as_posix().replace('/', '_')
               for n in numba_cache.jitted_sources(package_copy / 'gear_dyn_ros')}
    _link_tree(Path(before['cache']), cache / digest, entries)
    assert (cache / digest / 'model_lanes').is_dir()
    env = _env(package_copy, NUMBA_CACHE_DIR=str(cache))
    kernel = package_copy / 'gear_dyn_ros' / 'model' / 'kernel.py'
    original = kernel.read_text()
    _edit_keeping_mtime(kernel, KERNEL_LINE, KERNEL_LINE.replace('-', '+'))
    after = _run(PROBE, env)
    assert Path(after['cache']).parent == cache and Path(after['cache']).name != digest
    assert after['misses'] >= 1 and after['hits'] == 0, after
    assert after['F'] != before['F'], 'the lane kernel ran the cached old kernel'
    assert after['F'] == after['rhs'], 'the lane kernel and the kernel disagree'
    # Back to the original kernel: its cache entries are found again, same bits.
    kernel.write_text(original)
    again = _run(PROBE, env)
    assert (again['cache'], again['F']) == (str(cache / digest), before['F'])
    assert again['hits'] >= 1 and again['misses'] == 0, again
    # Another copy of the same sources elsewhere, with new modification times (a fresh
    # clone, a second worktree): the same entries, nothing compiled.
    other = tmp_path / 'elsewhere' / 'site'
    shutil.copytree(package_copy / 'gear_dyn_ros', other / 'gear_dyn_ros')
    for f in (other / 'gear_dyn_ros').rglob('*.py'):
        f.touch()
    moved = _run(PROBE, _env(other, NUMBA_CACHE_DIR=str(cache)))
    assert moved['file'].startswith(str(other)), moved
    assert (moved['cache'], moved['F']) == (str(cache / digest), before['F'])
    assert moved['hits'] >= 1 and moved['misses'] == 0, moved
