"""A piece that ends just before the diverging step: the next piece diverges at once.

That is a divergence, not a stall: the node must reset and go on like the model's own
reset-and-continue (found under load, where the node's wall-time budget cuts chunks into
small pieces and the stream tests' diverging segment stalled the node)."""

import math

from gear_dyn_ros.model import Simulator
from gear_dyn_ros.model.params import GearParams
from gear_dyn_ros.ros import parameters as node_parameters
from gear_dyn_ros.ros.node.sim_node import SimNode
import pytest
import rclpy
from rclpy.parameter import Parameter

DIVERGING = dict(zeta=0.0, bearing_damping_ratio=0.0, epsilon=0.95, omega_h=2.0,
                 lambda_e=10.0)


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()


def _first_divergence():
    """(good steps before the first divergence, step [s]) of a direct run."""
    params = GearParams(**DIVERGING)
    sim = Simulator(params)
    sim.divergence_limit = node_parameters.effective_limit(
        params, node_parameters.NodeSettings().divergence_limit)
    chunk = sim.advance(0.2)
    assert chunk.diverged, 'the chosen parameter set must diverge'
    return chunk.steps, sim.step / sim.derived.omega_n      # step in tau -> seconds


def test_divergence_right_after_a_piece_boundary_resets_and_goes_on(ros):
    good, step = _first_divergence()
    stop = (good - 0.5) * step          # the node integrates whole steps: exactly `good`
    node = SimNode(parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('stop_time', value=stop),
        Parameter('status_period', value=0.0)]
        + [Parameter(k, value=v) for k, v in DIVERGING.items()])
    try:
        sim = node.simulator
        while sim.t < stop:
            rclpy.spin_once(node, timeout_sec=0.01)
        assert math.isclose(sim.t, good * step, rel_tol=1e-12), (sim.t, good * step)
        assert node.pacing.totals['divergences'] == 0
        # Go on: the very first step of the next piece diverges.
        node.set_parameters([Parameter('stop_time', value=sim.t + 20 * step)])
        for _ in range(200):
            rclpy.spin_once(node, timeout_sec=0.01)
            if sim.t > good * step:
                break
        assert node.pacing.totals['divergences'] >= 1
        assert not node.pacing.stalled, 'a divergence after progress is reset, not a stall'
        assert sim.t > good * step, 'the node resets to rest and integrates on'
    finally:
        node.destroy_node()
