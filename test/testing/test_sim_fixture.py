"""gear_dyn_sim against the installed node: names, parameters, stepping, collecting, truth.

Every test here starts the real ``sim`` executable in a domain of its own and talks to it over
DDS; the expected values come from the node's own parameters, the scenario file (through the
offline driver's cursor, the node's rule of when a change applies) and the sample grids.
"""

import math
import signal

from gear_dyn_ros.model import GearParams
from gear_dyn_ros.scenario.files import resolve
from gear_dyn_ros.scenario.format import Scenario
from gear_dyn_ros.scenario.offline import ScenarioCursor
from gear_dyn_ros.testing.columns import SampleGap
from gear_dyn_ros.testing.sim import ParameterRefused, SimError
import numpy as np
import pytest

DAQ_RATE = 51200.0


def test_names_parameters_and_stepping(gear_dyn_sim, tmp_path):
    params = tmp_path / 'mine.yaml'
    params.write_text('/**:\n  ros__parameters:\n    lambda_e: 0.25\n    live_rate: 400.0\n')
    # an int for a double parameter is converted; the values beat the file
    sim = gear_dyn_sim({'omega_h': 1, 'live_rate': 800.0}, params_file=str(params),
                       namespace='rig1', name='gd2',
                       topics=['daq', 'mesh_state', 'clock', 'events'])
    assert sim.fqn == '/rig1/gd2'
    assert sim.topic('daq') == '/rig1/gd2/daq' and sim.topic('clock') == '/clock'
    assert ('gd2', '/rig1') in sim.session.node.get_node_names_and_namespaces()
    got = sim.get('omega_h', 'lambda_e', 'live_rate', 'paused', 'real_time_factor')
    assert got == {'omega_h': 1.0, 'lambda_e': 0.25, 'live_rate': 800.0, 'paused': True,
                   'real_time_factor': 0.0}

    held = sim.advance_to(0.1)
    assert 0.1 <= held < 0.1 + 1e-5                 # the first RK4 step boundary at/after t
    assert sim.get('stop_time') == {'stop_time': 0.1}
    assert sim.reports[-1].timing == 'holding at stop_time'

    daq = sim.collect('daq', until=0.1)
    k = np.arange(int(0.1 * DAQ_RATE))
    np.testing.assert_allclose(daq['t'], k / DAQ_RATE, rtol=0, atol=1e-12)
    assert set(daq) == {'t', 'pinion_accel_x', 'pinion_accel_y', 'pinion_accel_z',
                        'gear_accel_x', 'gear_accel_y', 'gear_accel_z', 'mesh_force'}
    assert np.all(np.isfinite(daq['mesh_force'])) and np.ptp(daq['mesh_force']) > 0
    # the live streams lag by their anti-alias delay: collect steps on until they are in
    mesh = sim.collect('mesh_state', until=0.1)
    assert sim.time > held
    assert set(mesh) == {'t', 'mesh_position', 'mesh_velocity', 'mesh_effort'}
    assert np.allclose(np.diff(mesh['t']), 1 / 800.0, rtol=0, atol=2e-9)
    clock = sim.collect('clock', until=0.1)
    np.testing.assert_allclose(clock['t'], np.arange(10) / 100.0, rtol=0, atol=1e-9)
    events = sim.collect('events', until=0.1)        # irregular: columns, no spacing check
    assert {'t', 'kind', 'channel'} <= set(events)

    sim.set(omega_h=1.1)
    assert sim.get('omega_h') == {'omega_h': 1.1}
    with pytest.raises(ParameterRefused, match='read-only'):
        sim.set(daq_rate=1000.0)
    now = sim.time
    assert sim.advance_to(0.05) == now               # no way back: stays where it holds
    with pytest.raises(KeyError, match="topics=\\[..., 'samples'\\]"):
        sim.collect('samples')
    assert sim.stop() == 0


def test_ground_truth_follows_the_scenario(gear_dyn_sim):
    sim = gear_dyn_sim(scenario='crack_growth.yaml')
    cursor = ScenarioCursor(Scenario.load(resolve('crack_growth.yaml'), GearParams()),
                            skip=())
    for t, faulty in ((0.5, False), (0.6, True)):
        held = sim.advance_to(t)
        truth = sim.ground_truth()
        cursor.pass_until(held)
        assert truth.time == pytest.approx(held, abs=1e-9)
        assert truth.faulty == faulty, truth
        assert truth.scenario == 'crack_growth'
        assert truth.scenario_time == pytest.approx(held, abs=1e-6)
        for name in ('pinion_fault_severity', 'pinion_fault_tooth'):
            assert truth.faults[name] == pytest.approx(cursor.values[name], rel=1e-5), name
        assert 'pinion_fault_severity' in truth.steps
    again = sim.ground_truth(fresh=True)            # a later report, the same held state
    assert again.time == truth.time and again.faults == truth.faults
    assert 'pinion_fault_severity=0.005' in again.active_faults
    assert sim.stop(signal.SIGTERM) == 0            # SIGTERM is an ordered shutdown too


def test_bad_start_is_one_clear_error(gear_dyn_sim):
    with pytest.raises(SimError, match='exited with status 2') as err:
        gear_dyn_sim({'omega_h': -1.0})
    assert 'omega_h' in str(err.value)


def test_collect_checks_the_sample_spacing(gear_dyn_sim):
    """A held stream is whole; a stream cut short of ``until`` is refused, not returned."""
    sim = gear_dyn_sim(topics=['daq'])
    daq = sim.collect('daq', until=0.02)
    assert len(daq) == int(0.02 * DAQ_RATE)
    # the node cannot go back, so a stream that ends early is a stream with a hole
    holed = daq.between(0.0, 0.01)
    holed.update({k: np.concatenate((v, daq[k][-10:])) for k, v in holed.items()})
    from gear_dyn_ros.testing.columns import check_spacing
    with pytest.raises(SampleGap, match=r'gap in the per-sample time: t jumps by'):
        check_spacing(holed, 1 / DAQ_RATE)
    assert sim.stop(signal.SIGKILL) == -signal.SIGKILL
    assert not math.isnan(sim.time)
