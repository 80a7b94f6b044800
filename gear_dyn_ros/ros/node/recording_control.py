"""RecordingControl: the node's recording parameters and services, wired to an McapRecorder.

Why in-process: the node serializes each message once, publishes the bytes and hands the same
bytes to its sinks, so nothing is lost to DDS and no second subscriber competes for CPU.

Parameters (:class:`RecordingSettings`): ``record_path`` ('' = off; a folder gets a
timestamped file; set at start or live), ``record_compression`` ('zstd' | 'lz4' | 'none',
next recording), ``record_flush_interval`` (s of wall time, bounds what a power cut can lose),
``record_topics`` (presets and topic keys of the next recording; default 'all').
They are validated and applied through the node's one :class:`~.parameters.ParameterRouter`.
Services (std_srvs/Trigger): ``~/start_recording`` (record_path, or the working folder when
empty) and ``~/stop_recording``.  ``close()`` is idempotent; the node calls it from
``destroy_node``.
"""

from __future__ import annotations

import atexit
import datetime
import json
import os
import threading
from typing import Any, Callable, Dict, List, Optional, Tuple
import weakref

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events, qos_profile_parameters
from std_srvs.srv import Trigger

from .. import parameters
from . import record_path
from .name_check import DuplicateNameCheck
from ... import contract
from ...model import spec
from ...recording import schemas
from ...recording.writer import McapRecorder, RecorderError, resolve_record_path
from ..settings import record_keys, RecordingSettings

PARAMETERS_RECORD = contract.PARAMETERS_RECORD
RECORDING_RECORD = contract.RECORDING_RECORD

# diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR = 0, 1, 2


class SelectedTopics:
    """A sink that passes only the chosen topics to the recorder (``record_topics``)."""

    def __init__(self, recorder: McapRecorder, topics: frozenset) -> None:
        self.recorder = recorder
        self.topics = topics

    def wants(self, topic: str) -> bool:
        return topic in self.topics

    def write_many(self, topic: str, type_name: str, qos: Any, datas: Any, stamps: Any) -> None:
        if topic in self.topics:
            self.recorder.write_many(topic, type_name, qos, datas, stamps)

    def close(self) -> None:
        self.recorder.close()

    def __repr__(self) -> str:
        return f'SelectedTopics({self.recorder.path!r}, {len(self.topics)} topics)'


def topic_names(node: Node, keys: frozenset) -> frozenset:
    """Absolute topic names of record_topics keys for ``node``."""
    name, ns = node.get_name(), node.get_namespace()
    extra = {'tf_static': contract.TF_STATIC, 'parameter_events': contract.PARAMETER_EVENTS,
             **{k: contract.resolve(v[0], name, ns) for k, v in contract.DERIVED_TOPICS.items()}}
    return frozenset(extra[k] if k in extra else
                     contract.resolve(contract.TOPICS[k][0], name, ns) for k in keys)


def _type_name_of(cls: Any) -> str:
    """Generated message class -> 'pkg/msg/Type'."""
    parts = cls.__module__.split('.')
    return f'{parts[0]}/{parts[1]}/{cls.__name__}'


def _json_value(value: Any) -> str:
    def default(o: Any) -> Any:
        if hasattr(o, 'tolist'):
            return o.tolist()
        try:
            return list(o)
        except TypeError:
            return str(o)
    return json.dumps(value, default=default)


class RecordingControl:
    """Recording parameters + services of a node that offers ``add_sink``/``remove_sink``.

    ``router`` is the node's :class:`~.parameters.ParameterRouter` (one is made for a node that
    has none); ``snapshot`` returns the parameter set written into each file (default: every
    declared parameter of the node).
    """

    def __init__(self, node: Node, router: Optional[parameters.ParameterRouter] = None,
                 snapshot: Optional[Callable[[], Dict[str, Any]]] = None,
                 metadata: Optional[Callable[[], Dict[str, Dict[str, str]]]] = None) -> None:
        self._node = node
        self._metadata = metadata or dict       # more records for every file (ground truth)
        self._lock = threading.RLock()
        self._recorder: Optional[McapRecorder] = None
        self._sink: Optional[SelectedTopics] = None
        self._selected: frozenset = frozenset()
        self._closed = False
        self._last_error = ''
        self._last_file = ''
        self._snapshot = snapshot or (lambda: parameters.snapshot(node))
        self.names = frozenset(spec.names(RecordingSettings))
        if not node.has_parameter('record_path'):
            parameters.declare(node, (RecordingSettings,))
        self._types = parameters.expected_types((RecordingSettings,))
        self._settings = parameters.read(node, RecordingSettings)
        (router or parameters.ParameterRouter(node)).add(self)
        # A deep request queue (like the parameter services): a burst of requests is answered.
        self._srv_start = node.create_service(Trigger, '~/start_recording', self._srv_start_cb,
                                              qos_profile=qos_profile_parameters)
        self._srv_stop = node.create_service(Trigger, '~/stop_recording', self._srv_stop_cb,
                                             qos_profile=qos_profile_parameters)
        # record_path reads the file being written: a folder's timestamped name is shown as the
        # executor's next callback, not from inside the parameter callback that started it
        # (a nested change would reach the recording before the change that caused it).
        self._to_show: Optional[McapRecorder] = None
        self._show_guard = node.create_guard_condition(self._show_started_file)
        self._names = DuplicateNameCheck(node)
        ref = weakref.ref(self)
        atexit.register(lambda: ref() is not None and ref().close())
        if self._settings.record_path:
            self._start_shown(self._settings.record_path)

    # -- public API -------------------------------------------------------------------------
    @property
    def recorder(self) -> Optional[McapRecorder]:
        return self._recorder

    @property
    def recording(self) -> bool:
        return self._recorder is not None and self._recorder.active

    @property
    def last_file(self) -> str:
        return self._last_file

    def status(self) -> Tuple[int, str, Dict[str, str]]:
        """(level, message, values) for a /diagnostics status of the recorder."""
        rec = self._recorder
        values = {'file': self._last_file}
        if rec is not None:
            values.update(messages=str(rec.message_count), flushed=str(rec.durable_count),
                          bytes=str(rec.bytes_written))
        if self._last_error:
            return ERROR, self._last_error, values
        if self.recording:
            return OK, f'recording to {rec.path}', values
        return OK, 'not recording', values

    def start(self, path: Optional[str] = None) -> Tuple[bool, str]:
        """Open a new recording (stops a running one first)."""
        with self._lock:
            if self._closed:
                return False, 'recording control is closed'
            self._stop_locked()
            node = self._node
            cfg = self._settings
            target = resolve_record_path(path or cfg.record_path or os.getcwd() + os.sep)
            compression = cfg.record_compression
            interval = cfg.record_flush_interval
            created: List[str] = []
            try:
                record_path.check(target)
                created = record_path.make_parents(target)
                rec = McapRecorder(target, compression=compression, flush_interval=interval,
                                   on_error=self._on_error,
                                   parameter_node=node.get_fully_qualified_name())
            except (RecorderError, OSError, ValueError) as exc:
                record_path.remove(created)
                self._last_error = f'cannot start recording: {exc}'
                node.get_logger().error(self._last_error)
                return False, self._last_error
            self._last_error = ''
            self._last_file = rec.path
            self._selected = topic_names(node, record_keys(cfg.record_topics))
            try:
                self._declare_channels(rec)
                rec.add_metadata(PARAMETERS_RECORD, self._parameter_snapshot())
                rec.add_metadata(RECORDING_RECORD, {
                    'node': node.get_fully_qualified_name(),
                    'started': datetime.datetime.now().astimezone().isoformat(),
                    'compression': compression, 'flush_interval_s': repr(interval),
                    'ros_distro': os.environ.get('ROS_DISTRO', 'jazzy'),
                    'log_time': 'simulation time [ns]'})
                for name, data in self._metadata().items():
                    rec.add_metadata(name, data)
            except schemas.SchemaError as exc:
                rec.close()
                self._last_error = f'cannot start recording: {exc}'
                node.get_logger().error(self._last_error)
                return False, self._last_error
            self._recorder = rec
            self._sink = SelectedTopics(rec, self._selected)
            node.add_sink(self._sink)
            if not rec.active:          # a write error already happened (e.g. disk full)
                return False, self._last_error or 'recording failed'
            node.get_logger().info(f'recording to {rec.path} ({compression}, '
                                   f'flush every {interval:g} s)')
            return True, rec.path

    def add_metadata(self, records: Dict[str, Dict[str, str]]) -> None:
        """Metadata records into the running file, if any (e.g. a scenario set live)."""
        with self._lock:
            if self._recorder is not None:
                for name, data in records.items():
                    self._recorder.add_metadata(name, data)

    def stop(self) -> Tuple[bool, str]:
        """Finish the current file (summary and index) and detach from the node."""
        with self._lock:
            if self._recorder is None:
                return False, 'not recording'
            return True, self._stop_locked()

    def close(self) -> None:
        """Stop recording for good; safe to call any number of times (shutdown paths)."""
        with self._lock:
            if self._closed:
                return
            self._stop_locked()
            self._closed = True
            self._names.close()

    # -- internals --------------------------------------------------------------------------
    def _stop_locked(self) -> str:
        rec = self._recorder
        if rec is None:
            return 'not recording'
        self._recorder = None
        try:
            self._node.remove_sink(self._sink)
        except (ValueError, KeyError, AttributeError):
            pass
        rec.close()
        msg = f'closed {rec.path}: {rec.durable_count} messages'
        if rec.error:
            msg += f' (stopped early: {rec.error})'
        try:
            self._node.get_logger().info(msg)
        except Exception:  # noqa: B902 - logging may be gone during interpreter shutdown
            pass
        return msg

    def _declare_channels(self, rec: McapRecorder) -> None:
        """Channels for every topic the node publishes, so empty topics still show up."""
        node = self._node
        seen = set(t for t in (contract.TF_STATIC, contract.PARAMETER_EVENTS)
                   if t not in self._selected)
        for pub in list(node.publishers):
            topic = pub.topic_name
            if topic == '/rosout' or topic in seen or topic not in self._selected:
                continue
            seen.add(topic)
            rec.add_channel(topic, _type_name_of(pub.msg_type), pub.qos_profile)
        for topic, type_name, qos in contract.TOPICS.values():
            full = contract.resolve(topic, node.get_name(), node.get_namespace())
            if full not in seen and full in self._selected:
                seen.add(full)
                rec.add_channel(full, type_name, schemas.qos_from_tuple(qos))
        if contract.PARAMETER_EVENTS not in seen:
            rec.add_channel(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                            qos_profile_parameter_events)

    def _parameter_snapshot(self) -> Dict[str, str]:
        values = dict(self._snapshot())
        return {str(k): _json_value(v) for k, v in sorted(values.items())}

    def _on_error(self, message: str) -> None:
        self._last_error = message
        try:
            self._node.get_logger().error(message + '; streaming continues')
        except Exception:  # noqa: B902
            pass

    # -- parameters (a participant of the node's ParameterRouter) ---------------------------
    def prepare(self, changes: Dict[str, Parameter]) -> Tuple[RecordingSettings, Tuple[str, ...]]:
        """Validate record_* changes on a copy (ValueError with the reason)."""
        parameters.check_types(changes.values(), self._types)
        values = {name: parameters.plain(p.value) for name, p in changes.items()}
        new = self._settings.with_changes(**values)
        if 'record_path' in values and not self._is_current_file(new.record_path):
            record_path.check(new.record_path)
        return new, tuple(values)

    def _is_current_file(self, path: str) -> bool:
        """``path`` names the file being written (the node shows it after a service start)."""
        rec = self._recorder
        return bool(path) and rec is not None and rec.active and \
            os.path.abspath(os.path.expanduser(path)) == os.path.abspath(rec.path)

    def commit(self, plan: Tuple[RecordingSettings, Tuple[str, ...]]) -> None:
        new, names = plan
        old, self._settings = self._settings, new
        if 'record_flush_interval' in names and self._recorder is not None:
            self._recorder.flush_interval = new.record_flush_interval
        if 'record_path' not in names:
            return
        path = new.record_path
        if self._is_current_file(path) or (path == old.record_path
                                           and (self.recording or not path)):
            return
        if path:
            self._start_shown(path)
        else:
            self.stop()

    def _start_shown(self, path: str) -> None:
        """Start from ``record_path``; if the file is not the path itself (a folder), have
        record_path show the file, as after ~/start_recording."""
        ok, _ = self.start(path)
        rec = self._recorder
        if ok and rec is not None and rec.path != path:
            self._to_show = rec
            self._show_guard.trigger()

    def _show_started_file(self) -> None:
        rec, self._to_show = self._to_show, None
        if rec is not None and rec is self._recorder and rec.active and \
                not self._is_current_file(self._settings.record_path):
            self._show_path(rec.path)

    def _srv_start_cb(self, request: Any, response: Any) -> Any:
        with self._lock:
            if self.recording:
                response.success = False
                response.message = f'already recording to {self._recorder.path}'
                return response
        response.success, response.message = self.start()
        if response.success:
            self._show_path(response.message)       # record_path reads the file written
        return response

    def _srv_stop_cb(self, request: Any, response: Any) -> Any:
        response.success, response.message = self.stop()
        if response.success and self._settings.record_path:
            self._show_path('')
        return response

    def _show_path(self, path: str) -> None:
        """Set record_path to what is really happening (through the one parameter path)."""
        result = self._node.set_parameters([Parameter('record_path', value=path)])[0]
        if not result.successful:
            self._node.get_logger().warn(f'record_path not updated: {result.reason}')
