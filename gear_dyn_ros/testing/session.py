"""The test process's own ROS participant in a test's domain: subscriptions kept as bytes.

One rclpy context per domain (``rclpy.init(domain_id=...)``, no signal handlers, so pytest
keeps its Ctrl-C), one node, and an executor spinning in a daemon thread: messages are taken
off DDS while the test does anything else, so no reader history overflows behind a slow test.

Every subscription keeps the CDR bytes as they arrive (``raw=True``) with the DDS publication
sequence number of each message.  The sequence numbers are what makes a collection provably
complete: a stream with one publisher that was matched before its first message holds exactly
the numbers 1..N (:meth:`Stream.check_complete`).
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, ShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from ..ros.typed_reading import message_class
from .domain import loopback_defaults

POLL_S = 0.02


class IncompleteStream(AssertionError):
    """A stream lost messages (or was matched after its first one)."""


class Stream:
    """One raw subscription: bytes, arrival order, publication sequence numbers."""

    def __init__(self, session: 'RosSession', topic: str, type_name: str,
                 transient_local: bool = False) -> None:
        self.topic = topic
        self.type_name = type_name
        self.cls = message_class(type_name)
        self._lock = threading.Lock()
        self._data: List[bytes] = []
        self._seq: List[int] = []
        self._decoded: List[Any] = []
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                                     else DurabilityPolicy.VOLATILE))
        self.subscription = session.node.create_subscription(
            self.cls, topic, self._callback, qos, raw=True)

    def _callback(self, data: bytes, info: Dict[str, Any]) -> None:
        with self._lock:
            self._data.append(data)
            self._seq.append(int(info.get('publication_sequence_number') or 0))

    def __len__(self) -> int:
        return len(self._data)

    @property
    def matched(self) -> int:
        """Publishers this subscription is matched with (DDS, not just the graph)."""
        return self.subscription.get_publisher_count()

    def raw(self, start: int = 0) -> List[bytes]:
        with self._lock:
            return self._data[start:]

    def messages(self, start: int = 0) -> List[Any]:
        """The messages deserialised by rclpy (each one once)."""
        with self._lock:
            todo = self._data[len(self._decoded):]
        self._decoded.extend(deserialize_message(b, self.cls) for b in todo)
        return self._decoded[start:]

    def check_complete(self, expected: Optional[int] = None) -> None:
        """Raise :class:`IncompleteStream` unless the messages are the publisher's 1..N
        (and N == ``expected`` when given).  Only for a topic with one publisher."""
        with self._lock:
            seq = list(self._seq)
        n = len(seq)
        if n and seq[0] != 1:
            raise IncompleteStream(
                f'{self.topic}: the first message received is number {seq[0]} of its '
                f'publisher: {seq[0] - 1} were sent before this subscription was matched')
        for i, (a, b) in enumerate(zip(seq, seq[1:])):
            if b != a + 1:
                raise IncompleteStream(f'{self.topic}: messages {a + 1}..{b - 1} of its '
                                       f'publisher never arrived (after message {i + 1})')
        if expected is not None and n != expected:
            raise IncompleteStream(f'{self.topic}: received {n} messages, the publisher '
                                   f'reports {expected} sent')


class RosSession:
    """A context, a node and a spinning executor in one ROS domain."""

    def __init__(self, domain: int, name: str = 'gear_dyn_testing') -> None:
        loopback_defaults()
        self.domain = domain
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._streams: Dict[Tuple[str, str], Stream] = {}
        self._closed = False
        self._thread = threading.Thread(target=self._spin, name=f'gear_dyn_ros domain {domain}',
                                        daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._closed and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, ShutdownException):
            pass
        except Exception:  # noqa: BLE001 - a context torn down under the spin at close()
            if not self._closed:
                raise

    def stream(self, topic: str, type_name: str, transient_local: bool = False) -> Stream:
        """The subscription to ``topic`` (created once per topic and type)."""
        key = (topic, type_name)
        if key not in self._streams:
            self._streams[key] = Stream(self, topic, type_name, transient_local)
        return self._streams[key]

    def wait(self, predicate: Callable[[], bool], timeout: float, what: str,
             check: Optional[Callable[[], None]] = None) -> None:
        """Return once ``predicate()``; TimeoutError naming ``what`` after ``timeout`` wall
        seconds (a guard against a hang, not a timing); ``check()`` may raise earlier."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if check is not None:
                check()
            if time.monotonic() >= deadline:
                raise TimeoutError(f'gave up after {timeout:g} s waiting for {what}')
            time.sleep(POLL_S)

    def call(self, future, timeout: float, what: str, check=None) -> Any:
        """The result of an rclpy future (a service call), spun by the session's thread."""
        self.wait(future.done, timeout, what, check)
        return future.result()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._thread.join(timeout=5.0)
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
