"""One running Foxglove WebSocket server (foxglove-sdk) that is a :class:`Sink` of the node.

Why a sink: the node serialises every message once; the server forwards those very CDR bytes
(``cdr`` encoding, the recorder's ``ros2msg`` schema text), stamped with simulation time, and
sends the ``/clock`` stamps as the server time (Time capability).  The SDK reports which
channels a client subscribed to (``Channel.has_sinks``), so a topic nobody watches costs one
dictionary lookup and one call per emission; the bridge even keeps the server out of the
node's sink list while nothing at all is subscribed.

Everything the SDK calls back (subscriptions, parameters, service calls) arrives on the SDK's
own threads; this class only forwards it to the callables it was given, which decide how to
reach the node safely (see bridge.py).
"""

from __future__ import annotations

from dataclasses import dataclass
import threading
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import foxglove
from foxglove import Channel, Context, MessageSchema, Schema, Service, ServiceSchema
from foxglove.websocket import Capability, StatusLevel

from ... import contract
from ...recording import schemas
from .settings import bind_error, FoxgloveSettings

ENCODING = schemas.MESSAGE_ENCODING       # 'cdr'
SCHEMA_ENCODING = schemas.SCHEMA_ENCODING  # 'ros2msg'
CLOCK_TOPIC = '/clock'

GetParams = Callable[[List[str]], List[foxglove.Parameter]]
SetParams = Callable[[List[foxglove.Parameter]], List[foxglove.Parameter]]
ServiceCall = Callable[[bytes], bytes]


class ServerStartError(RuntimeError):
    """The server could not bind; the message says why in words a user can act on."""


@dataclass(frozen=True)
class ServiceSpec:
    """A ROS service offered through the Services capability (cdr request and response)."""

    name: str               # absolute ROS name, e.g. /gear_dyn/start_recording
    type_name: str          # pkg/srv/Type
    call: ServiceCall       # request CDR -> response CDR (raises on failure)


@dataclass
class ServerHandlers:
    """What the server asks of its owner; every callable runs on an SDK thread."""

    get_parameters: Optional[GetParams] = None
    set_parameters: Optional[SetParams] = None
    subscriptions_changed: Callable[[int], None] = lambda count: None
    channel_subscribed: Callable[[str], None] = lambda topic: None
    parameter_subscriptions_changed: Callable[[frozenset], None] = lambda names: None


def service_definitions(type_name: str) -> Tuple[str, str]:
    """(request, response) ``ros2msg`` texts of an installed ``pkg/srv/Type``."""
    import os
    pkg, kind, name = schemas.split_type_name(type_name)
    path = os.path.join(schemas._share_dir(pkg), 'srv', name + '.srv')
    with open(path, 'rb') as f:
        text = f.read().decode('utf-8')
    lines = text.split('\n')
    cut = next(i for i, line in enumerate(lines) if line.strip() == '---')
    return '\n'.join(lines[:cut]).strip('\n'), '\n'.join(lines[cut + 1:]).strip('\n')


def _service(spec: ServiceSpec) -> Service:
    request, response = service_definitions(spec.type_name)
    pkg, _, name = schemas.split_type_name(spec.type_name)

    def schema(suffix: str, text: str) -> MessageSchema:
        return MessageSchema(encoding=ENCODING, schema=Schema(
            name=f'{pkg}/srv/{name}_{suffix}', encoding=SCHEMA_ENCODING,
            data=text.encode('utf-8')))

    def handler(req: Any) -> bytes:
        return spec.call(bytes(req.payload))

    return Service(spec.name, schema=ServiceSchema(
        name=f'{pkg}/srv/{name}', request=schema('Request', request),
        response=schema('Response', response)), handler=handler)


class _Listener:
    """foxglove.websocket.ServerListener: counts subscriptions, forwards parameter requests."""

    def __init__(self, handlers: ServerHandlers, report: Callable[[str], None]) -> None:
        self._h = handlers
        self._report = report
        self._lock = threading.Lock()
        self._subs: set = set()          # (client id, channel id)
        self._param_names: frozenset = frozenset()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._subs.add((client.id, channel.id))
            n = len(self._subs)
        self._h.channel_subscribed(channel.topic)
        self._h.subscriptions_changed(n)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._subs.discard((client.id, channel.id))
            n = len(self._subs)
        self._h.subscriptions_changed(n)

    def on_get_parameters(self, client: Any, param_names: List[str],
                          request_id: Optional[str] = None) -> List[foxglove.Parameter]:
        if self._h.get_parameters is None:
            return []
        try:
            return self._h.get_parameters(list(param_names))
        except Exception as exc:  # noqa: BLE001 - the SDK thread must not die
            self._report(f'getParameters failed: {exc}')
            return []

    def on_set_parameters(self, client: Any, parameters: List[foxglove.Parameter],
                          request_id: Optional[str] = None) -> List[foxglove.Parameter]:
        if self._h.set_parameters is None:
            return []
        try:
            return self._h.set_parameters(list(parameters))
        except Exception as exc:  # noqa: BLE001
            self._report(f'setParameters failed: {exc}')
            return []

    def on_parameters_subscribe(self, param_names: List[str]) -> None:
        with self._lock:
            self._param_names = self._param_names | frozenset(param_names)
            names = self._param_names
        self._h.parameter_subscriptions_changed(names)

    def on_parameters_unsubscribe(self, param_names: List[str]) -> None:
        with self._lock:
            self._param_names = self._param_names - frozenset(param_names)
            names = self._param_names
        self._h.parameter_subscriptions_changed(names)


class FoxgloveServer:
    """A started SDK server with one channel per node topic; ``write_many``/``close`` = Sink."""

    def __init__(self, settings: FoxgloveSettings, topics: Sequence[Tuple[str, str]],
                 handlers: ServerHandlers, services: Sequence[ServiceSpec] = (),
                 name: str = contract.NODE_NAME,
                 latched: Optional[Dict[str, Tuple[bytes, int]]] = None) -> None:
        """``latched``: topic -> (CDR, stamp) for :meth:`send_latched`; the node's own writes of
        those topics are not wanted (each subscription gets its copy instead)."""
        self.settings = settings
        self._latched = dict(latched or {})
        self._context = Context()
        self._channels: Dict[str, Channel] = {}
        for topic, type_name in topics:
            if topic in self._channels:
                continue
            self._channels[topic] = Channel(
                topic, message_encoding=ENCODING, context=self._context,
                schema=Schema(name=schemas.normalize_type_name(type_name),
                              encoding=SCHEMA_ENCODING,
                              data=schemas.message_definition(type_name).encode('utf-8')))
        self._bases = {t: c.base for t, c in self._channels.items()}
        caps = [Capability.Time]
        if settings.parameters_on:
            caps.append(Capability.Parameters)
        else:
            handlers.get_parameters = handlers.set_parameters = None
        sdk_services = [_service(s) for s in services] if settings.services_on else []
        if sdk_services:
            caps.append(Capability.Services)
        self._listener = _Listener(handlers, self.publish_error)
        try:
            self._server = foxglove.start_server(
                name=name, host=settings.host, port=settings.port, capabilities=caps,
                server_listener=self._listener, context=self._context,
                supported_encodings=[ENCODING] if sdk_services else None,
                services=sdk_services or None)
        except (RuntimeError, OSError, OverflowError, ValueError) as exc:
            for ch in self._channels.values():
                ch.close()
            raise ServerStartError(bind_error(settings.host, settings.port, exc)) from exc
        self.capabilities = tuple(c.name for c in caps)
        self.services = tuple(s.name for s in services) if sdk_services else ()
        self._closed = False
        self.messages_sent = 0

    @property
    def port(self) -> int:
        """The bound port (the OS's choice when settings.port was 0... never 0 here)."""
        return self._server.port

    @property
    def topics(self) -> Tuple[str, ...]:
        return tuple(self._channels)

    def subscribed(self, topic: str) -> bool:
        base = self._bases.get(topic)
        return base is not None and base.has_sinks()

    def wants(self, topic: str) -> bool:
        """Optional sink method: is anyone subscribed (the node then skips encoding events)?"""
        if topic == CLOCK_TOPIC:
            return True                          # the server time comes from /clock
        if topic in self._latched:
            return False                         # sent per subscription (send_latched)
        base = self._bases.get(topic)
        return base is not None and base.has_sinks()

    # -- Sink protocol ------------------------------------------------------------------------
    def write_many(self, topic: str, type_name: str, qos: Any, datas: Sequence[bytes],
                   stamps_ns: Sequence[int]) -> None:
        if self._closed:
            return
        if topic == CLOCK_TOPIC and len(stamps_ns):
            self._server.broadcast_time(int(stamps_ns[-1]))
        if topic in self._latched and len(datas):
            self._latched[topic] = (bytes(datas[-1]), int(stamps_ns[-1]))
        base = self._bases.get(topic)
        if base is None or not base.has_sinks():
            return
        log = base.log
        for data, stamp in zip(datas, stamps_ns):
            log(data if type(data) is bytes else bytes(data), int(stamp))
        self.messages_sent += len(datas)

    def send_latched(self, topic: str, log_time_ns: int) -> None:
        """Log the latched message of ``topic`` (what a transient-local DDS reader gets at
        once), stamped ``log_time_ns``: call it when a client has subscribed.  The SDK can only
        log to every subscriber of a channel, so earlier subscribers get the unchanged message
        again."""
        latched = self._latched.get(topic)
        base = self._bases.get(topic)
        if latched is not None and base is not None and not self._closed:
            base.log(latched[0], max(int(log_time_ns), latched[1]))
            self.messages_sent += 1

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._server.stop()
        for ch in self._channels.values():
            ch.close()

    # -- to the clients ------------------------------------------------------------------------
    def publish_parameter_values(self, params: List[foxglove.Parameter]) -> None:
        if not self._closed and params:
            self._server.publish_parameter_values(params)

    def publish_error(self, message: str, status_id: Optional[str] = None) -> None:
        if not self._closed:
            self._server.publish_status(message, StatusLevel.Error, status_id)

    def publish_warning(self, message: str, status_id: Optional[str] = None) -> None:
        if not self._closed:
            self._server.publish_status(message, StatusLevel.Warning, status_id)
