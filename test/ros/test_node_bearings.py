"""Bearing defects and unbalance on the node (in-process SimNode, real rclpy, real files).

Live changes take effect at a step boundary without touching the state (the run equals a
direct Simulator run with the change at that time, bit for bit), refused values leave the
simulation untouched, and the ground truth (/diagnostics, the MCAP record) carries the defect
parameters and the kinematic frequencies at the live shaft speed, computed here with the
textbook formulas.
"""

from __future__ import annotations

import json
import math

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from gear_dyn_ros.model import derive, GearParams, Simulator
from sim_harness import fast_node

DIAGNOSTICS = '/diagnostics'
SEED = 7


class _Diagnostics:
    """Keeps the /diagnostics messages the node emits (the bytes DDS gets)."""

    def __init__(self) -> None:
        self.datas = []

    def wants(self, topic: str) -> bool:
        return topic == DIAGNOSTICS

    def write_many(self, topic, type_name, qos, datas, stamps_ns) -> None:
        if topic == DIAGNOSTICS:
            self.datas.extend(bytes(d) for d in datas)

    def close(self) -> None:
        pass

    def ground_truth(self) -> dict:
        msg = deserialize_message(self.datas[-1], DiagnosticArray)
        for s in msg.status:
            if s.name.endswith('ground truth'):
                return {'message': s.message, **{kv.key: kv.value for kv in s.values}}
        raise AssertionError('no ground truth status')


def _run_to(node, t: float, executor=None) -> None:
    node.set_parameters([Parameter('stop_time', value=t)])
    for _ in range(100_000):
        if node.simulator.t >= t - 1e-12 and node.pacing.holding:
            return
        rclpy.spin_once(node, executor=executor, timeout_sec=0.01)
    raise AssertionError(f'node did not reach {t}')


def _textbook(p: GearParams, shaft: str, z: int) -> dict:
    """FTF, BPFO, BPFI, BSF [Hz] of the default bearing at the live speed (our own formulas)."""
    n, d, pitch = 9, 0.3126 * 0.0254, 1.537 * 0.0254
    f_r = p.omega_h * derive(p).omega_n / (2.0 * math.pi * z)
    r = d / pitch
    return {'ftf': 0.5 * f_r * (1 - r), 'bpfo': 0.5 * n * f_r * (1 - r),
            'bpfi': 0.5 * n * f_r * (1 + r), 'bsf': pitch / (2 * d) * f_r * (1 - r * r)}


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    rclpy.init()
    path = tmp_path_factory.mktemp('bearings') / 'run.mcap'
    n = fast_node(omega_h=0.5, noise_seed=SEED, stop_time=0.001, record_path=str(path))
    sink = _Diagnostics()
    n.add_sink(sink)
    yield n, sink, path
    n.destroy_node()
    rclpy.shutdown()


@pytest.fixture()
def fresh():
    """A node of its own (own context and name): its whole history is this test's."""
    from rclpy.context import Context
    from gear_dyn_ros.ros.node.sim_node import SimNode
    ctx = Context()
    rclpy.init(context=ctx)
    values = dict(real_time_factor=0.0, status_period=0.0, omega_h=0.5, noise_seed=SEED,
                  stop_time=0.001)
    n = SimNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                  for k, v in values.items()],
                cli_args=['--ros-args', '-r', '__node:=gear_dyn_bearing_test'])
    executor = SingleThreadedExecutor(context=ctx)
    yield n, executor
    executor.shutdown()
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def test_live_defect_changes_are_seamless_and_refusals_change_nothing(fresh):
    n, executor = fresh
    _run_to(n, 0.004, executor)
    tau1 = n.simulator.tau
    before = n.simulator.state
    changes = dict(pinion_bearing_outer_severity=150.0, pinion_bearing_inner_severity=80.0,
                   gear_bearing_element_severity=60.0, pinion_unbalance=5e-6,
                   bearing_slip=0.02)
    result = n.set_parameters_atomically([Parameter(k, value=v) for k, v in changes.items()])
    assert result.successful, result.reason
    assert np.array_equal(n.simulator.state, before)          # the state is not touched
    for name, value in (('pinion_bearing_outer_severity', -1.0),
                        ('pinion_bearing_outer_size', 0.01), ('bearing_slip', 0.5),
                        ('gear_unbalance', -1e-6), ('pinion_bearing_elements', 12)):
        params, state = n.simulator.params, n.simulator.state
        result = n.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and result.reason, name
        assert n.simulator.params == params and np.array_equal(n.simulator.state, state)
    _run_to(n, 0.008, executor)
    ref = Simulator(GearParams(omega_h=0.5), sample_rate=0.0, bearing_seed=SEED)
    ref.advance(tau1 / ref.derived.omega_n)
    assert ref.tau == tau1
    ref.set_params(**changes)
    ref.advance((n.simulator.tau - tau1) / ref.derived.omega_n)
    assert ref.tau == n.simulator.tau
    assert np.array_equal(ref.state, n.simulator.state)       # the model with the change


def test_diagnostics_carry_the_defects_and_the_live_kinematic_frequencies(node):
    n, sink, _ = node
    for omega_h in (0.5, 0.8):
        n.set_parameters([Parameter('omega_h', value=omega_h),
                          Parameter('pinion_bearing_cage_severity', value=25.0)])
        n.diagnostics.publish()
        truth = sink.ground_truth()
        p = n.simulator.params
        for shaft, z in (('pinion', 8), ('gear', 41)):
            for name, f in _textbook(p, shaft, z).items():
                got = float(truth[f'{shaft}_bearing_{name}_hz'])      # printed to 6 digits
                assert got == pytest.approx(f, rel=5e-6), (shaft, name)
        assert float(truth['fault_pinion_bearing_cage_severity']) == 25.0
        assert 'pinion_bearing_cage_severity=25' in truth['active_faults']
        assert 'fault_bearing_slip' in truth and 'fault_gear_unbalance' in truth


def test_the_recording_holds_the_bearing_ground_truth(node):
    from mcap.reader import make_reader
    n, _, path = node
    n.set_parameters([Parameter('gear_unbalance', value=2e-6)])
    n.set_parameters([Parameter('record_path', value='')])           # closes the file
    with open(path, 'rb') as f:
        records = [dict(m.metadata) for m in make_reader(f).iter_metadata()
                   if m.name == 'gear_dyn_ground_truth']
    assert records
    last = records[-1]
    faults = json.loads(last['faults'])
    for shaft in ('pinion', 'gear'):
        for part in ('outer', 'inner', 'element', 'cage'):
            assert f'{shaft}_bearing_{part}_severity' in faults
            assert f'{shaft}_bearing_{part}_size' in faults
        assert f'{shaft}_unbalance' in faults
    assert 'bearing_slip' in faults
    bearings = json.loads(last['bearings'])
    assert bearings['seed'] == SEED
    p = GearParams(omega_h=0.5)                     # the record at the start of the file
    for shaft, z in (('pinion', 8), ('gear', 41)):
        for name, f in _textbook(p, shaft, z).items():
            got = bearings['frequencies_hz'][f'{shaft}_bearing_{name}_hz']
            assert got == pytest.approx(f, rel=1e-9), (shaft, name)
    assert bearings['pinion_bearing']['elements'] == 9
    assert set(bearings['frequencies_hz']) >= {'pinion_bearing_bpfo_hz', 'gear_bearing_bsf_hz'}
