"""RunReader: numpy arrays and decoded messages from a recorded run (any ros2-profile MCAP).

Why three layers: :class:`~.mcap_file.McapFile` (the MCAP container: checks, indexes, messages
in log-time order), this module (what gear_dyn's topics are and which decoder each needs) and
:mod:`.arrays` (how each recorded layout becomes the numpy views).  The node's PointCloud2
streams decode through :mod:`.cloud_decode`; older files' JointTrajectory, PointStamped and
DiagnosticArray streams through the fixed-layout fast paths of :mod:`.fast_cdr`; anything
irregular and every other type through :mod:`.cdr` with the schema stored in the file, so
reading needs neither rclpy nor the message packages.  Every failure on a bad file is a
:class:`McapReadError` with one line that says what is wrong.
"""

from __future__ import annotations

import json
import struct
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from . import arrays, cdr, cloud_decode, fast_cdr, schemas
from .arrays import DaqArrays, EventArrays, PoincareArrays, SampleArrays
from .errors import CdrError, CloudDecodeError, McapReadError, SchemaError
from .mcap_file import McapFile
from .. import contract

SAMPLES_TOPIC = contract.resolve(contract.TOPICS['samples'][0])
POINCARE_TOPIC = contract.resolve(contract.TOPICS['poincare'][0])
EVENTS_TOPIC = contract.resolve(contract.TOPICS['events'][0])
DAQ_TOPIC = contract.resolve(contract.TOPICS['daq'][0])
OLD_DAQ_TOPICS = {contract.resolve(k): v for k, v in contract.OLD_DAQ_TOPICS.items()}
IMPACTS_TOPIC = contract.resolve(contract.OLD_IMPACTS_TOPIC)    # files before the clouds
POINTCLOUD2 = contract.POINTCLOUD2
PARAMETERS_RECORD = contract.PARAMETERS_RECORD
PARAMETER_EVENTS = contract.PARAMETER_EVENTS


class RunReader(McapFile):
    """Read-only view of one recording; use as a context manager.

    ``RunReader(path, allow_truncated=False)`` opens and checks the file as
    :class:`~.mcap_file.McapFile` does (a file without summary raises unless
    ``allow_truncated``); this class adds what the channels mean: topic types, QoS, the
    parameters, decoded messages and the numpy views.  Damage found while reading raises
    :class:`McapReadError` too.
    """

    # -- plain views ------------------------------------------------------------------------
    @property
    def topics(self) -> Dict[str, str]:
        """{topic: 'pkg/msg/Type'} ('' when the channel has no schema)."""
        out = {}
        for ch in self.channels.values():
            schema = self.schemas.get(ch.schema_id)
            name = schema.name if schema else ''
            try:
                name = schemas.normalize_type_name(name) if name else ''
            except SchemaError:
                pass
            out[ch.topic] = name
        return out

    def foreign_channels(self, topics: Optional[Sequence[str]] = None) -> List[str]:
        """Channels (of ``topics``, default all) that are not ROS 2 CDR with a ros2msg schema,
        each as "topic (encoding, schema encoding)"."""
        out = []
        for ch in self.channels.values():
            if topics is not None and ch.topic not in topics:
                continue
            schema = self.schemas.get(ch.schema_id)
            enc = schema.encoding if schema else '<no schema>'
            if ch.message_encoding != schemas.MESSAGE_ENCODING or enc != schemas.SCHEMA_ENCODING:
                out.append(f'{ch.topic} ({ch.message_encoding or "<none>"}, {enc or "<none>"})')
        return sorted(out)

    def require_ros2(self, topics: Optional[Sequence[str]] = None) -> None:
        """Raise :class:`McapReadError` unless every channel (of ``topics``) is cdr + ros2msg."""
        foreign = self.foreign_channels(topics)
        if foreign:
            more = f' and {len(foreign) - 3} more' if len(foreign) > 3 else ''
            raise McapReadError(
                f'{self.path}: profile {self.header.profile!r}; not ROS 2 CDR with ros2msg '
                f'schemas: {", ".join(foreign[:3])}{more}')

    def qos(self, topic: str) -> List[schemas.Qos]:
        """Recorded offered QoS profiles of a topic (plain :class:`schemas.Qos`)."""
        for ch in self.channels.values():
            if ch.topic == topic:
                return schemas.qos_from_yaml(ch.metadata.get('offered_qos_profiles', ''))
        raise KeyError(topic)

    @property
    def parameters(self) -> Dict[str, Any]:
        """Full parameter set at the start of the recording (JSON values decoded)."""
        raw = self.metadata.get(PARAMETERS_RECORD, {})
        out = {}
        for k, v in raw.items():
            try:
                out[k] = json.loads(v)
            except ValueError:
                out[k] = v
        return out

    # -- messages ---------------------------------------------------------------------------
    def decoded(self, topics: Optional[Sequence[str]] = None
                ) -> Iterator[Tuple[str, int, Any]]:
        """(topic, log_time_ns, :class:`cdr.Message`) in log-time order, decoded with the
        schema stored in the file (no rclpy, no installed message packages needed)."""
        for schema, ch, msg in self.raw_messages(topics):
            if schema is None:
                raise McapReadError(f'{self.path}: channel {ch.topic} has no schema')
            try:
                dec = cdr.decoder_for(schema.name, fast_cdr.schema_record_text(schema))
                value = dec.decode(msg.data)
            except (CdrError, SchemaError) as exc:
                raise McapReadError(f'{self.path}: cannot decode a {schema.name} message on '
                                    f'{ch.topic}: {exc}') from exc
            yield ch.topic, msg.log_time, value

    messages = decoded

    def _decode(self, schema: Any, msg: Any, topic: str) -> Any:
        try:
            return cdr.decoder_for(schema.name,
                                   fast_cdr.schema_record_text(schema)).decode(msg.data)
        except (CdrError, SchemaError, AttributeError) as exc:
            raise McapReadError(f'{self.path}: undecodable message on {topic}: {exc}') from exc

    # -- numpy views ------------------------------------------------------------------------
    def _clouds(self, topic: str) -> Optional[Dict[str, np.ndarray]]:
        """Every PointCloud2 of ``topic`` as concatenated, time-sorted columns; None if the
        topic holds another type (an older recording)."""
        if self.topics.get(topic) != POINTCLOUD2:
            return None
        parts: Dict[str, List[np.ndarray]] = {}
        for _, _, msg in self.raw_messages([topic]):
            try:
                cols = cloud_decode.decode(msg.data).columns()
            except CloudDecodeError as exc:
                raise McapReadError(f'{self.path}: undecodable PointCloud2 on {topic}: '
                                    f'{exc}') from exc
            for name, col in cols.items():
                parts.setdefault(name, []).append(col)
        out = {name: np.concatenate(cols) for name, cols in parts.items()}
        if 't' in out:
            order = np.argsort(out['t'], kind='stable')
            if np.any(order != np.arange(order.shape[0])):
                out = {name: col[order] for name, col in out.items()}
        return out

    def samples(self, topic: str = SAMPLES_TOPIC) -> SampleArrays:
        """All full-rate blocks (PointCloud2, or JointTrajectory in older files), concatenated
        and time-sorted."""
        cols = self._clouds(topic)
        if cols is not None:
            return arrays.samples_from_columns(self.path, topic, cols)
        ts, vals = [], []
        names: Tuple[str, ...] = ()
        for schema, _, msg in self.raw_messages([topic]):
            try:
                names, t_ns, v = fast_cdr.decode_joint_trajectory(msg.data)
            except (fast_cdr.LayoutMismatch, struct.error, ValueError):
                m = self._decode(schema, msg, topic)
                try:
                    names, t_ns, v = fast_cdr.trajectory_values(m)
                except (AttributeError, TypeError, ValueError) as exc:
                    raise McapReadError(f'{self.path}: {topic} is not a JointTrajectory '
                                        f'stream: {exc}') from exc
            if t_ns.shape[0]:
                ts.append(t_ns)
                vals.append(v)
        return arrays.samples_from_trajectories(self.path, topic, names, ts, vals)

    def poincare(self, topic: str = POINCARE_TOPIC) -> PoincareArrays:
        """Section points: PointCloud2 (t, delta, delta_dot, mesh_force), or in older files a
        PointStamped stream (x = delta, y = delta_dot, z = F_n)."""
        cols = self._clouds(topic)
        if cols is not None:
            return arrays.poincare_from_columns(self.path, topic, cols)
        rows = []
        for schema, _, msg in self.raw_messages([topic]):
            try:
                rows.append(fast_cdr.decode_point_stamped(msg.data))
            except (fast_cdr.LayoutMismatch, struct.error, UnicodeDecodeError):
                m = self._decode(schema, msg, topic)
                rows.append((cdr.stamp_ns(m.header.stamp), m.point.x, m.point.y, m.point.z))
        return arrays.poincare_from_rows(rows)

    def daq(self) -> DaqArrays:
        """The DAQ channels: the one ~/daq cloud, or the per-sensor clouds of older files
        (~/daq/pinion_accel accel_x -> pinion_accel_x ...); empty when none was recorded."""
        if DAQ_TOPIC in self.topics:
            sources = [('', self._clouds(DAQ_TOPIC) or {})]
        else:
            sources = [(prefix, self._clouds(topic) or {})
                       for topic, prefix in OLD_DAQ_TOPICS.items() if topic in self.topics]
        return arrays.daq_from_columns(self.path, sources)

    def events(self, topic: Optional[str] = None) -> EventArrays:
        """Contact events: the ~/events PointCloud2 (codes turned into names), or in older
        files ~/impacts (DiagnosticArray, one status per event, values contract.EVENT_KEYS)."""
        if topic is None:
            topic = EVENTS_TOPIC if EVENTS_TOPIC in self.topics else IMPACTS_TOPIC
        cols = self._clouds(topic)
        if cols is not None:
            return arrays.events_from_columns(self.path, topic, cols)
        return arrays.events_from_statuses(self._diagnostic_arrays(topic))

    def _diagnostic_arrays(self, topic: str) -> Iterator[Tuple[int, arrays.Statuses]]:
        """(stamp_ns, [(status name, {key: value})]) of every DiagnosticArray on ``topic``."""
        for schema, _, msg in self.raw_messages([topic]):
            try:
                yield fast_cdr.decode_diagnostic_array(msg.data)
            except (fast_cdr.LayoutMismatch, struct.error, UnicodeDecodeError, ValueError):
                try:
                    yield fast_cdr.diagnostics_generic(
                        msg.data, fast_cdr.schema_record_text(schema))
                except (CdrError, SchemaError, AttributeError) as exc:
                    raise McapReadError(f'{self.path}: undecodable message on {topic}: '
                                        f'{exc}') from exc

    def parameter_changes(self, node: Optional[str] = '/' + contract.NODE_NAME
                          ) -> List[Tuple[float, Dict[str, Any]]]:
        """[(t_s, {name: value})] from /parameter_events (changed and new parameters)."""
        out = []
        if PARAMETER_EVENTS not in self.topics:
            return out
        for _, _, msg in self.decoded([PARAMETER_EVENTS]):
            try:
                if node is not None and msg.node != node:
                    continue
                values = {p.name: cdr.parameter_value(p.value)
                          for p in list(msg.new_parameters) + list(msg.changed_parameters)}
                stamp = cdr.stamp_ns(msg.stamp)
            except AttributeError as exc:
                raise McapReadError(f'{self.path}: {PARAMETER_EVENTS} holds something other '
                                    f'than rcl_interfaces/msg/ParameterEvent') from exc
            if values:
                out.append((stamp * 1e-9, values))
        out.sort(key=lambda item: item[0])
        return out

    def __enter__(self) -> 'RunReader':
        return self
