"""The package's installed executables as child processes that never outlive the test.

Three layers, because each covers a way of ending that the others miss:

* every child leads a process group of its own (``setpgid``), and :meth:`Child.stop`
  signals the whole group: SIGINT (the node's ordered shutdown), then SIGTERM, then SIGKILL;
* the kernel sends the child SIGTERM when the thread that started it dies
  (``prctl(PR_SET_PDEATHSIG)``), also when the test process is killed with SIGKILL and no
  Python code runs any more;
* an ``atexit`` hook stops every child still running when the interpreter exits normally
  (the pytest fixtures stop theirs in a finalizer before that).
"""

from __future__ import annotations

import atexit
import ctypes
import ctypes.util
import importlib.metadata
import importlib.util
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Dict, IO, List, Mapping, Optional, Sequence

PACKAGE = 'gear_dyn_ros'
PR_SET_PDEATHSIG = 1
# The module of an executable's main() (``python -m`` fallback).
FALLBACK_MODULES = {
    'sim': ('gear_dyn_ros.cli.sim',),
    'replay': ('gear_dyn_ros.cli.replay',),
}


class ExecutableNotFound(RuntimeError):
    """No installed gear_dyn_ros executable of that name."""


def _libc_prctl():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
        return libc.prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _libc_prctl() if sys.platform.startswith('linux') else None


def _die_with_parent(parent: int):
    """preexec_fn: a process group of its own; SIGTERM when the starting thread dies; exit at
    once if it already has.

    A group, not a session (``setsid``): with the kernel's autogroup scheduling a new session
    is a new CPU share, so the node would compete with the test on other terms than an
    ordinary child does (a scripted scenario test ran 40 % faster and its start-up race came
    out differently).
    """
    def setup() -> None:
        os.setpgid(0, 0)
        if _PRCTL is not None:
            _PRCTL(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:
            os._exit(1)
    return setup


def _mentions_package(path: str) -> bool:
    try:
        with open(path, 'rb') as f:
            head = f.read(4096)
    except OSError:
        return False
    return b'gear_dyn_ros' in head or b'gear-dyn-ros' in head


def _prefix_candidates() -> List[Path]:
    out = []
    if os.environ.get('GEAR_DYN_ROS_PREFIX'):
        out.append(Path(os.environ['GEAR_DYN_ROS_PREFIX']))
    try:
        from ament_index_python.packages import get_package_prefix, PackageNotFoundError
        try:
            out.append(Path(get_package_prefix(PACKAGE)))
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return out


def _entry_point(name: str) -> Optional[str]:
    try:
        dist = importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError:
        return None
    for ep in dist.entry_points:
        if ep.group == 'console_scripts' and ep.name == name:
            return ep.value
    return None


def find_executable(name: str) -> List[str]:
    """The command that runs gear_dyn_ros's executable ``name``, as ``ros2 run`` would find it.

    In order: ``$GEAR_DYN_ROS_PREFIX`` or the ament index prefix, ``lib/gear_dyn_ros/<name>``
    (the colcon install); a ``<name>`` script on PATH that is gear_dyn_ros's; the installed
    distribution's console-script entry point run by this Python; ``python -m`` of the
    module that holds the main().  :class:`ExecutableNotFound` if none.
    """
    for prefix in _prefix_candidates():
        exe = prefix / 'lib' / PACKAGE / name
        if exe.is_file() and os.access(exe, os.X_OK):
            return [str(exe)]
    on_path = shutil.which(name)
    if on_path and _mentions_package(on_path):
        return [on_path]
    target = _entry_point(name)
    if target:
        module, _, func = target.partition(':')
        return [sys.executable, '-c', f'import sys; from {module} import {func} as main; '
                'sys.argv[0] = ' + repr(name) + '; sys.exit(main())']
    for module in FALLBACK_MODULES.get(name, ()):
        try:
            found = importlib.util.find_spec(module) is not None
        except ImportError:
            found = False
        if found:
            return [sys.executable, '-m', module]
    raise ExecutableNotFound(f'no installed gear_dyn_ros executable {name!r}: build and '
                             'source the workspace (colcon build; source install/setup.bash)')


_LIVE: Dict[int, 'Child'] = {}
_LIVE_LOCK = threading.Lock()


class Child:
    """One child process with its output in a log file."""

    def __init__(self, cmd: Sequence[str], env: Mapping[str, str], log_path: Path,
                 cwd: Optional[str] = None) -> None:
        self.cmd = list(cmd)
        self.log_path = Path(log_path)
        self._log: IO[bytes] = open(self.log_path, 'wb')
        try:
            self.proc = subprocess.Popen(
                self.cmd, env=dict(env), cwd=cwd, stdin=subprocess.DEVNULL, stdout=self._log,
                stderr=subprocess.STDOUT, close_fds=True,
                preexec_fn=_die_with_parent(os.getpid()))
        except OSError:
            self._log.close()
            raise
        self.pid = self.proc.pid
        with _LIVE_LOCK:
            _LIVE[self.pid] = self

    def poll(self) -> Optional[int]:
        code = self.proc.poll()
        if code is not None:
            self._forget()
        return code

    @property
    def running(self) -> bool:
        return self.poll() is None

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        try:
            return self.log_path.read_text(errors='replace')
        except OSError:
            return ''

    def log_tail(self, chars: int = 3000) -> str:
        return self.log()[-chars:]

    def _signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def stop(self, sig: int = signal.SIGINT, timeout: float = 30.0,
             term_timeout: float = 10.0) -> int:
        """Send ``sig`` to the group and wait; then SIGTERM, then SIGKILL.  The exit status
        (negative: killed by that signal, as subprocess reports it)."""
        if self.proc.poll() is None:
            self._signal_group(sig)
            for follow, wait in ((None, timeout), (signal.SIGTERM, term_timeout),
                                 (signal.SIGKILL, None)):
                if follow is not None:
                    self._signal_group(follow)
                try:
                    self.proc.wait(wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        # Anything the child left in its group goes too.
        self._signal_group(signal.SIGKILL)
        self._forget()
        if not self._log.closed:
            self._log.close()
        return self.proc.returncode

    def kill(self) -> int:
        return self.stop(signal.SIGKILL, timeout=10.0)

    def _forget(self) -> None:
        with _LIVE_LOCK:
            _LIVE.pop(self.pid, None)


def live_children() -> List[Child]:
    with _LIVE_LOCK:
        return list(_LIVE.values())


def stop_all(timeout: float = 5.0) -> None:
    """SIGTERM every child still running, SIGKILL what is left after ``timeout``."""
    children = live_children()
    for child in children:
        child._signal_group(signal.SIGTERM)
    deadline = time.monotonic() + timeout
    for child in children:
        try:
            child.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
        child.stop(signal.SIGKILL, timeout=5.0)


atexit.register(stop_all)
