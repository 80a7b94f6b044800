"""A long chunk_duration reaches the same real-time factor as the default one.

Real time is the subject here, so this test measures simulated against wall seconds; it
compares two chunk durations in alternating windows of the same run (a busy machine slows both
alike) and allows a wide margin.  Before, chunk_duration 1 s ticked every 0.1 s with one piece
per tick: RTF 0.33 at 0.15 core, while the default reached the requested factor.
"""

import time

import pytest
import rclpy
from rclpy.parameter import Parameter

from gear_dyn_ros.ros.node import pacing
from sim_harness import fast_node

WINDOW_S = 2.0


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()


def _achieved(node, chunk: float) -> float:
    """Simulated seconds per wall second over WINDOW_S, after a settling second."""
    node.set_parameters([Parameter('chunk_duration', value=chunk)])
    for span in (1.0, WINDOW_S):        # the last span is the measurement
        w0, s0 = time.monotonic(), node.simulator.t
        while time.monotonic() < w0 + span:
            rclpy.spin_once(node, timeout_sec=0.01)
    return (node.simulator.t - s0) / (time.monotonic() - w0)


def test_a_one_second_chunk_keeps_up_like_the_default(ros):
    node = fast_node(real_time_factor=1.0)
    try:
        rates = {0.01: [], 1.0: []}
        for _ in range(2):
            for chunk in rates:
                rates[chunk].append(_achieved(node, chunk))
        short, long_ = sum(rates[0.01]), sum(rates[1.0])
        assert short > 0
        assert long_ >= 0.6 * short, rates
    finally:
        node.destroy_node()


def test_a_tick_that_ends_behind_is_followed_at_once(ros):
    # The mechanism: at a factor no machine reaches (50 needs about 15 cores) a tick runs out
    # of budget, and the timer comes back at the catch-up period instead of the chunk's
    # 20 ms; holding at stop_time, it returns to the chunk's period.
    node = fast_node(real_time_factor=50.0, chunk_duration=1.0)
    try:
        timer = next(t for t in node.timers if t.callback == node.pacing.tick)
        assert timer.timer_period_ns == 20_000_000
        node.pacing.rebase()
        node.pacing.tick()
        assert timer.timer_period_ns == int(pacing.CATCH_UP_PERIOD_S * 1e9)
        node.set_parameters([Parameter('stop_time', value=node.simulator.t)])
        node.pacing.tick()
        assert node.pacing.holding
        assert timer.timer_period_ns == int(node.pacing.tick_period() * 1e9)
    finally:
        node.destroy_node()
