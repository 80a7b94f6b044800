"""One corpus run's compact MCAP on a memory stream: its channels, /clock, parameter events.

The topics a ``record_topics = compact`` recording of the node holds (record.py says which
and why the bytes are deterministic); the messages the replicates of a condition share
(/clock, ~/events, ~/poincare) are encoded once and written to each replicate's file.
"""

from __future__ import annotations

import io
import math
from typing import Any, Dict, List, Tuple

import numpy as np

from .. import contract
from ..model import GearParams
from ..recording.writer import McapRecorder
from ..ros.encoders import cloud, frames, messages
from ..ros.encoders.parameter_event import (encode_parameter_event, P_BOOL, P_DOUBLE,
                                            P_DOUBLE_ARRAY, P_INTEGER, P_STRING)
from ..ros.settings import NodeSettings

PC2 = contract.POINTCLOUD2
NODE = contract.NODE
CHUNK_BYTES = 1 << 20


def _type_code(value: Any) -> Tuple[int, Any]:
    if isinstance(value, bool):
        return P_BOOL, value
    if isinstance(value, int):
        return P_INTEGER, value
    if isinstance(value, float):
        return P_DOUBLE, value
    if isinstance(value, (list, tuple)):
        return P_DOUBLE_ARRAY, [float(v) for v in value]
    return P_STRING, str(value)


def _qos(spec: Tuple[Any, ...]) -> Any:
    from ..recording import schemas
    return schemas.qos_from_tuple(spec)


class RunWriter:
    """The run's topics into one McapRecorder on a memory stream."""

    def __init__(self, settings: NodeSettings, daq_names: Tuple[str, ...],
                 params: GearParams) -> None:
        self.stream = io.BytesIO()
        self.rec = McapRecorder(self.stream, compression='zstd', flush_interval=1e9,
                                chunk_size=CHUNK_BYTES, fsync=False, parameter_node=NODE)
        pair, _, _ = frames.frame_names('')
        self.enc = {'daq': cloud.CloudEncoder(pair, cloud.daq_layout(daq_names)),
                    'events': cloud.CloudEncoder(pair, cloud.EVENT_LAYOUT),
                    'poincare': cloud.CloudEncoder(pair, cloud.POINCARE_LAYOUT)}
        self.clock = messages.ClockEncoder()
        self.clock_rate = settings.clock_rate
        self.next_tick = 0
        self.topics = {k: contract.absolute(k) for k in ('daq', 'events', 'poincare')}
        rec = self.rec
        for key in ('daq', 'events', 'poincare', 'clock'):
            topic, type_name, qos = contract.TOPICS[key]
            rec.add_channel(contract.absolute(key), type_name, _qos(qos))
        rec.add_channel(contract.TF_STATIC, contract.TF_MESSAGE_TYPE,
                        _qos(contract.TF_STATIC_QOS))
        rec.add_channel(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE, None)
        rec.write(contract.TF_STATIC, contract.TF_MESSAGE_TYPE, None,
                  frames.encode_tf_message(frames.static_transforms(params, '')), 0)

    def clock_ticks(self, t_end: float) -> Tuple[List[bytes], List[int], int]:
        """The /clock messages up to t_end not yet written: (payloads, stamps, next tick)."""
        k_end = math.floor(t_end * self.clock_rate + 1e-9)
        if k_end < self.next_tick:
            return [], [], self.next_tick
        ks = np.arange(self.next_tick, k_end + 1, dtype=np.int64)
        stamps = np.rint(ks * (1e9 / self.clock_rate)).astype(np.int64)
        return self.clock.encode(stamps), stamps.tolist(), k_end + 1

    def write_clock(self, payloads: List[bytes], stamps: List[int], next_tick: int) -> None:
        """Write :meth:`clock_ticks`'s messages (made once for all replicates)."""
        if stamps:
            self.rec.write_many(contract.absolute('clock'), 'rosgraph_msgs/msg/Clock', None,
                                payloads, stamps)
        self.next_tick = next_tick

    def encoded(self, key: str, stamp: int, cols: Dict[str, np.ndarray]) -> bytes:
        return self.enc[key].encode(stamp, cols)

    def raw(self, key: str, stamp: int, data: bytes) -> None:
        self.rec.write(self.topics[key], PC2, None, data, stamp)

    def cloud(self, key: str, stamp: int, cols: Dict[str, np.ndarray]) -> None:
        self.raw(key, stamp, self.encoded(key, stamp, cols))

    def changes(self, stamp: int, changes: Dict[str, Any]) -> None:
        triples = [(n, *_type_code(v)) for n, v in sorted(changes.items())]
        self.rec.write(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE, None,
                       encode_parameter_event(stamp, NODE, changed=triples), stamp)
