"""examples/crack_detector against the installed node, through gear_dyn_ros.testing.

The detector runs as its own process (as a user's stack would) in the test's domain; the
node is stepped in simulation time (advance_to), so the verdicts do not depend on how fast
this machine is.  Ground truth two ways: the node's /diagnostics at every hold (coarse) and
the recording's /parameter_events (the exact time of every scripted change).
"""

import os
from pathlib import Path
import sys

from gear_dyn_ros.recording.reader import RunReader
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / 'examples' / 'crack_detector'
STATUS = 'crack_detector: pinion sidebands'
# The stated bound: the first WARN comes within this many pinion revolutions of the onset.
# Its budget: the ramp (0.05 per s) reaching the -90 dB threshold (about 0.002 severity, 40
# revolutions) plus up to two 32-revolution windows (the one that straddles the onset).
MAX_REVOLUTIONS = 100
OK, WARN = 0, 1                 # DiagnosticStatus levels (rclpy gives the byte as bytes)
STEP = 0.25                     # simulated s per advance_to


def start_detector(domain):
    env = {'PYTHONPATH': os.pathsep.join([str(EXAMPLE), os.environ.get('PYTHONPATH', '')])}
    remaps = ['-r', 'daq:=/gear_dyn/daq', '-r', 'joint_states:=/gear_dyn/joint_states']
    child = domain.spawn([sys.executable, '-m', 'crack_detector.detector', '--ros-args',
                          *remaps], name='detector', env=env)
    # Subscribed before the node exists: the node's writers match it when they are created.
    domain.wait_subscribed('/gear_dyn/daq', 'crack_detector')
    domain.wait_subscribed('/gear_dyn/joint_states', 'crack_detector')
    return child


def windows(domain):
    """The detector's verdicts so far: (level, {value name: float or str})."""
    out = []
    for _, status in domain.statuses(STATUS):
        level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
        values = {}
        for kv in status.values:
            try:
                values[kv.key] = float(kv.value)
            except ValueError:
                values[kv.key] = kv.value
        out.append((level, values))
    return out


def caught_up(domain, sim, child, t_last: float):
    """Wait until the detector has judged every complete window before ``t_last``."""
    def done():
        w = windows(domain)
        if not w:
            return False
        span = w[0][1]['window_end_s'] - w[0][1]['window_start_s']
        return w[-1][1]['window_end_s'] >= t_last - 1.05 * span

    def alive():
        assert child.running, child.log_tail()
    sim.session.wait(done, 300.0, 'the detector to judge the held data', alive)
    return windows(domain)


def run(domain, sim, child, t_end: float, stop_at_alarm: bool):
    """Step to ``t_end`` (or the first WARN); the ground truth at every hold and the
    detector's windows."""
    truths = []
    t = 0.0
    while t < t_end - 1e-9:
        t = min(t + STEP, t_end)
        sim.advance_to(t)
        truths.append(sim.ground_truth())
        daq = sim.collect('daq', until=t)
        w = caught_up(domain, sim, child, float(daq['t'][-1]))
        if stop_at_alarm and any(level == WARN for level, _ in w):
            break
    return truths, windows(domain), sim.collect('daq', until=sim.time)


def check_complete(w, daq):
    """The detector saw every DAQ sample: its windows start at the first sample, follow each
    other without a hole, and it found no gap."""
    period = 1.0 / 51200.0
    assert w[0][1]['window_start_s'] == pytest.approx(float(daq['t'][0]), abs=1e-12)
    for (_, a), (_, b) in zip(w, w[1:]):
        assert b['window_start_s'] - a['window_end_s'] == pytest.approx(period, rel=1e-6)
    assert all(v['gaps'] == 0 for _, v in w)


@pytest.mark.slow
def test_alarm_after_the_onset_within_the_stated_revolutions(
        gear_dyn_domain, gear_dyn_sim, tmp_path):
    child = start_detector(gear_dyn_domain)
    record = tmp_path / 'truth.mcap'
    sim = gear_dyn_sim({'record_topics': 'parameter_events', 'record_path': str(record)},
                       scenario='crack_growth.yaml', topics=['daq', 'joint_states'])
    truths, w, daq = run(gear_dyn_domain, sim, child, 1.5, stop_at_alarm=True)
    joints = sim.collect('joint_states', until=sim.time)
    assert sim.stop() == 0
    check_complete(w, daq)

    with RunReader(str(record)) as rec:
        changes = rec.parameter_changes()
    onset = min(t for t, c in changes if c.get('pinion_fault_severity', 0.0) > 0.0)
    # the two ground truths agree: healthy at every hold before the onset, faulty after it
    for truth in truths:
        assert truth.faulty == (truth.time >= onset), (truth, onset)
    assert any(not tr.faulty for tr in truths) and any(tr.faulty for tr in truths)

    alarms = [v for level, v in w if level == WARN]
    assert alarms, f'no alarm up to {sim.time:.3f} s; last verdict {w[-1]}'
    first = alarms[0]
    assert first['window_end_s'] > onset, (first, onset)
    assert all(level == OK for level, v in w if v['window_end_s'] < onset)
    f_pinion = float(np.mean(joints['pinion_velocity'])) / (2 * np.pi)
    assert first['pinion_hz'] == pytest.approx(f_pinion, rel=1e-3)
    revolutions = (first['window_end_s'] - onset) * f_pinion
    assert revolutions <= MAX_REVOLUTIONS, (revolutions, first, onset)
    print(f'onset {onset:.4f} s, first WARN at {first["window_end_s"]:.4f} s '
          f'({first["sideband_db"]:.1f} dB): {revolutions:.1f} pinion revolutions')


@pytest.mark.slow
def test_no_alarm_on_a_healthy_run(gear_dyn_domain, gear_dyn_sim):
    child = start_detector(gear_dyn_domain)
    sim = gear_dyn_sim({'omega_h': 1.0, 'pinion_fault_tooth': 3}, topics=['daq'])
    truths, w, daq = run(gear_dyn_domain, sim, child, 1.0, stop_at_alarm=False)
    assert sim.stop() == 0
    check_complete(w, daq)
    assert not any(tr.faulty for tr in truths)
    steady = [v for level, v in w if v['steady'] == 'True']
    assert len(steady) >= len(w) - 2, 'the detector never settled'
    assert all(level == OK for level, _ in w), [v for _, v in w]
    # a margin, not just "below": healthy leakage stays well under the threshold.  With the
    # housing transfer path and the accelerometer noise floor (both on by default) what a
    # healthy run shows in the sideband bins is that noise floor, about 10 dB under it.
    assert max(v['sideband_db'] for v in steady) <= steady[0]['threshold_db'] - 6.0
