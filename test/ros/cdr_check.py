"""Our CDR bytes against ``rclpy.serialization`` (shared by the encoder tests).

rmw_fastrtps leaves CDR padding bytes uninitialised, so "equal bytes" is checked as: every
byte equal except bytes that the deserializer ignores (proved by overwriting all of them in
rclpy's bytes with 0x00 and with 0xff and reading back the same message), our padding is
zero, and ``deserialize_message`` of our bytes gives the reference message.
"""

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message


def assert_same_encoding(ours: bytes, ref_msg) -> None:
    ref = serialize_message(ref_msg)
    assert len(ours) == len(ref)
    a = np.frombuffer(ours, dtype=np.uint8)
    b = np.frombuffer(ref, dtype=np.uint8).copy()
    diff = np.flatnonzero(a != b)
    assert np.all(a[diff] == 0), 'our padding must be zero'
    for fill in (0x00, 0xff):
        probe = b.copy()
        probe[diff] = fill
        assert deserialize_message(probe.tobytes(), type(ref_msg)) == ref_msg, \
            f'bytes {diff[:10]} differ and are not padding'
    assert deserialize_message(ours, type(ref_msg)) == ref_msg


# -- exactness against an independent serializer (rosbags) -----------------------------------
_STORE = None


def rosbags_store():
    """rosbags' Jazzy type store, plus the Trigger service halves (rosbags has no srv types)."""
    global _STORE
    if _STORE is None:
        from rosbags.typesys import get_types_from_msg, get_typestore, Stores
        store = get_typestore(Stores.ROS2_JAZZY)
        store.register(get_types_from_msg('bool success\nstring message',
                                          'std_srvs/msg/Trigger_Response'))
        _STORE = store
    return _STORE


def assert_exact_cdr(payload: bytes, type_name: str) -> None:
    """``payload`` is CDR of ``type_name`` with every padding byte zero and nothing after the
    last field: rosbags decodes it and re-serialises the decoded message (rosbags writes zero
    padding and the exact length) to the very same bytes."""
    store = rosbags_store()
    name = type_name.replace('/srv/', '/msg/')
    msg = store.deserialize_cdr(payload, name)
    again = store.serialize_cdr(msg, name)
    if again != payload:
        a = np.frombuffer(payload[:len(again)], dtype=np.uint8)
        b = np.frombuffer(again[:len(payload)], dtype=np.uint8)
        diff = np.flatnonzero(a != b)
        raise AssertionError(f'{type_name}: {len(payload)} bytes, exact length {len(again)}; '
                             f'bytes differ at {diff[:10].tolist()} '
                             f'(ours {a[diff[:10]].tolist()})')
