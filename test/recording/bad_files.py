"""The bad inputs of issue 9, made on demand, and a small good recording to mutate.

Each maker writes into a folder and returns the path the tools are given.  The ROS 1 and JSON
files are complete, valid MCAP files of another profile, written with the ``mcap`` package's own
writer, so only the encoding can make a tool refuse them.
"""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path
import random
from typing import Callable, Dict

from mcap.writer import Writer

from gear_dyn_ros import contract
from gear_dyn_ros.recording import schemas
from gear_dyn_ros.recording.writer import MAGIC, McapRecorder

FIXTURES = Path(__file__).resolve().parents[1] / 'fixtures'
FIXTURE = FIXTURES / 'periodic_omega1.mcap'


def _header_only() -> bytes:
    buf = io.BytesIO()
    w = Writer(buf)
    w.start(profile='ros2', library='bad_files')
    return buf.getvalue()                       # magic + header, nothing else


def _foreign(profile: str, schema_encoding: str, schema: bytes, encoding: str,
             payload: bytes) -> bytes:
    buf = io.BytesIO()
    w = Writer(buf)
    w.start(profile=profile, library='bad_files')
    sid = w.register_schema('std_msgs/String', schema_encoding, schema)
    for topic in (contract.resolve(contract.TOPICS['samples'][0]), '/chatter'):
        cid = w.register_channel(topic, encoding, sid)
        for i in range(5):
            w.add_message(cid, log_time=i * 1_000_000, data=payload, publish_time=i)
    w.finish()
    return buf.getvalue()


def ros1_file() -> bytes:
    """A complete ROS 1 profile file (ros1msg schema, ros1 message encoding)."""
    return _foreign('ros1', 'ros1msg', b'string data', 'ros1',
                    (5).to_bytes(4, 'little') + b'hello')


def json_file() -> bytes:
    """A complete JSON-encoded file (jsonschema, json messages)."""
    return _foreign('', 'jsonschema', b'{"type": "object"}', 'json', b'{"data": "hello"}')


def truncated_recording() -> bytes:
    """A recording of many small chunks cut at two thirds (as by SIGKILL: no summary)."""
    data = small_recording(30)
    return data[:len(data) * 2 // 3]


def _write(name: str, data: bytes) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        path = folder / name
        path.write_bytes(data() if callable(data) else data)
        return path
    return make


def _missing(folder: Path) -> Path:
    return folder / 'missing.mcap'


def _directory(folder: Path) -> Path:
    path = folder / 'a_folder.mcap'
    path.mkdir()
    (path / 'inside.txt').write_text('keep me')
    return path


BAD_FILES: Dict[str, Callable[[Path], Path]] = {
    'empty': _write('empty.mcap', b''),
    'random': _write('random.mcap', random.Random(9).randbytes(4096)),
    'header_only': _write('header_only.mcap', _header_only),
    'magic_only': _write('magic_only.mcap', MAGIC),
    'truncated': _write('truncated.mcap', truncated_recording),
    'missing': _missing,
    'directory': _directory,
    'ros1': _write('ros1.mcap', ros1_file),
    'json': _write('json.mcap', json_file),
}


def fingerprint(path: Path) -> str:
    """What 'input untouched' compares: content hash, size and mtime (or the listing)."""
    if not os.path.lexists(path):
        return 'absent'
    if path.is_dir():
        return repr(sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns)
                           for p in path.iterdir()))
    st = path.stat()
    return f'{hashlib.sha256(path.read_bytes()).hexdigest()} {st.st_size} {st.st_mtime_ns}'


def small_recording(steps: int = 6) -> bytes:
    """A complete recording of our own writer (zstd chunks of ~4 KB, parameter events,
    metadata): small enough that a fuzz example runs in milliseconds."""
    from recording_fake_source import make_messages
    from rclpy.serialization import serialize_message
    buf = io.BytesIO()
    rec = McapRecorder(buf, chunk_size=4096, fsync=False)
    rec.add_metadata(contract.PARAMETERS_RECORD, {'omega_h': '1.0', 'sample_rate': '8192.0'})
    for step in range(steps):
        for key, msg in make_messages(step):
            topic, type_name, qos = contract.TOPICS[key]
            rec.write(contract.resolve(topic), type_name, schemas.qos_from_tuple(qos),
                      serialize_message(msg), step * 1_000_000)
        if step == steps // 2:
            rec.write(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                      schemas.Qos(depth=1000), parameter_event(step * 1_000_000), step * 1_000_000)
    rec.close()
    return buf.getvalue()


def parameter_event(t_ns: int, value: float = 1.6) -> bytes:
    """ParameterEvent CDR (rclpy's serialisation) changing omega_h of /gear_dyn."""
    from builtin_interfaces.msg import Time
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    msg = ParameterEvent(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                         node='/' + contract.NODE_NAME,
                         changed_parameters=[Parameter('omega_h', value=value)
                                             .to_parameter_msg()])
    return serialize_message(msg)
