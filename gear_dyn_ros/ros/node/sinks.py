"""The one contract between the node and its in-process consumers (recorder, Foxglove server).

Why in-process: the node serialises each message once; DDS, the recorder and any other sink
get the very same bytes, and nothing competes with the node for them over DDS.
"""

from __future__ import annotations

from typing import Any, Protocol, Sequence, runtime_checkable


@runtime_checkable
class Sink(Protocol):
    """Receives every message the node emits, as the exact serialised CDR bytes.

    ``write_many`` gets the messages of one topic from one emission, in order; ``stamps_ns`` are
    simulation time [ns] (the log time of a recording).  ``qos`` is the publisher's
    ``rclpy.qos.QoSProfile``.  Parameter changes arrive the same way, as
    ``rcl_interfaces/msg/ParameterEvent`` messages on ``/parameter_events``.  A sink that raises
    is logged, removed and closed; the stream goes on.  ``close`` must be idempotent: the node
    calls it from ``destroy_node``.
    """

    def write_many(self, topic: str, type_name: str, qos: Any, datas: Sequence[bytes],
                   stamps_ns: Sequence[int]) -> None:
        ...

    def close(self) -> None:
        ...


# A sink may also offer ``wants(topic) -> bool`` (the Foxglove server does): the node then skips
# encoding the per-event messages of a topic nobody takes (SimNode._wanted).
