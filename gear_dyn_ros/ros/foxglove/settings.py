"""Settings of the in-node Foxglove server and the one function that judges them.

Why separate: the node's parameter callbacks, the start-up path and the tests all ask the same
question ("may the server run with these values, and with which capabilities?"), and the
answer must not depend on rclpy.  Security rules: loopback unless the user names
another host; on any other address parameter and service access stay off unless
``foxglove_allow_remote_control`` is set, and a warning says the protocol has no
authentication.
"""

from __future__ import annotations

from dataclasses import dataclass
import errno
import ipaddress
import os
import socket
from typing import Callable, Optional

DEFAULT_HOST = '127.0.0.1'
PORT_MAX = 65535
PRIVILEGED_BELOW = 1024
NO_AUTH_WARNING = ('the Foxglove WebSocket protocol has no authentication: anyone who can '
                   'reach {host}:{port} sees the stream')


@dataclass(frozen=True)
class FoxgloveSettings:
    """The node parameters ``foxglove_*`` as one value."""

    port: int = 0                       # 0 = server off
    host: str = DEFAULT_HOST
    allow_parameters: bool = True       # Parameters capability (effective only if permitted)
    allow_services: bool = True         # Services capability (start/stop recording)
    allow_remote_control: bool = False  # permit parameters/services on a non-loopback host

    @property
    def enabled(self) -> bool:
        return self.port != 0

    @property
    def loopback(self) -> bool:
        return is_loopback(self.host)

    @property
    def parameters_on(self) -> bool:
        return self.allow_parameters and (self.loopback or self.allow_remote_control)

    @property
    def services_on(self) -> bool:
        return self.allow_services and (self.loopback or self.allow_remote_control)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost' (which the SDK resolves to loopback)."""
    if host == 'localhost':
        return True
    try:
        addr = ipaddress.ip_address(host)
    except ValueError:
        return False
    mapped = getattr(addr, 'ipv4_mapped', None)       # ::ffff:127.0.0.1 is loopback too
    return addr.is_loopback or (mapped is not None and mapped.is_loopback)


def unprivileged_port_start() -> int:
    """Lowest port an unprivileged process may bind on this Linux host (default 1024)."""
    try:
        with open('/proc/sys/net/ipv4/ip_unprivileged_port_start') as f:
            return int(f.read().strip())
    except (OSError, ValueError):
        return PRIVILEGED_BELOW


def _may_bind_privileged() -> bool:
    """Root, or CAP_NET_BIND_SERVICE in the effective capability set."""
    if os.geteuid() == 0:
        return True
    try:
        with open('/proc/self/status') as f:
            for line in f:
                if line.startswith('CapEff:'):
                    return bool(int(line.split()[1], 16) & (1 << 10))
    except (OSError, ValueError, IndexError):
        pass
    return False


def validate_settings(s: FoxgloveSettings,
                      may_bind_privileged: Callable[[], bool] = _may_bind_privileged,
                      privileged_below: Optional[int] = None) -> Optional[str]:
    """Why these settings cannot work (None when they can).  No socket is touched."""
    if isinstance(s.port, bool) or not isinstance(s.port, int):
        return f'foxglove_port: expected an integer, got {s.port!r}'
    if not 0 <= s.port <= PORT_MAX:
        return f'foxglove_port: {s.port} outside 0..{PORT_MAX} (0 = server off)'
    if not isinstance(s.host, str) or not s.host.strip():
        return "foxglove_host: empty (use '127.0.0.1' for this machine only)"
    if s.host != 'localhost':
        try:
            ipaddress.ip_address(s.host)
        except ValueError:
            return (f'foxglove_host: {s.host!r} is not an IP address (use 127.0.0.1, ::1, '
                    'localhost, or the address of one of this machine\'s interfaces)')
    limit = unprivileged_port_start() if privileged_below is None else privileged_below
    if s.enabled and s.port < limit and not may_bind_privileged():
        return (f'foxglove_port: {s.port} is privileged (< {limit}) and this process has '
                'neither root nor CAP_NET_BIND_SERVICE; pick a port >= 1024')
    return None


def probe_bind(host: str, port: int) -> Optional[str]:
    """Try to bind ``host:port`` the way a listening server would; reason if impossible."""
    family = socket.AF_INET6 if ':' in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(1)
    except OSError as exc:
        return bind_error(host, port, exc)
    finally:
        sock.close()
    return None


def bind_error(host: str, port: int, exc: BaseException) -> str:
    """A clear sentence for a failed bind (the SDK's RuntimeError text included)."""
    text = str(exc)
    code = getattr(exc, 'errno', None)
    if code == errno.EADDRINUSE or 'in use' in text.lower():
        return (f'foxglove_port: {host}:{port} is already in use by another process; set '
                'foxglove_port to a free port (or 0 to turn the server off)')
    if code == errno.EACCES or 'permission denied' in text.lower():
        return f'foxglove_port: no permission to bind {host}:{port} ({text})'
    if code == errno.EADDRNOTAVAIL or 'cannot assign' in text.lower():
        return f'foxglove_host: {host} is not an address of this machine ({text})'
    return f'cannot start the Foxglove server on {host}:{port}: {text}'
