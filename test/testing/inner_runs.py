"""What an inner pytest run leaves behind, for the teardown tests.

Every process of an inner run inherits a marker variable, so a scan of the host's processes
finds any survivor whoever its parent became; the inner tests write one JSON line per start.
"""

import json
from pathlib import Path
import time
from typing import Any, Dict, List, Optional

import psutil


def marked_processes(variable: str, mark: str) -> List[psutil.Process]:
    """Every process on the host whose environment has ``variable=mark``."""
    out = []
    for proc in psutil.process_iter(['pid']):
        try:
            if proc.environ().get(variable) == mark:
                out.append(proc)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    return out


def records(path: Path) -> List[Dict[str, Any]]:
    """The JSON lines the inner tests wrote (none if the file was never made)."""
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def mark_of(proc: psutil.Process, variable: str) -> Optional[str]:
    """The marker a process carries (None when it has none or is gone)."""
    try:
        return proc.environ().get(variable)
    except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
        return None


def still_ours(pid: int, variable: str, mark: str) -> bool:
    """False when pid is gone, a zombie or a process without our mark; True when it is ours.

    A pid of a node that has exited may already belong to someone else's process: pid_max is
    32768 on many hosts, and a busy suite goes round it.
    """
    try:
        proc = psutil.Process(pid)
        return proc.status() != psutil.STATUS_ZOMBIE and mark_of(proc, variable) == mark
    except (psutil.NoSuchProcess, psutil.ZombieProcess):
        return False


def assert_no_process_left(variable: str, mark: str, recs: List[Dict[str, Any]],
                           timeout: float) -> None:
    """Within ``timeout`` wall seconds no marked process is left, and no recorded node pid is
    still a process of ours (the time-out only ends a wait: a node that got SIGTERM mid-start
    finishes loading, then exits)."""
    deadline = time.monotonic() + timeout
    while marked_processes(variable, mark) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = marked_processes(variable, mark)
    assert not left, [(p.pid, p.cmdline()) for p in left]
    for rec in recs:
        assert not still_ours(rec['pid'], variable, mark), rec
