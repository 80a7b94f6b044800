"""The offline scenario driver on the real Simulator: bit-reproducible, and it does its job."""

import math
import os
import warnings

import numpy as np
import pytest

from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.model.layout import R_MESH
from gear_dyn_ros.scenario.format import Scenario
from gear_dyn_ros.cli.scenario import main
from gear_dyn_ros.scenario.offline import run_scenario

EXAMPLES = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'scenarios')

LOADED = """\
name: ramp_with_load
duration: 0.03
update_interval: 0.0005
seed: 5
initial: {omega_h: 0.4}
timeline:
  omega_h:
    - {t: 0.001, ramp_to: 0.9, over: 0.02}
  load_torque:
    - {t: 0.0, random: {std: 3.0, correlation_time: 0.0005}}
    - {t: 0.005, sine: {amplitude: 4.0, frequency: 400.0}, until: 0.025}
  zeta:
    - {t: 0.0153, set: 0.1}
"""


def _run(text, **kw):
    return run_scenario(Scenario.from_text(text), Simulator(GearParams(), sample_rate=51200.0),
                        **kw)


def test_a_scenario_run_is_reproducible_bit_for_bit():
    a, b = _run(LOADED), _run(LOADED)
    assert len(a.raw) > 1000 and not a.diverged
    assert a.raw.tobytes() == b.raw.tobytes()
    assert a.applied == b.applied
    other = _run(LOADED.replace('seed: 5', 'seed: 6'))
    assert other.raw.shape == a.raw.shape and not np.array_equal(other.raw, a.raw)


def test_the_example_run_up_starts_reproducibly():
    scenario = Scenario.load(os.path.join(EXAMPLES, 'run_up.yaml'))
    runs = [run_scenario(scenario, duration=0.25) for _ in range(2)]
    assert runs[0].raw.tobytes() == runs[1].raw.tobytes()
    assert runs[0].applied[-1][1]['omega_h'] == pytest.approx(0.2 + 0.525 * 0.049, rel=1e-9)


def test_the_mesh_phase_follows_the_held_schedule():
    sim = Simulator(GearParams(), sample_rate=51200.0)
    run = run_scenario(Scenario.from_text(LOADED), sim)
    w = sim.derived.omega_n
    held = []
    for t0, changes in run.applied:
        if 'omega_h' in changes:
            held.append((t0, changes['omega_h']))
    # Phase advance = omega_n * integral of the held omega_h (sample and hold per chunk).
    edges = [t for t, _ in held] + [0.03]
    expected = w * sum(v * (edges[i + 1] - t) for i, (t, v) in enumerate(held))
    phi = np.unwrap(run.raw[:, 15])
    got = phi[-1] - phi[0] + w * 0.4 * (run.t[0] - run.t_offset)
    got += w * 0.9 * (run.t_offset + 0.03 - run.t[-1])
    step = 2 * math.pi / 256
    assert got == pytest.approx(expected, abs=step)
    unchanged = w * 0.4 * 0.03
    assert abs(expected - unchanged) > 100 * step           # the ramp did apply
    assert sim.params.zeta == 0.1
    assert [t for t, c in run.applied if c.get('zeta') == 0.1] == [0.0153]   # split there


def test_crack_growth_grows_a_crack_on_tooth_3():
    """The shipped example scripts the fault for real: healthy up to t = 0.5 s bit for bit,
    then a growing stiffness loss whose effect is largest while pinion tooth 3 meshes."""
    scenario = Scenario.load(os.path.join(EXAMPLES, 'crack_growth.yaml'))
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        run = run_scenario(scenario, duration=0.56, strict=True)
    assert run.unapplied == ()
    severities = [c['pinion_fault_severity'] for t, c in run.applied
                  if 'pinion_fault_severity' in c]
    assert len(severities) >= 5 and np.all(np.diff(severities) > 0)
    assert severities[-1] == pytest.approx(0.5 * 0.05 / 10.0)
    healthy = Simulator(GearParams(omega_h=1.0)).advance(0.56).samples
    n = min(len(healthy), run.acc.shape[0])
    before = run.t[:n] < 0.5
    assert np.array_equal(run.raw[:n][before], healthy.raw[:n][before])
    diff = np.abs(run.acc[:n, 0] - healthy.acc[:n, 0])
    tooth = np.fmod(run.raw[:n, R_MESH], 8)
    after = ~before
    assert diff[after].max() > 1e-3 * np.abs(healthy.acc[:n, 0]).max()
    per_tooth = [diff[after & (tooth == j)].max() for j in range(8)]
    assert int(np.argmax(per_tooth)) == 3, per_tooth


def test_command_line_writes_the_schedule(tmp_path):
    path = tmp_path / 's.yaml'
    path.write_text(LOADED)
    out = tmp_path / 'run.npz'
    assert main([str(path), '-o', str(out), '--duration', '0.01']) == 0
    data = np.load(out)
    assert data['raw'].shape[0] == data['t'].size > 400
    assert data['schedule_omega_h'][0] == pytest.approx(0.4)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('duration: 1\ninitial: {omega_x: 1}\n')
    with pytest.raises(SystemExit) as e:
        main([str(bad)])
    assert e.value.code == 2


def test_a_new_simulator_starts_at_rest_at_the_scenario_start():
    text = 'duration: 0.005\ninitial: {load_torque: 71.4, omega_h: 0.7, epsilon: 0.0}\n'
    scenario = Scenario.from_text(text, params=GearParams(lambda_e=0.0))
    assert scenario.start_params().f_m == pytest.approx(0.2, rel=1e-12)
    run = run_scenario(scenario)
    # No excitation (lambda_e = 0, epsilon = 0) and started in the static equilibrium: at rest.
    assert np.max(np.abs(run.raw[:, 8:15])) < 1e-9
    assert np.max(np.abs(run.raw[:, 7] - run.raw[0, 7])) < 1e-9
