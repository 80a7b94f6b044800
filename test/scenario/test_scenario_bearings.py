"""A scenario file grows a bearing defect: the shipped bearing_outer_race.yaml, run offline."""

import os
import warnings

import numpy as np
import pytest

from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.scenario.format import Scenario
from gear_dyn_ros.scenario.offline import run_scenario

EXAMPLES = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'scenarios')


def test_bearing_outer_race_scenario_grows_the_defect():
    """Healthy bit for bit until the ramp starts at 0.5 s, then growing severity and size."""
    scenario = Scenario.load(os.path.join(EXAMPLES, 'bearing_outer_race.yaml'))
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        run = run_scenario(scenario, duration=0.53, strict=True)
    assert run.unapplied == ()
    sev = [c['pinion_bearing_outer_severity'] for t, c in run.applied
           if 'pinion_bearing_outer_severity' in c]
    size = [c['pinion_bearing_outer_size'] for t, c in run.applied
            if 'pinion_bearing_outer_size' in c]
    assert len(sev) >= 2 and np.all(np.diff(sev) > 0) and np.all(np.diff(size) > 0)
    assert sev[-1] == pytest.approx(200.0 * 0.02 / 10.0)      # the last update, at 0.52 s
    healthy = Simulator(GearParams(omega_h=0.5)).advance(0.53).samples
    n = min(len(healthy), run.acc.shape[0])
    before = run.t[:n] < 0.5
    assert np.array_equal(run.raw[:n][before], healthy.raw[:n][before])
    assert not np.array_equal(run.raw[:n][~before], healthy.raw[:n][~before])
