"""A real rclpy node that publishes gear_dyn-shaped messages and feeds recording sinks.

Stands in for the sim node in recorder tests (not a mock: real publishers, real DDS, real
``serialize_message`` bytes, the same sink protocol as the node: ``add_sink``/``remove_sink``,
``write_many`` of every message and of ParameterEvents, ``close`` from ``destroy_node``).
Content is a pure function of the step index, so a test can regenerate exactly what was
published.

Run as a script it records until killed:
    python recording_fake_source.py OUT.mcap FLUSH_INTERVAL PROGRESS_FILE
writing "<steps> <durable messages>" to PROGRESS_FILE after every step.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, Callable, Dict, List

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events, QoSProfile
from rclpy.serialization import serialize_message

from gear_dyn_ros import contract
from gear_dyn_ros.ros.encoders import cloud
from gear_dyn_ros.ros.encoders.cloud import POINT_FIELD_TYPES
from gear_dyn_ros.ros.encoders.messages import encode_parameter_event
from gear_dyn_ros.ros.typed_reading import message_class, qos_profile

POINTS = 64          # samples per full-rate block (PointCloud2)
DT_NS = 19_531       # ~51.2 kHz
STEP_NS = POINTS * DT_NS


def _qos(key: str) -> QoSProfile:
    return qos_profile(contract.TOPICS[key][2])


def _cloud(stamp, frame: str, layout, columns: Dict[str, Any]):
    """A sensor_msgs/PointCloud2 built with rclpy's message class (height 1, little endian)."""
    import numpy as np
    from sensor_msgs.msg import PointCloud2, PointField
    n = len(next(iter(columns.values())))
    pts = np.zeros(n, dtype=layout.dtype)
    for name, col in columns.items():
        pts[name] = col
    msg = PointCloud2(height=1, width=n, is_bigendian=False, point_step=layout.point_step,
                      row_step=n * layout.point_step, is_dense=True)
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.fields = [PointField(name=name, offset=off, datatype=POINT_FIELD_TYPES[kind], count=1)
                  for name, kind, off in zip(layout.names, layout.kinds, layout.offsets)]
    msg.data = pts.tobytes()
    return msg


def make_messages(step: int) -> List[tuple]:
    """[(key, message)] published at one step; deterministic in ``step``."""
    import numpy as np
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rosgraph_msgs.msg import Clock
    t0 = step * STEP_NS
    stamp = Time(sec=t0 // 10**9, nanosec=t0 % 10**9)
    k = step * POINTS + np.arange(POINTS)
    block = {name: 1e-6 * (k + j) for j, name in enumerate(cloud.BLOCK_LAYOUT.names)}
    block['t'] = (t0 + np.arange(POINTS) * DT_NS) * 1e-9
    out = [('samples', _cloud(stamp, contract.FRAME_GEAR_PAIR, cloud.BLOCK_LAYOUT, block))]
    out.append(('poincare', _cloud(stamp, contract.FRAME_GEAR_PAIR, cloud.POINCARE_LAYOUT, {
        'x': [0.1 * step], 'y': [-0.1 * step], 'z': [0.0], 't': [t0 * 1e-9],
        'delta': [1e-6 * step], 'delta_dot': [-1e-3 * step], 'mesh_force': [10.0 * step]})))
    n_ev = 1 if step % 3 == 0 else 0
    out.append(('events', _cloud(stamp, contract.FRAME_GEAR_PAIR, cloud.EVENT_LAYOUT, {
        't': [t0 * 1e-9] * n_ev, 'velocity': [-0.01 * step] * n_ev, 'position': [1e-5] * n_ev,
        'delta': [1e-5] * n_ev, 'kind': [1] * n_ev, 'channel': [0] * n_ev})))
    out.append(('clock', Clock(clock=stamp)))
    if step % 10 == 0:
        d = DiagnosticArray()
        d.header.stamp = stamp
        d.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name='gear_dyn: sim',
                                     message=f'step {step}')]
        out.append(('diagnostics', d))
    return out


class FakeGearSource(Node):
    """Publishes serialized bytes and hands the same bytes to every sink (like the sim node)."""

    def __init__(self, name: str = contract.NODE_NAME, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._sinks: List[Callable] = []
        self.declare_parameter('omega_h', 1.0)
        self.declare_parameter('f_m', 0.1)
        self.add_post_set_parameters_callback(self._changed)
        self.pubs: Dict[str, Any] = {}
        for key, (topic, type_name, qos) in contract.TOPICS.items():
            cls = message_class(type_name)
            self.pubs[key] = (self.create_publisher(cls, topic, _qos(key)), type_name)
        self.step_count = 0
        self.published: List[tuple] = []     # (topic, stamp_ns, bytes) when keep=True
        self.keep = True

    def add_sink(self, sink: Callable) -> None:
        self._sinks.append(sink)

    def remove_sink(self, sink: Callable) -> None:
        self._sinks.remove(sink)

    def parameter_snapshot(self) -> Dict[str, Any]:
        return {'omega_h': self.get_parameter('omega_h').value,
                'f_m': self.get_parameter('f_m').value,
                'bearing_half_clearance': [1e-5] * 6, 'force_sign': 'consistent'}

    def sim_time_ns(self) -> int:
        return self.step_count * STEP_NS

    def _changed(self, params: List[Parameter]) -> None:
        """Hand sinks the change as ParameterEvent CDR on /parameter_events (as the node)."""
        model = [p for p in params if p.name in ('omega_h', 'f_m')]
        if model:
            data = encode_parameter_event(self.sim_time_ns(), self.get_fully_qualified_name(),
                                          changed=[(p.name, p.type_.value, p.value)
                                                   for p in model])
            for sink in list(self._sinks):
                sink.write_many(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                                qos_profile_parameter_events, [data], [self.sim_time_ns()])

    def destroy_node(self) -> None:
        """Like the sim node: every sink is closed before the node goes away."""
        for sink in list(self._sinks):
            sink.close()
        super().destroy_node()

    def step(self) -> None:
        t_ns = self.sim_time_ns()
        for key, msg in make_messages(self.step_count):
            pub, type_name = self.pubs[key]
            data = serialize_message(msg)
            pub.publish(data)
            topic = pub.topic_name
            if self.keep:
                self.published.append((topic, t_ns, data))
            for sink in list(self._sinks):
                sink.write_many(topic, type_name, pub.qos_profile, [data], [t_ns])
        self.step_count += 1


def _child(argv: List[str]) -> None:
    """Record until signalled (or for --steps); report progress after every step."""
    import argparse
    import resource
    import signal
    from gear_dyn_ros.ros.node.recording_control import RecordingControl
    ap = argparse.ArgumentParser()
    ap.add_argument('out')
    ap.add_argument('--flush', type=float, default=0.2)
    ap.add_argument('--progress', default='')
    ap.add_argument('--steps', type=int, default=0)
    ap.add_argument('--fsize-limit', type=int, default=0)
    args = ap.parse_args(argv)
    if args.fsize_limit:
        # A file-size limit makes writes fail like a full disk (EFBIG instead of ENOSPC).
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (args.fsize_limit, args.fsize_limit))
    rclpy.init()
    node = FakeGearSource()
    node.keep = False
    ctl = RecordingControl(node, snapshot=node.parameter_snapshot)
    node.set_parameters([Parameter('record_flush_interval', value=args.flush)])
    ok, msg = ctl.start(args.out)
    if not ok:
        print(msg, file=sys.stderr)
        sys.exit(2)
    try:
        while rclpy.ok() and (not args.steps or node.step_count < args.steps):
            node.step()
            rec = ctl.recorder
            if args.progress:
                with open(args.progress + '.tmp', 'w') as f:
                    f.write(f'{node.step_count} {rec.durable_count if rec else -1}\n')
                os.replace(args.progress + '.tmp', args.progress)
            rclpy.spin_once(node, timeout_sec=0.0)
            time.sleep(0.002)
    except KeyboardInterrupt:
        pass
    except Exception:           # a publish racing the SIGTERM shutdown (RCLError)
        if rclpy.ok():
            raise
    finally:
        level, text, _ = ctl.status()
        node.destroy_node()
        rclpy.try_shutdown()
        print(f'steps {node.step_count} level {level} status {text}', flush=True)


if __name__ == '__main__':
    _child(sys.argv[1:])
