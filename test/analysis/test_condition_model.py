"""Indicators on the real (healthy) model: the paper's mesh has no tooth identity.

With every fault off, the response at omega_h = 1 repeats every mesh period, so the pinion TSA
holds mesh orders 8 k only: no sidebands, a difference signal at the resampling-noise level.
This is the baseline the seeded faults of issue 11 will be compared against.
"""

import math

import numpy as np
import pytest

from gear_dyn_ros.analysis.nvh import condition as cd
from gear_dyn_ros.analysis.nvh import orders as od
from gear_dyn_ros.dynamics.spectrum import amplitude_spectrum
from gear_dyn_ros.model import GearParams, Simulator

FS = 51200.0
Z1 = 8


@pytest.fixture(scope='module')
def healthy():
    sim = Simulator(GearParams(omega_h=1.0), sample_rate=FS)
    sim.advance(0.05)                                    # transient gone
    s = sim.advance(0.1).samples
    phi_total = np.unwrap(s.phi)                        # the mesh counter, as the node will
    return s, phi_total, sim.derived.mesh_period


def test_healthy_pinion_tsa_has_only_mesh_orders(healthy):
    s, phi_total, _ = healthy
    pinion, _ = od.shaft_angles(phi_total)
    avg = od.tsa(s.acc[:, 0], pinion, 256)
    amp = cd.order_amplitudes(avg)
    mesh = amp[8::8].sum()
    assert mesh > 0
    other = np.delete(amp[1:], np.arange(7, amp.size - 1, 8))
    assert other.max() < 1e-3 * amp[8]
    ind = cd.indicators(avg, Z1)
    assert ind['sideband_level_factor'] < 1e-3
    diff = cd.difference_signal(avg, Z1)
    assert cd.rms(diff) < 1e-3 * cd.rms(avg.values - avg.values.mean())
    assert ind['difference_rms_ratio'] == pytest.approx(
        cd.rms(diff) / cd.rms(avg.values - avg.values.mean()), rel=1e-12)


def test_order_spectrum_agrees_with_the_time_spectrum_at_constant_speed(healthy):
    s, phi_total, period = healthy
    n_periods = 600
    spec_t = amplitude_spectrum(s.t, s.acc[:, 0], period, n_periods, s.t[0], max_ratio=3.0)
    sig = od.resample_to_angle(s.acc[:, 0], phi_total, 64)            # mesh angle: order 1
    spec_o = od.order_spectrum(sig)
    for k in (1, 2):
        assert spec_o.at(k) == pytest.approx(spec_t.amplitude[k * n_periods], rel=0.02), k
    assert spec_o.revolutions == pytest.approx((phi_total[-1] - phi_total[0]) / (2 * math.pi),
                                               abs=2)
