"""A scripted run-up of the real model: the waterfall peak sits at the linear resonance.

In the linear limit (no clearances, epsilon = 0) the housing acceleration at the mesh order has
the amplitude omega_h^2 |Q(omega_h)| of the frequency response that test/model checks the
kernel against (test/model/matrix_reference.py, loaded by path).  A slow run-up scripted by a
scenario, analysed by the waterfall, must peak where that response peaks.
"""

import importlib.util
import math
import os

import numpy as np
import pytest

from gear_dyn_ros.analysis.nvh.campbell import campbell_png, waterfall
from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.scenario.format import Scenario
from gear_dyn_ros.scenario.offline import run_scenario

FS = 51200.0
RUN_UP = """\
name: linear_run_up
duration: 1.05
update_interval: 0.0005
initial: {omega_h: 0.8}
timeline:
  omega_h:
    - {t: 0.05, ramp_to: 1.6, over: 1.0}
"""


def _reference():
    path = os.path.join(os.path.dirname(__file__), '..', 'model', 'matrix_reference.py')
    spec = importlib.util.spec_from_file_location('nvh_matrix_reference', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_run_up_peak_sits_at_the_linear_resonance(tmp_path):
    p = GearParams(epsilon=0.0, half_backlash=0.0, bearing_half_clearance=[0.0] * 6)
    ref = _reference()
    grid = np.linspace(0.8, 1.6, 8001)
    response = [w * w * abs(ref.linear_response(p, w)[0]) for w in grid]   # pinion x
    expected = float(grid[int(np.argmax(response))])
    assert 0.9 < expected < 1.5                       # a resonance inside the sweep

    sim = Simulator(p, sample_rate=FS, events=False)
    scenario = Scenario.from_text(RUN_UP, params=p)
    run = run_scenario(scenario, sim)
    t = run.t - run.t_offset
    keep = t >= 0.05
    omega_h = scenario.schedule(t[keep])['omega_h']
    acc = run.acc[keep, 0]
    wf = waterfall(acc, FS, omega_h, segment=1024, overlap=0.5)
    hz = sim.derived.omega_n / (2 * math.pi)
    got = wf.peak_speed(hz, half_width=5)
    assert got == pytest.approx(expected, abs=0.02)
    # The amplitude along the order line matches the linear response in SI within 15 %.
    along = wf.along(hz, half_width=5)
    scale = sim.derived.b_c * sim.derived.omega_n ** 2
    i = int(np.argmax(along))
    assert along[i] == pytest.approx(max(response) * scale, rel=0.15)
    png = campbell_png(str(tmp_path / 'run_up.png'), wf, [('mesh x1', hz), ('mesh x2', 2 * hz)],
                       signal_label='pinion x acceleration [m/s^2]')
    assert os.path.getsize(png) > 10000
