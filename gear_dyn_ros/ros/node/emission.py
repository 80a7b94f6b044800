"""The node's one exit: every message is published once and the same bytes go to every sink.

Why one place: DDS, the in-process recorder and the Foxglove server must see the very same
serialised bytes, counted once (``/diagnostics`` reports ``messages_<key>``), and a sink that
raises must be dropped without stopping the stream.  This part owns the publishers, their
(topic, type, QoS) metadata, the registered sinks and the per-topic message counts; the other
parts hand it bytes and never touch a publisher themselves.
"""

from __future__ import annotations

from typing import Any, Dict, List, Sequence, Tuple

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ... import contract
from .. import qos_overrides
from ..encoders import frames
from ..typed_reading import message_class, qos_profile
from .sinks import Sink


# Derived topics whose publisher is created here (~/spectrum's is made by its own module).
EMITTED_DERIVED = ('vibration_levels',)


class Emission:
    """Publishers of ``contract.TOPICS`` (created in that order), the sinks and the totals."""

    def __init__(self, node: Node) -> None:
        self._log = node.get_logger()
        self._node = node
        self._sinks: Tuple[Sink, ...] = ()
        self._pubs: Dict[str, Any] = {}
        self._meta: Dict[str, tuple] = {}
        self._messages: Dict[str, int] = {}
        for key, (topic, type_name, spec) in contract.TOPICS.items():
            pub = node.create_publisher(
                message_class(type_name), topic, qos_profile(spec),
                qos_overriding_options=qos_overrides.options())
            self.add(key, pub, (pub.topic_name, type_name, pub.qos_profile))
        for key in EMITTED_DERIVED:
            topic, type_name, spec = contract.DERIVED_TOPICS[key]
            pub = node.create_publisher(
                message_class(type_name), topic, qos_profile(spec),
                qos_overriding_options=qos_overrides.options())
            self.add(key, pub, (pub.topic_name, type_name, pub.qos_profile))
        self._tf_data = b''
        self._tf_qos = qos_profile(contract.TF_STATIC_QOS)
        self._tf_pub = None
        # Where /tf_static goes after the command line's remaps (a sink records it there).
        self.tf_topic = node.resolve_topic_name(contract.TF_STATIC)

    def add(self, key: str, publisher: Any, meta: tuple) -> None:
        """A publisher another part created (``~/spectrum``), emitted and counted like ours."""
        self._pubs[key] = publisher
        self._meta[key] = meta
        self._messages[key] = 0

    def latch_tf_static(self, data: bytes) -> None:
        """/tf_static: to DDS when tf2_msgs imports, and to every sink when it is added."""
        self._tf_data = data
        if frames.tf2_msgs_available():
            self._tf_pub = self._node.create_publisher(
                message_class(contract.TF_MESSAGE_TYPE), contract.TF_STATIC, self._tf_qos)
            self._tf_pub.publish(data)
            self.tf_topic = self._tf_pub.topic_name

    # -- sinks --------------------------------------------------------------------------------
    def add_sink(self, sink: Sink) -> None:
        """``sink.write_many(topic, type_name, qos, datas, stamps_ns)`` gets every message.

        It gets /tf_static first, as rosbag2 records a latched topic when it starts.
        """
        self._sinks = self._sinks + (sink,)
        if getattr(sink, 'wants', None) is None or sink.wants(self.tf_topic):
            try:
                sink.write_many(self.tf_topic, contract.TF_MESSAGE_TYPE, self._tf_qos,
                                (self._tf_data,), (0,))
            except Exception as exc:  # noqa: BLE001 - a broken sink must not stop streaming
                self._log.error(f'sink {sink!r} failed on /tf_static: {exc!r}; removed')
                self.remove_sink(sink)
                _close_quietly(sink)

    def remove_sink(self, sink: Sink) -> None:
        self._sinks = tuple(s for s in self._sinks if s is not sink)

    def close(self) -> None:
        """Remove and close every sink (``destroy_node``)."""
        for sink in self._sinks:
            self.remove_sink(sink)
            _close_quietly(sink)

    @property
    def has_sinks(self) -> bool:
        return bool(self._sinks)

    # -- what the node tells its users ------------------------------------------------------
    def publisher_qos(self, key: str) -> QoSProfile:
        return self._meta[key][2]

    def topic_name(self, key: str) -> str:
        """Absolute name of a contract.TOPICS key as its publisher resolved it (the command
        line's remaps, node name and namespace applied): what DDS carries and sinks record."""
        return self._meta[key][0]

    @property
    def message_totals(self) -> Dict[str, int]:
        """Messages sent so far per topic key (what /diagnostics reports as messages_<key>)."""
        return dict(self._messages)

    @property
    def tf_static_data(self) -> bytes:
        """The /tf_static TFMessage CDR the sinks get."""
        return self._tf_data

    def subscriber_counts(self) -> List[int]:
        """DDS subscriptions per publisher (the console status line)."""
        return [pub.get_subscription_count() for pub in self._pubs.values()]

    # -- emission -----------------------------------------------------------------------------
    def emit(self, key: str, data: bytes, stamp_ns: int) -> None:
        """The one exit of every message: publish the bytes, then the same bytes to sinks."""
        self._pubs[key].publish(data)
        self._messages[key] += 1
        if self._sinks:
            self._to_sinks(key, (data,), (stamp_ns,))

    def wanted(self, key: str) -> bool:
        """Anyone to send ``key`` to?  (Skips encoding what nobody takes.)"""
        if self._pubs[key].get_subscription_count() > 0:
            return True
        topic = self._meta[key][0]      # a sink may say it does not want a topic right now
        return any(getattr(s, 'wants', None) is None or s.wants(topic) for s in self._sinks)

    def emit_many(self, key: str, datas: Sequence[bytes], stamps_ns: np.ndarray) -> None:
        publish = self._pubs[key].publish
        for data in datas:
            publish(data)
        self._messages[key] += len(datas)
        if self._sinks:
            self._to_sinks(key, datas, stamps_ns.tolist())

    def _to_sinks(self, key: str, datas: Sequence[bytes], stamps: Sequence[int]) -> None:
        self.write_sinks(*self._meta[key], datas, stamps)

    def write_sinks(self, topic: str, type_name: str, qos: QoSProfile,
                    datas: Sequence[bytes], stamps: Sequence[int]) -> None:
        """To the sinks only (what DDS gets elsewhere, e.g. /parameter_events from rclpy)."""
        for sink in self._sinks:
            try:
                sink.write_many(topic, type_name, qos, datas, stamps)
            except Exception as exc:  # noqa: BLE001 - a broken sink must not stop streaming
                self._log.error(f'sink {sink!r} failed on {topic}: {exc!r}; removed')
                self.remove_sink(sink)
                _close_quietly(sink)


def _close_quietly(sink: Sink) -> None:
    try:
        sink.close()
    except Exception:  # noqa: BLE001 - a broken sink is already being dropped
        pass
