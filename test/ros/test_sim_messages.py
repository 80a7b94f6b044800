"""The node's numpy CDR encoders against rclpy's own serialization (no node needed).

rmw_fastrtps leaves CDR padding bytes uninitialised, so "equal bytes" is checked as: every
byte equal except bytes that the deserializer ignores (proved by overwriting all of them in
rclpy's bytes with 0x00 and with 0xff and reading back the same message), our padding is
zero, and ``deserialize_message`` of our bytes gives the reference message.
"""

import math

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gear_dyn_ros import contract
from gear_dyn_ros.model import CHANNEL_NAMES, KIND_NAMES
from gear_dyn_ros.ros.encoders import messages as M
from geometry_msgs.msg import PointStamped, WrenchStamped
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from cdr_check import assert_same_encoding


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


@pytest.mark.parametrize('frame', [contract.FRAME_GEAR_PAIR, '', 'ab'])
@pytest.mark.parametrize('n', [0, 1, 2, 7])
def test_trajectory_block(frame, n):
    rng = np.random.default_rng(n)
    pos, vel, acc, eff = (rng.normal(size=(n, 7)) * 1e-5 for _ in range(4))
    stamp = 12 * 10**9 + 345_678_901
    tfs = np.arange(n, dtype=np.int64) * 19_531 + (10**9 - 3 if n else 0)
    enc = M.TrajectoryEncoder(frame, contract.JOINT_NAMES)
    ours = enc.encode(stamp, tfs, pos, vel, acc, eff)
    msg = JointTrajectory(header=Header(stamp=_stamp(stamp), frame_id=frame),
                          joint_names=list(contract.JOINT_NAMES))
    for i in range(n):
        msg.points.append(JointTrajectoryPoint(
            positions=pos[i].tolist(), velocities=vel[i].tolist(),
            accelerations=acc[i].tolist(), effort=eff[i].tolist(),
            time_from_start=Duration(sec=int(tfs[i]) // 10**9, nanosec=int(tfs[i]) % 10**9)))
    assert_same_encoding(ours, msg)


def test_clock():
    stamps = np.array([0, 5, 10**9 + 7, 3_999_999_999_999])
    for ns, ours in zip(stamps.tolist(), M.ClockEncoder().encode(stamps)):
        assert_same_encoding(ours, Clock(clock=_stamp(ns)))


def test_joint_state():
    stamps = np.array([3, 10**9])
    pos, vel, eff = np.array([4.1e-5, -1e-6]), np.array([1.5, -2.5]), np.array([1e3, 0.0])
    out = M.JointStateEncoder(contract.FRAME_GEAR_PAIR, 'mesh').encode(stamps, pos, vel, eff)
    for i, ours in enumerate(out):
        ref = JointState(header=Header(stamp=_stamp(int(stamps[i])),
                                       frame_id=contract.FRAME_GEAR_PAIR),
                         name=['mesh'], position=[pos[i]], velocity=[vel[i]], effort=[eff[i]])
        assert_same_encoding(ours, ref)


def test_wrench_imu_point():
    stamps = np.array([7, 2 * 10**9 + 1])
    xyz = np.array([[1.0, -2.0, 3.5], [4e3, 5e-3, -6e9]])
    wrenches = M.WrenchEncoder(contract.FRAME_GEAR_PAIR).encode(stamps, xyz)
    imus = M.ImuEncoder(contract.FRAME_PINION).encode(stamps, xyz)
    points = M.PointEncoder(contract.FRAME_GEAR_PAIR).encode(stamps, xyz)
    for i in range(2):
        header = Header(stamp=_stamp(int(stamps[i])), frame_id=contract.FRAME_GEAR_PAIR)
        w = WrenchStamped(header=header)
        w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = xyz[i].tolist()
        assert_same_encoding(wrenches[i], w)
        p = PointStamped(header=header)
        p.point.x, p.point.y, p.point.z = xyz[i].tolist()
        assert_same_encoding(points[i], p)
        imu = Imu(header=Header(stamp=header.stamp, frame_id=contract.FRAME_PINION))
        imu.orientation_covariance[0] = -1.0
        imu.angular_velocity_covariance[0] = -1.0
        a = imu.linear_acceleration
        a.x, a.y, a.z = xyz[i].tolist()
        assert_same_encoding(imus[i], imu)
        back = deserialize_message(imus[i], Imu)
        assert back.orientation_covariance[0] == -1.0
        assert back.angular_velocity_covariance[0] == -1.0


def test_events_fixed_and_slow_path():
    enc = M.EventEncoder(contract.FRAME_GEAR_PAIR, contract.NODE_NAME, KIND_NAMES,
                         CHANNEL_NAMES, contract.EVENT_KEYS)
    kinds = np.array([1, 0, 4, 2])
    channels = np.array([0, 0, 3, 0])
    stamps = np.array([10, 20, 30, 10**9 + 40])
    values = {'time': [1e-8, 2e-8, 3e-8, 1.00000004], 'velocity': [0.1, -0.2, 3e-3, -0.7],
              'position': [4e-5, 4e-5, 1e-5, -4e-5], 'delta': [4e-5, 4e-5, 3.3e-5, -4e-5]}
    for tiny in (False, True):
        if tiny:        # a 3-digit exponent takes the variable-length path
            values['velocity'][2] = 1e-120
        out = enc.encode(stamps, kinds, channels, values)
        for i, ours in enumerate(out):
            status = DiagnosticStatus(level=DiagnosticStatus.OK,
                                      name=f'{contract.NODE_NAME}/{CHANNEL_NAMES[channels[i]]}',
                                      message=KIND_NAMES[int(kinds[i])],
                                      hardware_id=contract.NODE_NAME)
            for key in contract.EVENT_KEYS:
                if key == 'kind':
                    value = KIND_NAMES[int(kinds[i])]
                elif key == 'channel':
                    value = CHANNEL_NAMES[channels[i]]
                else:
                    value = '%+.16e' % values[key][i]
                    assert float(value) == values[key][i]      # exact round trip
                status.values.append(KeyValue(key=key, value=value))
            ref = DiagnosticArray(header=Header(stamp=_stamp(int(stamps[i])),
                                                frame_id=contract.FRAME_GEAR_PAIR),
                                  status=[status])
            assert_same_encoding(ours, ref)


def test_to_ns_rounds():
    t = np.array([0.0, 1e-9 * 0.6, 1.0 / 51200.0, 2.5])
    assert M.to_ns(t).tolist() == [0, 1, round(1e9 / 51200.0), 2_500_000_000]
    assert math.isclose(M.to_ns(np.array([123.456]))[0], 123.456e9, rel_tol=1e-15)
