"""Live node settings, checked against the simulation clock (issue 14, item 3).

A real SimNode in this process (real rclpy; parameters set through its own validation path),
driven segment by segment with ``stop_time``; a sink takes the exact bytes of every message
(no DDS queue can drop any), and rclpy deserialises them.  Every check is a count or a stamp
on the simulation clock; no wall-clock bound.
"""

import math
import time

from gear_dyn_ros import contract
from gear_dyn_ros.model import CHANNEL_NAMES, KIND_NAMES, Simulator
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.ros.node import pacing
from gear_dyn_ros.ros.node.sim_node import message_class, SimNode
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message


class CaptureSink:
    """Every emitted message, per topic, as (stamp_ns, bytes)."""

    def __init__(self) -> None:
        self.by_topic = {}

    def write_many(self, topic, type_name, qos, datas, stamps_ns):
        self.by_topic.setdefault(topic, []).extend(zip((int(s) for s in stamps_ns), datas))

    def __call__(self, topic, type_name, qos, data, stamp_ns):
        self.write_many(topic, type_name, qos, [data], [stamp_ns])

    def close(self) -> None:
        pass

    def count(self, key: str) -> int:
        return len(self.by_topic.get(contract.resolve(contract.TOPICS[key][0]), []))

    def clouds(self, key: str, start: int = 0):
        """The PointCloud2 messages of ``key`` decoded to columns (recording/cloud_decode)."""
        topic = contract.resolve(contract.TOPICS[key][0])
        return [cloud_decode.decode(d) for _, d in self.by_topic.get(topic, [])[start:]]

    def decoded(self, key: str, start: int = 0):
        topic, type_name, _ = contract.TOPICS[key]
        cls = message_class(type_name)
        return [deserialize_message(d, cls)
                for _, d in self.by_topic.get(contract.resolve(topic), [])[start:]]


class Driven:
    def __init__(self, **overrides) -> None:
        base = dict(real_time_factor=0.0, paused=True)
        base.update(overrides)
        self.node = SimNode(parameter_overrides=[Parameter(k, value=v)
                                                 for k, v in base.items()])
        self.sink = CaptureSink()
        self.node.add_sink(self.sink)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)

    def set(self, **values) -> None:
        res = self.node.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        assert all(r.successful for r in res), [r.reason for r in res]

    def spin_until(self, predicate, timeout=60.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not predicate():
            self.ex.spin_once(timeout_sec=0.02)
        return predicate()

    def run_to(self, stop: float, **changes) -> None:
        if changes:
            self.set(**changes)
        self.set(stop_time=stop, paused=False)
        assert self.spin_until(lambda: self.node.simulator.t >= stop - 1e-12)
        self.ex.spin_once(timeout_sec=0.01)

    def sample_times_ns(self, start_block: int = 0) -> np.ndarray:
        blocks = self.sink.clouds('samples', start_block)
        t = np.concatenate([b.column('t') for b in blocks]) if blocks else np.zeros(0)
        return np.rint(t * 1e9).astype(np.int64)

    def close(self) -> None:
        self.ex.remove_node(self.node)
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.fixture
def driven():
    rclpy.init()
    made = []

    def make(**overrides):
        d = Driven(**overrides)
        made.append(d)
        return d
    yield make
    for d in made:
        d.close()
    rclpy.shutdown()


def test_sample_rate_grid_across_a_live_change(driven):
    d = driven(sample_rate=51200.0)
    d.run_to(0.02)
    n_blocks = d.sink.count('samples')
    first = d.sample_times_ns()
    k = np.arange(len(first))
    np.testing.assert_allclose(first, k * 1e9 / 51200.0, rtol=0, atol=1.0)
    d.run_to(0.05, sample_rate=25600.0)
    after = d.sample_times_ns(n_blocks)
    # t_k = t_0 + k / rate, the new grid starting one new period after the last sample.
    t0 = first[-1] * 1e-9 + 1 / 25600.0
    j = np.arange(len(after))
    np.testing.assert_allclose(after, (t0 + j / 25600.0) * 1e9, rtol=0, atol=2.0)
    assert after[-1] * 1e-9 <= d.node.simulator.t
    assert d.node.simulator.t - after[-1] * 1e-9 < 1 / 25600.0 + d.node.simulator.step / \
        d.node.simulator.derived.omega_n


def test_clock_rate_across_a_live_change(driven):
    d = driven(clock_rate=100.0)
    d.run_to(0.05)
    n = d.sink.count('clock')
    d.run_to(0.08, clock_rate=250.0)
    ticks = np.array([m.clock.sec * 10**9 + m.clock.nanosec for m in d.sink.decoded('clock')])
    np.testing.assert_array_equal(ticks[:n], np.arange(n) * 10_000_000)
    later = ticks[n:]
    assert np.all(later % 4_000_000 == 0) and np.all(np.diff(later) == 4_000_000)
    assert later[0] > ticks[n - 1] and later[0] - ticks[n - 1] <= 4_000_000
    assert later[-1] <= d.node.simulator.t * 1e9 < later[-1] + 4_000_000 + 1e9 * \
        d.node.simulator.step / d.node.simulator.derived.omega_n


def test_chunk_duration_sets_the_block_length(driven, monkeypatch):
    # The node also cuts a piece by its measured wall time per step (PIECE_WALL_S): on a
    # loaded machine a block came out 8.09 ms long.  Here only chunk_duration may cut.
    monkeypatch.setattr(pacing, 'PIECE_WALL_S', 1e9)
    d = driven(chunk_duration=0.01)
    d.run_to(0.03)
    n = d.sink.count('samples')
    d.run_to(0.05, chunk_duration=0.002)
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                       for m in d.sink.decoded('samples')])
    step_ns = 1e9 * d.node.simulator.step / d.node.simulator.derived.omega_n
    sample_ns = 1e9 / 51200.0
    for gaps, length in ((np.diff(stamps[:n]), 0.01), (np.diff(stamps[n:]), 0.002)):
        assert len(gaps) >= 2
        assert np.all(np.abs(gaps - length * 1e9) <= step_ns + sample_ns), (length, gaps)
    assert n == 3 and d.sink.count('samples') - n == 10


def test_live_rate_zero_turns_the_live_streams_off(driven):
    d = driven(live_rate=400.0)
    d.run_to(0.2)
    live = ('mesh_state', 'mesh_force', 'pinion_accel', 'gear_accel')
    before = {k: d.sink.count(k) for k in live}
    # One message per live sample on the 400 Hz grid (the anti-alias filter's delay holds
    # back the first ones), the same number on every topic.
    assert len(set(before.values())) == 1 and before['mesh_state'] >= 5, before
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                       for m in d.sink.decoded('mesh_state')])
    np.testing.assert_allclose(np.diff(stamps), 1e9 / 400.0, rtol=0, atol=1.0)
    n_samples = d.sink.count('samples')
    d.run_to(0.25, live_rate=0.0)
    assert {k: d.sink.count(k) for k in live} == before
    assert d.sink.count('samples') > n_samples


def test_nothing_streams_while_paused(driven):
    d = driven()
    d.run_to(0.02)
    d.set(stop_time=0.0)            # run forever ... but paused
    d.set(paused=True)
    t = d.node.simulator.t
    counts = {k: d.sink.count(k) for k in contract.TOPICS if k != 'diagnostics'}
    d.spin_until(lambda: d.sink.count('diagnostics') >= 1 and False, 1.5)
    assert d.node.simulator.t == t
    assert {k: d.sink.count(k) for k in counts} == counts
    d.set(paused=False)
    assert d.spin_until(lambda: d.node.simulator.t > t + 0.01)
    after = d.sample_times_ns()
    assert np.all(np.diff(after) > 0)
    # Resumed on the same grid: no gap and no repeat at the pause.
    np.testing.assert_allclose(np.diff(after), 1e9 / 51200.0, rtol=0, atol=1.0)


def test_bearing_events_carry_delta_interpolated_in_the_samples(driven):
    """Double-sided case with bearing contact: the 'delta' of a bearing event is the mesh
    displacement at the event time, linear in the full-rate samples (not the clearance)."""
    d = driven(half_backlash=1e-5, lambda_e=0.6, omega_h=1.2)
    d.run_to(0.05)
    # The node interpolates on its fine grid (daq_oversampling x daq_rate): the same run of the
    # Simulator on that grid gives those samples (output grids are chunk-independent).
    fine = d.node.get_parameter('daq_rate').value * d.node.get_parameter('daq_oversampling').value
    ref = Simulator(d.node.simulator.params, sample_rate=float(fine))
    chunks = [ref.advance(0.01) for _ in range(5)]
    t = np.concatenate([c.samples.t for c in chunks])
    delta = np.concatenate([c.samples.delta for c in chunks])
    blocks = d.sink.clouds('samples')
    block_end = np.cumsum([len(b) for b in blocks]) * (fine / d.node.simulator.sample_rate)
    starts = set(np.rint(block_end).astype(int).tolist())
    bearing = back = 0
    events = d.sink.clouds('events')
    columns = {n: np.concatenate([e.column(n) for e in events])
               for n in ('t', 'kind', 'channel', 'delta', 'position')}
    for i in range(len(columns['t'])):
        kv = {'time': columns['t'][i], 'kind': KIND_NAMES[int(columns['kind'][i])],
              'channel': CHANNEL_NAMES[int(columns['channel'][i])],
              'delta': columns['delta'][i], 'position': columns['position'][i]}
        te = float(kv['time'])
        if kv['kind'].endswith('_tacho'):       # revolution pulses (test_sim_node_nvh.py)
            continue
        if kv['channel'] == 'mesh':
            assert float(kv['delta']) == float(kv['position'])
            back += kv['kind'] == 'back_impact'
            continue
        bearing += 1
        j = int(np.searchsorted(t, te, side='right'))
        want = [np.interp(te, t[j - 1:j + 1], delta[j - 1:j + 1])]
        if j in starts:
            # Between two blocks: an event of the earlier chunk (after its last sample) gets
            # that sample's delta, as the next samples are not known yet when it is emitted.
            want.append(delta[j - 1])
        # The sample times here are the published ones, rounded to the ns: allow 2 ns of the
        # local slope.
        slope = abs(delta[j] - delta[j - 1]) / (t[j] - t[j - 1]) if j < len(t) else 0.0
        got = float(kv['delta'])
        assert any(got == pytest.approx(w, rel=0, abs=2e-9 * slope + 1e-15) for w in want), \
            (kv, want)
        assert abs(float(kv['delta']) - float(kv['position'])) > 1e-9, kv
        assert math.isclose(abs(float(kv['position'])), 1e-5, rel_tol=1e-12), kv
    assert bearing >= 10 and back >= 5, (bearing, back)
