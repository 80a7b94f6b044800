"""The ``crack_detector`` node: mesh-order sidebands of gear_dyn_ros's DAQ, as /diagnostics.

Subscribes ``daq`` (sensor_msgs/PointCloud2, the anti-aliased DAQ channels of one synchronous
acquisition per point) and ``joint_states`` (sensor_msgs/JointState with the pinion's speed);
remap them onto the simulator's ``~/daq`` and ``~/joint_states``::

    ros2 run crack_detector detector --ros-args -r daq:=/gear_dyn/daq \\
        -r joint_states:=/gear_dyn/joint_states

Publishes one DiagnosticStatus ``crack_detector: pinion sidebands`` per analysed window on
``/diagnostics``, stamped with the time of the window's last sample: OK below the threshold,
WARN above it (and while not yet steady, OK with the message saying so).  Every output is
driven by the data, none by a wall-clock timer, so a replayed or stepped run gives the same
verdicts at any speed.
"""

from __future__ import annotations

import math
import sys
from typing import Any, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2

from .sidebands import SidebandTracker, Window

STATUS_NAME = 'crack_detector: pinion sidebands'
# sensor_msgs/PointField datatype -> numpy
NUMPY = {1: 'i1', 2: 'u1', 3: 'i2', 4: 'u2', 5: 'i4', 6: 'u4', 7: 'f4', 8: 'f8'}


def cloud_columns(msg: PointCloud2, names: List[str]) -> Dict[str, np.ndarray]:
    """Fields of a PointCloud2 as numpy columns (one structured view of the data)."""
    order = '>' if msg.is_bigendian else '<'
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in names if n not in fields]
    if missing:
        raise KeyError(f'the cloud has no field {missing} (it has {sorted(fields)})')
    dtype = np.dtype({'names': names,
                      'formats': [order + NUMPY[fields[n].datatype] for n in names],
                      'offsets': [fields[n].offset for n in names],
                      'itemsize': msg.point_step})
    points = np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width * msg.height)
    return {n: points[n].astype(np.float64) for n in names}


class CrackDetector(Node):
    """Sideband tracking on one DAQ channel; a WARN on /diagnostics past the threshold."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('crack_detector', **kwargs)
        self.channel = self.declare_parameter('channel', 'pinion_accel_x').value
        self.tracker = SidebandTracker(
            pinion_teeth=self.declare_parameter('pinion_teeth', 8).value,
            revolutions=self.declare_parameter('revolutions_per_window', 32).value,
            orders=self.declare_parameter('sideband_orders', 3).value,
            threshold_db=self.declare_parameter('threshold_db', -90.0).value,
            steady_tolerance=self.declare_parameter('steady_tolerance', 0.01).value)
        # > 0: a fixed pinion speed [Hz] instead of the one on joint_states
        self.fixed_pinion_hz = float(self.declare_parameter('pinion_hz', 0.0).value)
        self.first_alarm: Optional[Window] = None
        reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                              reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointState, 'joint_states', self._on_joints, reliable)
        self.create_subscription(PointCloud2, 'daq', self._on_daq, reliable)
        self.pub = self.create_publisher(DiagnosticArray, '/diagnostics', 100)

    def _on_joints(self, msg: JointState) -> None:
        if 'pinion' in msg.name and msg.velocity:
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self.tracker.add_speed(t, msg.velocity[list(msg.name).index('pinion')])

    def _on_daq(self, msg: PointCloud2) -> None:
        if msg.width * msg.height == 0:
            return
        cols = cloud_columns(msg, ['t', self.channel])
        if self.fixed_pinion_hz > 0:
            self.tracker.add_speed(float(cols['t'][0]), 2 * math.pi * self.fixed_pinion_hz)
        for window in self.tracker.add_samples(cols['t'], cols[self.channel]):
            self._report(window)

    def _report(self, w: Window) -> None:
        if w.alarm and self.first_alarm is None:
            self.first_alarm = w
            self.get_logger().warn(f'sidebands {w.sideband_db:.1f} dB above the threshold '
                                   f'{self.tracker.threshold_db:g} dB at t = {w.end_s:.4f} s')
        status = DiagnosticStatus(name=STATUS_NAME, hardware_id=self.get_fully_qualified_name())
        if w.alarm:
            status.level = DiagnosticStatus.WARN
            status.message = (f'mesh sidebands {w.sideband_db:.1f} dB re mesh line, above '
                              f'{self.tracker.threshold_db:g} dB: crack suspected')
        else:
            status.level = DiagnosticStatus.OK
            status.message = (f'mesh sidebands {w.sideband_db:.1f} dB re mesh line' if w.steady
                              else 'settling: mesh line or speed not steady yet')
        values = {'sideband_db': w.sideband_db, 'threshold_db': self.tracker.threshold_db,
                  'mesh_hz': w.mesh_hz, 'pinion_hz': w.pinion_hz, 'mesh_level': w.mesh_level,
                  'window_start_s': w.start_s, 'window_end_s': w.end_s, 'steady': w.steady,
                  'samples_received': self.tracker.samples, 'gaps': self.tracker.gaps,
                  'first_alarm_s': self.first_alarm.end_s if self.first_alarm else ''}
        status.values = [KeyValue(key=k, value=repr(v) if isinstance(v, float) else str(v))
                         for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec = int(math.floor(w.end_s))
        msg.header.stamp.nanosec = int(round((w.end_s - math.floor(w.end_s)) * 1e9)) % 10**9
        self.pub.publish(msg)


def main(args: Optional[List[str]] = None) -> int:
    rclpy.init(args=sys.argv if args is None else args)
    node = CrackDetector()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
