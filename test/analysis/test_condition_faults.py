"""Seeded faults on the real model, seen by the condition-monitoring tools (issue 11).

* crack sidebands: a pinion tooth crack raises the housing-acceleration lines at
  f_mesh + n f_pinion (n = -3..3, n != 0) above the healthy run's by >= 40 dB already at
  severity 0.05, and every one of them grows with the severity;
* crack indicators: FM4 of the pinion TSA grows with the severity and the peak of the
  difference signal lies in the cracked tooth's angular sector.
"""

import numpy as np
import pytest

from gear_dyn_ros.analysis.nvh import condition as cd
from gear_dyn_ros.analysis.nvh import orders as od
from gear_dyn_ros.dynamics.spectrum import amplitude_spectrum
from gear_dyn_ros.model import GearParams, Simulator

FS = 51200.0
TOOTH = 5
SEVERITIES = (0.0, 0.05, 0.1, 0.2, 0.4)


def _run(omega_h: float, severity: float, seconds: float = 0.12):
    sim = Simulator(GearParams(omega_h=omega_h, pinion_fault_tooth=TOOTH,
                               pinion_fault_severity=severity), sample_rate=FS)
    sim.advance(0.05)                                 # transient gone
    return sim, sim.advance(seconds).samples


def test_crack_sidebands_rise_above_the_healthy_run_and_grow_with_severity():
    """omega_h = 1 (impacts every period), pinion x housing acceleration, Hann over 800 mesh
    periods = 100 pinion revolutions, so every sideband is a bin.  Measured (m/s^2, n = -3..3):
    healthy 0.003-0.023, s = 0.05: 4.4-7.4, then about proportional to s (0.4: 43-71)."""
    lines = []
    for s in SEVERITIES:
        sim, x = _run(1.0, s)
        f_mesh = sim.derived.mesh_frequency_hz
        spec = amplitude_spectrum(x.t, x.acc[:, 0], sim.derived.mesh_period, 800, x.t[0],
                                  max_ratio=1.5)
        sb = cd.spectrum_sidebands(spec.ratio * f_mesh, spec.amplitude, f_mesh, f_mesh / 8, 3)
        lines.append([sb[n] for n in (-3, -2, -1, 1, 2, 3)])
    lines = np.array(lines)
    margin_db = 20 * np.log10(lines[1:] / lines[0])
    assert np.all(margin_db[0] >= 40.0), margin_db
    assert np.all(np.diff(margin_db, axis=0) > 3.0), margin_db     # each step doubles s or so


@pytest.mark.parametrize('seed', [1, 2])
def test_crack_fm4_grows_with_severity_and_the_difference_signal_points_at_the_tooth(seed):
    """omega_h = 0.5, with sensor-like white noise of 10 % of the healthy channel's RMS (a
    noiseless healthy TSA has no difference signal to speak of: docs/reference/nvh.md).  Measured
    (seed 1): FM4 3.07, 4.34 (s = 0.1), 6.09, 6.69, 7.12 (s = 0.5); noiseless 2.57, 7.26 ...
    7.33.  The peak of |d| sits at index 184-186 of 256, inside tooth 5's sector [160, 192)."""
    fm4, noise_std = [], None
    sector = od.tooth_sector(TOOTH, 8, 256)
    for s in (0.0, 0.1, 0.2, 0.3, 0.5):
        _, x = _run(0.5, s)
        if noise_std is None:
            noise_std = 0.1 * np.std(x.acc[:, 0])
        rng = np.random.default_rng(seed)
        acc = x.acc[:, 0] + noise_std * rng.standard_normal(len(x))
        avg = od.tsa(acc, x.pinion_angle, 256)
        fm4.append(cd.indicators(avg, 8)['fm4'])
        if s > 0:
            peak = int(np.argmax(np.abs(cd.difference_signal(avg, 8))))
            assert sector.start <= peak < sector.stop, (s, peak)
    assert fm4[0] < 3.6, fm4                          # healthy: Gaussian noise, about 3
    assert fm4[1] > fm4[0] + 0.8 and np.all(np.diff(fm4) > 0.2), fm4
