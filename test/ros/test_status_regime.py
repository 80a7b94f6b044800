"""The console status line's regime comes from the same events as the rates beside it.

It used to be the last /diagnostics window's regime (or empty before the first one): after
a change into an impacting set the line said "no impact" next to thousands of drive impacts
per second.  In-process node at real_time_factor 0, stepped by simulation time.
"""

import pytest
import rclpy
from rclpy.parameter import Parameter

from gear_dyn_ros.dynamics.classify import impact_regime, NO_IMPACT, SINGLE_SIDED
from sim_harness import fast_node, spin_to, spin_to_hold
from gear_dyn_ros.ros.node.status_line import format_status


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()


def _rates_regime(status):
    """The regime the line's own event rates stand for."""
    return impact_regime({k: v for k, v in status.event_rates.items() if v > 0})


def test_the_regime_agrees_with_the_event_rates_of_its_line(ros):
    # omega_h 1.8, lambda 0.05: the teeth stay in contact; omega_h 1.4: they separate.
    node = fast_node(omega_h=1.8, lambda_e=0.05, stop_time=0.1)
    try:
        spin_to(node, 0.1)
        node.status()                   # the start from rest separates the teeth once
        node.set_parameters([Parameter('stop_time', value=0.2)])
        spin_to(node, 0.2)
        quiet = node.status()
        assert quiet.regime == NO_IMPACT == _rates_regime(quiet), format_status(quiet)
        node.set_parameters([Parameter('omega_h', value=1.4),
                             Parameter('stop_time', value=0.3)])
        spin_to(node, 0.3)
        impacting = node.status()
        assert impacting.event_rates['drive_impact'] > 1000, format_status(impacting)
        assert impacting.regime == SINGLE_SIDED == _rates_regime(impacting), \
            format_status(impacting)
        # Nothing simulated since (holding at stop_time): the regime it stopped in, no rates.
        spin_to_hold(node)
        held = node.status()
        assert held.state == 'holding' and not any(held.event_rates.values())
        assert held.regime == SINGLE_SIDED
    finally:
        node.destroy_node()
