"""Run callables on a node's executor thread, posted from the Foxglove SDK's threads.

Why: the SDK calls back (parameters, service calls, subscriptions) from its own threads while
the node's single-threaded executor integrates the model; anything that touches the node is
handed to the executor through a guard condition and answered there, and the SDK thread waits
for the answer with a time-out.
"""

from __future__ import annotations

import concurrent.futures
import queue
from typing import Any, Callable


class ExecutorCalls:
    """Run callables on the node's executor thread, posted from any other thread."""

    def __init__(self, node: Any) -> None:
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._suspended = False
        self._guard = node.create_guard_condition(self._drain)

    def post(self, fn: Callable[[], Any]) -> concurrent.futures.Future:
        fut: concurrent.futures.Future = concurrent.futures.Future()
        if self._closed or self._suspended:
            fut.set_exception(RuntimeError('the node is shutting down' if self._closed else
                                           'the Foxglove server is restarting'))
            return fut
        self._queue.put((fn, fut))
        try:
            self._guard.trigger()
        except Exception as exc:  # noqa: BLE001 - destroyed while we posted
            if fut.set_running_or_notify_cancel():
                fut.set_exception(RuntimeError(f'the node is shutting down ({exc})'))
        return fut

    def call(self, fn: Callable[[], Any], timeout: float) -> Any:
        fut = self.post(fn)
        try:
            return fut.result(timeout)
        except concurrent.futures.TimeoutError:
            fut.cancel()
            raise TimeoutError(f'the node did not answer within {timeout:g} s') from None

    def _drain(self) -> None:
        while True:
            try:
                fn, fut = self._queue.get_nowait()
            except queue.Empty:
                return
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn())
            except BaseException as exc:  # noqa: B902 - handed to the waiting thread
                fut.set_exception(exc)

    def suspend(self, suspended: bool) -> None:
        """While suspended, calls fail at once and queued ones are failed: a server stopping
        from the executor thread must not wait for SDK threads that wait for the executor."""
        self._suspended = suspended
        if suspended:
            self._fail_queued('the Foxglove server is restarting')

    def close(self) -> None:
        self._closed = True
        self._fail_queued('the node is shutting down')

    def _fail_queued(self, reason: str) -> None:
        while True:
            try:
                _, fut = self._queue.get_nowait()
            except queue.Empty:
                return
            if fut.set_running_or_notify_cancel():
                fut.set_exception(RuntimeError(reason))
