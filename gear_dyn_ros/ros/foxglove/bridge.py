"""FoxgloveBridge: the node's ``foxglove_*`` parameters and its in-process Foxglove server.

The server (server.py) is a sink of the node: it forwards the node's CDR bytes, stamped in
simulation time, with ``/clock`` as the server time.  The SDK calls back from its own threads
while the node's single-threaded executor integrates the model, so every request that touches
the node (parameters, service calls, adding/removing the sink) is handed to the executor thread
(calls.py) and answered there.  Parameter requests go through
``Node.set_parameters_atomically``, one parameter at a time, exactly as rclpy's own
SetParameters service does, so a bad value is refused by the same validation with the same
reason and the simulation is left untouched.  Which channels and services the server offers is
channels.py's business.

Parameters (declared here, all live): ``foxglove_port`` (0 = off), ``foxglove_host``
(127.0.0.1), ``foxglove_allow_parameters``, ``foxglove_allow_services`` and
``foxglove_allow_remote_control`` (needed for either on a non-loopback host).
"""

from __future__ import annotations

from dataclasses import replace
import threading
from typing import Any, Callable, Dict, List, Optional, Tuple

import foxglove
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter

from ...model import spec
from .. import parameters
from . import channels
from . import params as fp
from .calls import ExecutorCalls
from .server import FoxgloveServer, ServerHandlers, ServerStartError
from .settings import FoxgloveSettings, NO_AUTH_WARNING, probe_bind, validate_settings
from ..settings import FoxgloveParameters

OK, WARN, ERROR = 0, 1, 2
PARAMETER_TIMEOUT_S = 5.0
SERVICE_TIMEOUT_S = 30.0
PROTOCOL_RESTART_DELAY_S = 0.5      # wall time between answering a client and restarting
TRIGGER_TYPE = channels.TRIGGER_TYPE

# name -> (field of FoxgloveSettings, default, description), from the specification
PARAMS = {name: (name[len('foxglove_'):], default, s.description)
          for name, default, s in spec.iter_specs((FoxgloveParameters,))}


class FoxgloveBridge:
    """Owns the optional server of a node that offers ``add_sink``/``remove_sink``."""

    def __init__(self, node: Any, router: Optional[parameters.ParameterRouter] = None) -> None:
        """``router``: the node's ParameterRouter (one is made for a node that has none).

        The node calls :meth:`close` from its ``destroy_node``."""
        self._node = node
        self.names = frozenset(PARAMS)
        self._plan: Optional[FoxgloveSettings] = None
        self._prefix = node.get_fully_qualified_name()
        self._lock = threading.Lock()
        self._server: Optional[FoxgloveServer] = None
        self._registered = False
        self._subscriptions = 0
        self._param_subs: frozenset = frozenset()
        self._latched_topics: frozenset = frozenset()
        self._in_protocol_set = False
        self._restart_timer: Any = None
        self._generation = 0
        self._error = ''
        self._closed = False
        if not node.has_parameter('foxglove_port'):
            parameters.declare(node, (FoxgloveParameters,))
        self._types = parameters.expected_types((FoxgloveParameters,))
        self._settings = self._read()
        self._calls = ExecutorCalls(node)
        router = router or parameters.ParameterRouter(node)
        router.add(self)
        router.on_committed(self._push_parameter_values)
        self._start()

    # -- public --------------------------------------------------------------------------------
    @property
    def settings(self) -> FoxgloveSettings:
        return self._settings

    @property
    def server(self) -> Optional[FoxgloveServer]:
        return self._server

    @property
    def url(self) -> str:
        srv = self._server
        if srv is None:
            return ''
        host = srv.settings.host
        return f'ws://[{host}]:{srv.port}' if ':' in host else f'ws://{host}:{srv.port}'

    def status(self) -> Tuple[int, str, Dict[str, str]]:
        """(level, message, values) for the node's /diagnostics ('gear_dyn: foxglove')."""
        s = self._settings
        values = {'port': str(s.port), 'host': s.host}
        srv = self._server
        if srv is not None:
            values.update(url=self.url, subscriptions=str(self._subscriptions),
                          messages_sent=str(srv.messages_sent),
                          capabilities=','.join(srv.capabilities),
                          services=','.join(srv.services))
        if self._error:
            return ERROR, self._error, values
        if srv is None:
            return OK, 'off (foxglove_port = 0)', values
        if not s.loopback:
            return WARN, f'serving {self.url} without authentication', values
        return OK, f'serving {self.url}', values

    def close(self) -> None:
        """Stop the server for good (idempotent; runs from the node's destroy_node)."""
        if self._closed:
            return
        self._closed = True
        self._calls.close()
        self._stop()

    # -- server life ---------------------------------------------------------------------------
    def _read(self) -> FoxgloveSettings:
        kw = {field: self._node.get_parameter(name).value
              for name, (field, _, _) in PARAMS.items()}
        return FoxgloveSettings(**kw)

    def _start(self) -> None:
        s = self._settings
        log = self._node.get_logger()
        reason = validate_settings(s)
        if reason:
            self._error = reason
            log.error(f'Foxglove server not started: {reason}')
            return
        self._error = ''
        if not s.enabled:
            return
        self._generation += 1
        gen = self._generation          # late callbacks of a stopped server are ignored
        handlers = ServerHandlers(
            get_parameters=self._protocol_get, set_parameters=self._protocol_set,
            subscriptions_changed=lambda n: self._on_subscriptions(gen, n),
            channel_subscribed=lambda topic: self._on_channel_subscribed(gen, topic),
            parameter_subscriptions_changed=lambda names: self._on_parameter_subscriptions(
                gen, names))
        latched = channels.latched(self._node)
        self._latched_topics = frozenset(latched)
        try:
            self._server = FoxgloveServer(s, channels.node_topics(self._node), handlers,
                                          channels.trigger_services(
                                              self._node, self._service_call),
                                          name=self._prefix,
                                          latched=latched)
        except ServerStartError as exc:
            self._error = str(exc)
            log.error(f'Foxglove server not started: {exc}; the simulation goes on')
            return
        log.info(f'Foxglove server on {self.url} ({len(self._server.topics)} channels, '
                 f'capabilities {", ".join(self._server.capabilities)}); open it in Foxglove '
                 f'with "Open connection" -> Foxglove WebSocket -> {self.url}')
        if not s.loopback:
            log.warn(NO_AUTH_WARNING.format(host=s.host, port=self._server.port) + (
                '; parameter and service access are enabled (foxglove_allow_remote_control)'
                if s.allow_remote_control else
                '; parameter and service access are off (set foxglove_allow_remote_control '
                'to allow them)'))

    def _stop(self) -> None:
        srv, self._server = self._server, None
        if srv is None:
            return
        if self._registered:
            self._registered = False
            try:
                self._node.remove_sink(srv)
            except (ValueError, KeyError, AttributeError):
                pass
        self._subscriptions = 0
        self._param_subs = frozenset()
        self._calls.suspend(True)
        try:
            srv.close()
        finally:
            self._calls.suspend(self._closed)

    def _sync_sink(self) -> None:
        """Executor thread: be a sink of the node only while some channel is subscribed."""
        srv = self._server
        want = srv is not None and self._subscriptions > 0 and not self._closed
        if want and not self._registered:
            self._node.add_sink(srv)
            self._registered = True
        elif not want and self._registered and srv is not None:
            self._node.remove_sink(srv)
            self._registered = False

    # -- SDK threads -> executor ---------------------------------------------------------------
    def _on_subscriptions(self, gen: int, count: int) -> None:
        if gen == self._generation:
            self._subscriptions = count
            self._calls.post(self._sync_sink)

    def _on_channel_subscribed(self, gen: int, topic: str) -> None:
        if gen == self._generation and topic in self._latched_topics:
            self._calls.post(lambda: self._send_latched(topic))

    def _on_parameter_subscriptions(self, gen: int, names: frozenset) -> None:
        if gen == self._generation:
            self._param_subs = names

    def _protocol_get(self, names: List[str]) -> List[foxglove.Parameter]:
        return self._calls.call(lambda: self._get(names), PARAMETER_TIMEOUT_S)

    def _protocol_set(self, params: List[foxglove.Parameter]) -> List[foxglove.Parameter]:
        try:
            return self._calls.call(lambda: self._set(params), PARAMETER_TIMEOUT_S)
        except (TimeoutError, RuntimeError) as exc:
            srv = self._server
            if srv is not None:
                srv.publish_error(f'setParameters not applied: {exc}')
            raise

    def _service_call(self, srv: Any) -> Callable[[bytes], bytes]:
        def call(payload: bytes) -> bytes:
            return self._calls.call(lambda: channels.call_service(srv, payload),
                                    SERVICE_TIMEOUT_S)
        return call

    # -- executor thread -----------------------------------------------------------------------
    def _send_latched(self, topic: str) -> None:
        """A new subscriber of a latched topic gets it now, stamped with the node's simulation
        time (as a DDS reader or rosbag2 receives a latched message when it joins), so the
        client's stream stays in time order."""
        self._sync_sink()
        srv = self._server
        if srv is not None:
            sim = getattr(self._node, 'simulator', None)
            srv.send_latched(topic, int(round(sim.t * 1e9)) if sim is not None else 0)

    def _get(self, names: List[str]) -> List[foxglove.Parameter]:
        node = self._node
        if not names:
            names = [fp.protocol_name(self._prefix, n)
                     for n in sorted(node.list_parameters([], 0).names)]
        out = []
        for name in names:
            rn = fp.ros_name(self._prefix, name)
            if rn is None or not node.has_parameter(rn):
                continue
            out.append(fp.to_foxglove(name, node.get_parameter(rn)))
        return out

    def _set(self, params: List[foxglove.Parameter]) -> List[foxglove.Parameter]:
        node = self._node
        srv = self._server
        mine, other = fp.split(self._prefix, params)
        for name in other:
            if srv is not None:
                srv.publish_error(f'setting {name} refused: not a parameter of {self._prefix}',
                                  status_id=f'set:{name}')
        answered = []
        for pname, rname, p in mine:
            try:
                declared = (node.get_parameter(rname).type_ if node.has_parameter(rname)
                            else Parameter.Type.NOT_SET)
                self._in_protocol_set = True
                result = node.set_parameters_atomically([fp.from_foxglove(rname, p, declared)])
            except ParameterNotDeclaredException as exc:      # as rclpy's ParameterService
                result = SetParametersResult(successful=False, reason=str(exc))
            except fp.ConversionError as exc:
                result = SetParametersResult(successful=False, reason=str(exc))
            finally:
                self._in_protocol_set = False
            if not result.successful and srv is not None:
                srv.publish_error(f'setting {pname} refused: {result.reason}',
                                  status_id=f'set:{pname}')
            if node.has_parameter(rname):
                answered.append(fp.to_foxglove(pname, node.get_parameter(rname)))
        return answered

    # -- parameters (participant of the node's one validation path) ---------------------------
    def prepare(self, changes: Dict[str, Parameter]) -> FoxgloveSettings:
        """Validate ``foxglove_*`` changes on a copy (ValueError with the reason).

        A new address is also test-bound, so a busy port is refused while the old server runs.
        """
        parameters.check_types(changes.values(), self._types)
        new = replace(self._settings, **{PARAMS[n][0]: p.value for n, p in changes.items()})
        reason = validate_settings(new)
        srv = self._server
        bound = (srv.settings.host, srv.port) if srv is not None else None
        if reason is None and new.enabled and (new.host, new.port) != bound:
            reason = probe_bind(new.host, new.port)
        if reason:
            raise ValueError(reason)
        return new

    def commit(self, new: FoxgloveSettings) -> None:
        """Restart the server with prepared settings (a failed start shows in status()).

        The restart runs as the executor's next callback, not inside this one: the change may
        have come through the protocol, and the SDK's stop() waits for the handler that is
        waiting for this very callback to return.
        """
        if new != self._settings or self._error:
            self._settings = new
            if self._restart_timer is not None:
                pass                        # a restart is pending; it takes the newest settings
            elif self._in_protocol_set:     # let the SDK send its answer to that client first
                self._restart_timer = self._node.create_timer(PROTOCOL_RESTART_DELAY_S,
                                                              self._restart)
            else:
                self._calls.post(self._restart)

    def _restart(self) -> None:
        timer, self._restart_timer = self._restart_timer, None
        if timer is not None:
            timer.cancel()
            self._node.destroy_timer(timer)
        if not self._closed:
            self._stop()
            self._start()

    def _push_parameter_values(self, params: List[Parameter]) -> None:
        """Changes made over DDS reach clients that subscribed to those parameters."""
        srv = self._server
        subs = self._param_subs
        if srv is None or not subs or self._in_protocol_set:
            return
        out = []
        for p in params:
            for name in (fp.protocol_name(self._prefix, p.name), p.name):
                if name in subs:
                    out.append(fp.to_foxglove(name, p))
        srv.publish_parameter_values(out)
