"""A copy of a recording with its whole time base shifted, as if the node had started earlier.

    shifted_copy('run.mcap', 'run_at_100s.mcap', 100.0)

Every builtin_interfaces/Time in every message (header stamps, /clock, /parameter_events),
the log and publish times, the float64 ``t`` column of every PointCloud2, the diagnostics'
``time`` values and the ground-truth record's sim time move by the offset; nothing else
changes.  Messages are decoded and re-encoded by rclpy and the file is written by the ``mcap``
library (independent of the package's recorder); a type without a wheel here (tf2_msgs) is
copied as it is.  Used by test_analyze_late_start.py and bench/bench_analyze_late_start.py.
"""

import numpy as np


def _shift_time(msg, off_ns):
    """Add ``off_ns`` to every builtin_interfaces/Time inside ``msg`` (recursively)."""
    for name, kind in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if kind == 'builtin_interfaces/Time':
            total = value.sec * 1_000_000_000 + value.nanosec + off_ns
            value.sec, value.nanosec = divmod(total, 1_000_000_000)
        elif kind.startswith('sequence<') and hasattr(value, '__iter__') and '/' in kind:
            for item in value:
                _shift_time(item, off_ns)
        elif '/' in kind and hasattr(value, 'get_fields_and_field_types'):
            _shift_time(value, off_ns)


def _shift_cloud_t(msg, offset):
    """The float64 ``t`` column of a PointCloud2, plus ``offset`` seconds."""
    from sensor_msgs.msg import PointField
    fields = {f.name: f for f in msg.fields}
    if 't' not in fields or fields['t'].datatype != PointField.FLOAT64 or not msg.width:
        return
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).copy()
    rows = raw.reshape(msg.height * msg.width, msg.point_step)
    col = rows[:, fields['t'].offset:fields['t'].offset + 8].copy().view('<f8')
    rows[:, fields['t'].offset:fields['t'].offset + 8] = (col + offset).view(np.uint8)
    msg.data = raw.tobytes()


def _shift_diagnostics(msg, offset):
    for status in msg.status:
        for kv in status.values:
            if kv.key == 'time':
                kv.value = repr(float(kv.value) + offset)


def shifted_copy(src, dst, offset):
    """``src`` with its whole time base moved ``offset`` seconds later, written to ``dst``."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    from rclpy.serialization import deserialize_message, serialize_message
    from gear_dyn_ros.ros.typed_reading import message_class
    off_ns = int(round(offset * 1e9))
    with open(src, 'rb') as f_in, open(dst, 'wb') as f_out:
        reader = make_reader(f_in)
        summary = reader.get_summary()
        writer = Writer(f_out)
        writer.start(profile=reader.get_header().profile, library='test shifted copy')
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in summary.schemas.items()}
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                    schema_ids[c.schema_id], dict(c.metadata))
                       for cid, c in summary.channels.items()}
        for record in reader.iter_metadata():
            data = dict(record.metadata)
            if 'written_at_sim_time_s' in data:
                data['written_at_sim_time_s'] = repr(float(data['written_at_sim_time_s'])
                                                     + offset)
            writer.add_metadata(record.name, data)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            data = message.data
            try:
                cls = message_class(schema.name)
            except Exception:  # noqa: B902 - a type without a wheel here (tf2_msgs): as is
                cls = None
            if cls is not None:
                msg = deserialize_message(data, cls)
                _shift_time(msg, off_ns)
                if schema.name == 'sensor_msgs/msg/PointCloud2':
                    _shift_cloud_t(msg, offset)
                elif schema.name == 'diagnostic_msgs/msg/DiagnosticArray':
                    _shift_diagnostics(msg, offset)
                data = serialize_message(msg)
            writer.add_message(channel_ids[channel.id], message.log_time + off_ns, data,
                               message.publish_time + off_ns, message.sequence)
        writer.finish()
