"""What a node offers to Foxglove: one channel per topic it publishes, one service per Trigger.

``/tf_static`` is a channel too, latched: every new subscriber gets the transforms at once.

Why a module of its own: the channel list is the node's topic contract seen from the protocol
(the same topics the recorder declares), independent of how the server lives and of how
parameters are answered.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List, Tuple

from rclpy.serialization import deserialize_message

from ... import contract
from ..encoders import objects
from .server import ServiceSpec

TRIGGER_TYPE = 'std_srvs/srv/Trigger'


def type_name_of(cls: Any) -> str:
    """Generated message or service class -> 'pkg/msg/Type' ('pkg/srv/Type')."""
    parts = cls.__module__.split('.')
    return f'{parts[0]}/{parts[1]}/{cls.__name__}'


def node_topics(node: Any) -> List[Tuple[str, str]]:
    """Every topic the node publishes (as the recorder declares them), /rosout aside."""
    out: Dict[str, str] = {}
    for pub in list(node.publishers):
        if pub.topic_name != '/rosout':
            out.setdefault(pub.topic_name, type_name_of(pub.msg_type))
    for topic, type_name, _ in contract.TOPICS.values():
        out.setdefault(contract.resolve(topic, node.get_name(), node.get_namespace()),
                       type_name)
    for topic in latched(node):
        out.setdefault(topic, contract.TF_MESSAGE_TYPE)
    return sorted(out.items())


def latched(node: Any) -> Dict[str, Tuple[bytes, int]]:
    """Topics a new subscriber gets at once, as from a transient-local DDS publisher.

    ``/tf_static`` (the node's ``tf_static_data``, stamp 0 as in its recordings): without a
    tf2_msgs wheel the node has no DDS publisher of it, so it is not among ``node.publishers``.
    """
    data = getattr(node, 'tf_static_data', None)
    return {contract.TF_STATIC: (bytes(data), 0)} if data else {}


def trigger_services(node: Any, call_for: Callable[[Any], Callable[[bytes], bytes]]
                     ) -> List[ServiceSpec]:
    """The node's std_srvs/Trigger services; ``call_for(srv)`` makes each one's handler."""
    specs = []
    for srv in list(node.services):
        if type_name_of(srv.srv_type) != TRIGGER_TYPE:
            continue
        name = node.resolve_service_name(srv.srv_name)     # '~/x' -> '/gear_dyn/x'
        specs.append(ServiceSpec(name, TRIGGER_TYPE, call_for(srv)))
    return sorted(specs, key=lambda s: s.name)


def call_service(srv: Any, payload: bytes) -> bytes:
    """Executor thread: run one service callback on a CDR request, return the response CDR."""
    cls = srv.srv_type
    request = deserialize_message(payload, cls.Request) if payload else cls.Request()
    response = srv.callback(request, cls.Response())
    return objects.serialize(response)      # zero padding, exact length
