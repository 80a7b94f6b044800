"""A ROS domain of its own for one test: an flock per ``ROS_DOMAIN_ID`` on this host.

Why a lock file per id and not a random draw: two test processes that draw the same id see
each other's nodes, and nodes of the same name then answer each other's parameter requests.
``flock`` locks belong to the open file: the kernel drops them when the holder's last
descriptor closes, so a test process killed with SIGKILL leaves no held id behind.  The
descriptor is opened close-on-exec (Python's default), so no child process inherits the lock.

The lock files are those of the project's own test session (``gear_dyn_ros-domain-N.lock`` in
the temporary directory): a test run of this package and a user's test run beside it never
share a domain either.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from typing import Dict, Iterable, Mapping, Optional

# Domain ids Fast DDS can use on Linux without port clashes (REP 2000 / ROS 2 docs).
DOMAIN_IDS = tuple(range(1, 102)) + tuple(range(215, 233))
# Set in a child's environment unless the caller's environment says otherwise: DDS stays on
# this machine (docs/node.md, "DDS discovery").
LOOPBACK = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '127.0.0.1'}


class NoFreeDomain(RuntimeError):
    """Every domain id is held by another process on this host."""


def lock_path(domain: int) -> str:
    return os.path.join(tempfile.gettempdir(), f'gear_dyn_ros-domain-{domain}.lock')


def is_held(domain: int) -> bool:
    """True if some process holds ``domain``'s lock (a probe that takes and drops it)."""
    fd = os.open(lock_path(domain), os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)            # closing drops a lock this probe took
    return False


class DomainClaim:
    """One claimed ``ROS_DOMAIN_ID``; :meth:`release` (or process death) gives it back."""

    def __init__(self, domain: int, fd: Optional[int]) -> None:
        self.id = domain
        self._fd = fd

    @classmethod
    def claim(cls, ids: Iterable[int] = DOMAIN_IDS) -> 'DomainClaim':
        """The first free id of ``ids`` in a random order (:class:`NoFreeDomain` if none)."""
        order = list(ids)
        random.SystemRandom().shuffle(order)
        for domain in order:
            fd = os.open(lock_path(domain), os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            return cls(domain, fd)
        raise NoFreeDomain('every ROS_DOMAIN_ID is held by another test process on this host '
                           f'(lock files {lock_path(0).replace("-0.", "-N.")})')

    @classmethod
    def given(cls, domain: int) -> 'DomainClaim':
        """A domain the caller already owns (nothing to release here)."""
        return cls(int(domain), None)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def env(self, base: Optional[Mapping[str, str]] = None,
            extra: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
        """An environment for a child process in this domain, DDS on loopback unless
        ``base`` (default ``os.environ``) sets the discovery variables itself."""
        out = dict(os.environ if base is None else base)
        for key, value in LOOPBACK.items():
            out.setdefault(key, value)
        out['ROS_DOMAIN_ID'] = str(self.id)
        out.update(extra or {})
        return out

    def __repr__(self) -> str:
        return f'DomainClaim({self.id}, held={self.held})'


def loopback_defaults() -> None:
    """The discovery variables in this process's environment (rcl reads them when a context
    starts), unless the user set them."""
    for key, value in LOOPBACK.items():
        os.environ.setdefault(key, value)
