"""Every fault parameter at a range end, all of them together, keeps the stream running.

The seeded faults (crack, pitting, run-out of both gears) are sampled at the ends of their
declared ranges at once and set live on an in-process node at real_time_factor 0; the node
must then publish the /clock ticks of the next 50 ms of simulation (every faulty tooth meshes
in that time, both gears' at once too) with no divergence and no stall.  A 1 mm pitting bump
at width 0.05, inside the old range, stalled the node at once.
"""

from __future__ import annotations

import math

from hypothesis import example, given, HealthCheck, settings, strategies as st
import pytest
import rclpy
from rclpy.parameter import Parameter

from gear_dyn_ros import contract
from gear_dyn_ros.model.params import SPECS
from sim_harness import fast_node

FAULTS = tuple(n for n in SPECS if n.startswith(('pinion_fault', 'gear_fault', 'pinion_pitting',
                                                 'gear_pitting', 'pinion_runout', 'gear_runout')))
SPAN_S = 0.05               # 370 mesh cycles at omega_h 1: both gears' faulty teeth meet
CLOCK_RATE = 100.0
CLOCK = contract.TOPICS['clock'][0]


def _ends(name: str) -> tuple:
    """Both ends of a range as the node declares them (an open end: the nearest double)."""
    s = SPECS[name]
    lo = math.nextafter(s.lo, s.hi) if s.lo_open else s.lo
    hi = math.nextafter(s.hi, s.lo) if s.hi_open else s.hi
    return (int(lo), int(hi)) if name.endswith('_tooth') else (float(lo), float(hi))


class _Clock:
    """Counts the /clock ticks the node emits (a sink: the same messages DDS gets)."""

    def __init__(self) -> None:
        self.ticks = 0

    def wants(self, topic: str) -> bool:
        return topic == CLOCK

    def write_many(self, topic, type_name, qos, datas, stamps_ns) -> None:
        if topic == CLOCK:
            self.ticks += len(datas)

    def close(self) -> None:
        pass


@pytest.fixture(scope='module')
def running():
    rclpy.init()
    node = fast_node(clock_rate=CLOCK_RATE, stop_time=SPAN_S)
    clock = _Clock()
    node.add_sink(clock)
    yield node, clock
    node.destroy_node()
    rclpy.shutdown()


ISSUE_CASE = {n: _ends(n)[0] for n in FAULTS}
ISSUE_CASE.update(pinion_pitting_amplitude=_ends('pinion_pitting_amplitude')[1],
                  pinion_pitting_width=_ends('pinion_pitting_width')[0])


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@example(faults=ISSUE_CASE)
@example(faults={n: _ends(n)[1] if not n.endswith('_width') else _ends(n)[0] for n in FAULTS})
@given(faults=st.fixed_dictionaries({n: st.sampled_from(_ends(n)) for n in FAULTS}))
def test_fault_range_ends_together_keep_the_stream_running(running, faults):
    node, clock = running
    result = node.set_parameters_atomically([Parameter(n, value=v) for n, v in faults.items()])
    assert result.successful, result.reason
    start, ticks, divergences = node.simulator.t, clock.ticks, node.pacing.totals['divergences']
    node.set_parameters([Parameter('stop_time', value=start + SPAN_S)])
    want = ticks + math.floor((start + SPAN_S) * CLOCK_RATE + 1e-9) \
        - math.floor(start * CLOCK_RATE + 1e-9)
    for _ in range(100_000):            # spins, not seconds: a stall ends the wait at once
        if clock.ticks >= want or node.pacing.stalled:
            break
        rclpy.spin_once(node, timeout_sec=0.01)
    assert not node.pacing.stalled, faults
    assert node.pacing.totals['divergences'] == divergences, faults
    assert clock.ticks >= want, (clock.ticks, want, faults)
