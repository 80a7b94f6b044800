"""rcl_interfaces/msg/ParameterEvent CDR, written by the node for its sinks.

Why the node writes these bytes itself: the recorder and the Foxglove server get every accepted
parameter change as the same kind of bytes as every other message (zero padding, exact length),
see :func:`encode_parameter_event`.
"""

from __future__ import annotations

from typing import Sequence, Tuple

from .cdr import ENCAPSULATION, Layout, NS


# -- rcl_interfaces/msg/ParameterEvent ----------------------------------------------------
# ParameterValue.type codes (rcl_interfaces/msg/ParameterType).
P_NOT_SET, P_BOOL, P_INTEGER, P_DOUBLE, P_STRING = 0, 1, 2, 3, 4
P_BYTE_ARRAY, P_BOOL_ARRAY, P_INTEGER_ARRAY, P_DOUBLE_ARRAY, P_STRING_ARRAY = 5, 6, 7, 8, 9


def _parameter(layout: Layout, name: str, type_code: int, value) -> None:
    """One rcl_interfaces/msg/Parameter: name, then every ParameterValue field in order."""
    layout.string(name)
    layout.u8(type_code)
    layout.u8(1 if (type_code == P_BOOL and value) else 0)
    layout.i64(int(value) if type_code == P_INTEGER else 0)
    layout.f64(float(value) if type_code == P_DOUBLE else 0.0)
    layout.string(str(value) if type_code == P_STRING else '')
    layout.seq_u8(list(value) if type_code == P_BYTE_ARRAY else [])
    layout.seq_u8([bool(v) for v in value] if type_code == P_BOOL_ARRAY else [])
    layout.seq_i64([int(v) for v in value] if type_code == P_INTEGER_ARRAY else [])
    layout.seq_f64([float(v) for v in value] if type_code == P_DOUBLE_ARRAY else [])
    layout.strings([str(v) for v in value] if type_code == P_STRING_ARRAY else [])


def encode_parameter_event(stamp_ns: int, node: str,
                           new: Sequence[Tuple[str, int, object]] = (),
                           changed: Sequence[Tuple[str, int, object]] = (),
                           deleted: Sequence[Tuple[str, int, object]] = ()) -> bytes:
    """ParameterEvent CDR from ``(name, ParameterType code, value)`` triples.

    Why not rclpy's serializer: it returns a buffer with padding and trailing bytes left
    uninitialised (different on every run, 108 bytes where DDS sends 100), which strict readers
    such as rosbags reject.  Here padding is zero and the length exact, so identical events give
    identical bytes, equal to what rmw_fastrtps puts on the wire.
    """
    layout = Layout()
    layout.i32(stamp_ns // NS)
    layout.u32(stamp_ns % NS)
    layout.string(node)
    for group in (new, changed, deleted):
        layout.u32(len(group))
        for name, type_code, value in group:
            _parameter(layout, name, int(type_code), value)
    return ENCAPSULATION + bytes(layout.buf)
