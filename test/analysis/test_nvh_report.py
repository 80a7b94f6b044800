"""The NVH part of analyze (analysis/nvh_report.py) on direct runs of the real model."""

from __future__ import annotations

import json
import math
import os

from gear_dyn_ros.analysis.nvh import condition, report as nvh_report
from gear_dyn_ros.dynamics.spectrum import amplitude_spectrum
from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.model.shafts import PhaseTracker
from gear_dyn_ros.scenario.format import Scenario
import numpy as np
import pytest

RUN_UP = """\
name: short_run_up
duration: 0.6
update_interval: 0.001
initial: {omega_h: 0.8}
timeline:
  omega_h:
    - {t: 0.1, ramp_to: 1.2, over: 0.5}
"""


@pytest.fixture(scope='module')
def steady():
    inp = nvh_report.simulate(GearParams(omega_h=1.0), 0.4)
    return inp, nvh_report.nvh_analysis(inp)


def test_both_shafts_see_the_mesh_tone_of_the_time_spectrum(steady):
    inp, rep = steady
    p, g = rep['shafts']['pinion'], rep['shafts']['gear']
    # the mesh tone is order z of each shaft: the same amplitude from both TSAs
    a_p = p['order_spectrum']['mesh_harmonics'][1]
    a_g = g['order_spectrum']['mesh_harmonics'][1]
    assert a_p == pytest.approx(a_g, rel=1e-4)
    assert p['indicators']['mesh_amplitude'] == pytest.approx(a_p, rel=1e-3)
    # ... and the amplitude the time-domain spectrum reads at the mesh frequency
    period = 1.0 / (inp.omega_n / (2 * math.pi))
    keep = inp.t >= rep['order_analysis_from_s']
    n = int((inp.t[keep][-1] - inp.t[keep][0]) / period) - 1
    spec = amplitude_spectrum(inp.t[keep], inp.signal[keep], period, n, inp.t[keep][0], 4.0)
    k = int(np.argmin(np.abs(spec.ratio - 1.0)))
    assert spec.amplitude[k] == pytest.approx(a_p, rel=0.02)


def test_healthy_gear_has_no_shaft_orders_and_a_residue_difference_signal(steady):
    _, rep = steady
    for name, s in rep['shafts'].items():
        ind = s['indicators']
        assert ind['difference_rms_ratio'] < 1e-3, name
        assert ind['sideband_level_factor'] < 1e-3, name
        assert all(a < 1e-4 * s['order_spectrum']['mesh_harmonics'][1]
                   for a in s['order_spectrum']['shaft_orders'].values())
        # the report's indicators are condition.indicators of the TSA it kept
        assert ind == condition.indicators(s['_tsa'], s['teeth'])
        assert np.array_equal(s['_difference'], condition.difference_signal(s['_tsa'],
                                                                            s['teeth']))
    assert rep['run_up'] is None
    json.dumps(nvh_report.public(rep))          # JSON-ready


def test_phase_tracker_equals_unwrapping_the_samples():
    sim = Simulator(GearParams(omega_h=1.3), sample_rate=51200.0)
    tracker = PhaseTracker(float(sim.state[14]), sim.tau)
    pulses, tracked, wrapped = [], [], []
    for d in (0.0013, 0.021, 0.0007, 0.03):         # pieces of any length
        c = sim.advance(d)
        tracked.append(tracker.at(c.samples.raw[:, 0], c.samples.phi, 1.3))
        wrapped.append(c.samples.phi)
        pulses.append(tracker.advance(sim.tau, float(sim.state[14]), 1.3,
                                      sim.derived.omega_n)[1])
    # the tracker's unwrapped phase is np.unwrap of the kernel's samples (to rounding)
    tracked = np.concatenate(tracked)
    assert np.allclose(tracked, np.unwrap(np.concatenate(wrapped)), rtol=0, atol=1e-9)
    assert tracked[-1] > 100.0
    # pulses: every revolution once, in order, at the closed-form time
    t = np.concatenate([p.t[p.kind == 6] for p in pulses])
    k = np.concatenate([p.revolution[p.kind == 6] for p in pulses])
    assert np.array_equal(k, np.arange(1, k.size + 1))
    w = 1.3 * sim.derived.omega_n
    assert np.allclose(t, 2 * math.pi * 8 * k / w, rtol=0, atol=1e-13)  # 0.1 ps


def test_run_up_scenario_writes_a_campbell_diagram(tmp_path):
    sc = Scenario.from_text(RUN_UP, GearParams(), source='short_run_up.yaml')
    inp = nvh_report.simulate(GearParams(), None, scenario=sc)
    # omega_h held at each sample equals the scenario on its 1 ms update grid
    grid = np.floor(inp.t[::997] / 1e-3 + 1e-9) * 1e-3
    assert np.allclose(inp.omega_h[::997], sc.schedule(grid)['omega_h'], rtol=0, atol=1e-12)
    rep = nvh_report.nvh_analysis(inp, str(tmp_path), 'short')
    ru = rep['run_up']
    assert ru is not None and os.path.getsize(tmp_path / ru['campbell_png']) > 10_000
    assert 0.8 <= ru['mesh_orders']['mesh x1']['peak_omega_h'] <= 1.2
    assert rep['omega_h_min'] == 0.8 and rep['omega_h_max'] == pytest.approx(1.2, abs=1e-3)
    # order tracking holds the mesh order through the run-up: a sharp line at order z
    spec = rep['shafts']['pinion']['order_spectrum']
    assert spec['mesh_harmonics'][1] > 100 * max(spec['mesh_sidebands'].values())


# A recording from before the shaft stream: neither ~/joint_states nor tacho pulses (the
# current fixtures have tacho pulses on ~/events, which the node always publishes).
FIXTURE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'fixtures',
                       'legacy_periodic_omega1.mcap')


def test_a_recording_without_shaft_angles_skips_the_nvh_part_only(tmp_path, capsys):
    from gear_dyn_ros.cli.analyze import main as analyze_main
    assert analyze_main([FIXTURE, '--nvh-only', '--out', str(tmp_path)]) == 2
    assert 'neither ~/joint_states nor tacho pulses' in capsys.readouterr().err
    assert analyze_main([FIXTURE, '--lyapunov-periods', '0', '--out', str(tmp_path)]) == 0
    report = json.loads((tmp_path / 'legacy_periodic_omega1_analysis.json').read_text())
    assert report['segments'] and 'tacho' in report['nvh']['skipped']
