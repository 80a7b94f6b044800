"""A corpus file read without the package: mcap's reader and mcap-ros2-support's decoder,
PointCloud2 fields unpacked with numpy from the message's own field table."""

import json
from typing import Any, Dict, List, Tuple

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np

# sensor_msgs/PointField datatypes
_DTYPES = {1: 'i1', 2: 'u1', 3: 'i2', 4: 'u2', 5: 'i4', 6: 'u4', 7: 'f4', 8: 'f8'}


def cloud_columns(msg: Any) -> Dict[str, np.ndarray]:
    dtype = np.dtype({'names': [f.name for f in msg.fields],
                      'formats': ['<' + _DTYPES[f.datatype] for f in msg.fields],
                      'offsets': [f.offset for f in msg.fields], 'itemsize': msg.point_step})
    rec = np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width * msg.height)
    return {n: rec[n].astype(np.float64) for n in dtype.names}


def read(path: str) -> Tuple[Dict[str, Dict[str, str]], Dict[str, Dict[str, np.ndarray]],
                             List[Tuple[int, Dict[str, float]]]]:
    """(metadata records, topic -> concatenated cloud columns, [(stamp ns, changes)])."""
    clouds: Dict[str, List[Dict[str, np.ndarray]]] = {}
    changes = []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for _, channel, message, msg in reader.iter_decoded_messages():
            if channel.topic == '/parameter_events':
                values = {}
                for p in msg.changed_parameters:
                    v = p.value
                    values[p.name] = {1: v.bool_value, 2: v.integer_value,
                                      3: v.double_value}.get(v.type)
                changes.append((message.log_time, values))
            elif channel.schema_id and hasattr(msg, 'point_step'):
                clouds.setdefault(channel.topic, []).append(cloud_columns(msg))
    joined = {t: {k: np.concatenate([c[k] for c in parts]) for k in parts[0]}
              for t, parts in clouds.items()}
    return meta, joined, changes


def labels(meta: Dict[str, Dict[str, str]]) -> Dict[str, Any]:
    return json.loads(meta['gear_dyn_ground_truth']['labels'])
