"""Seeded faults on the lane-batched kernel: each faulty lane equals the scalar kernel bit for
bit, next to healthy lanes and lanes with other faults, other teeth and other parameters."""

import numpy as np
import pytest
from test_model_lanes import _scalar, LIMIT

from gear_dyn_ros.model import GearParams, lanes
from gear_dyn_ros.model.derived import derive, pack, static_equilibrium

# Cracks, pitting and run-out of either gear, alone and together, at several severities, on
# impacting, chaotic and contact-bearing points; a healthy lane and a gated-damping lane share
# the blocks (the general SIMD pass).
FAULTY = [
    dict(omega_h=1.0, pinion_fault_severity=0.3, pinion_fault_tooth=3),
    dict(omega_h=1.6, pinion_fault_severity=0.05),
    dict(omega_h=0.7, f_m=0.02, lambda_e=0.6, gear_fault_severity=0.6, gear_fault_tooth=40),
    dict(omega_h=1.2, pinion_fault_severity=0.9, gear_fault_severity=0.4, gear_fault_tooth=0),
    dict(omega_h=1.0, pinion_pitting_amplitude=2e-6, pinion_pitting_tooth=5),
    dict(omega_h=0.9, gear_pitting_amplitude=1e-5, gear_pitting_width=0.1, gear_pitting_tooth=7),
    dict(omega_h=1.3, pinion_runout=2e-5, pinion_runout_phase=0.7),
    dict(omega_h=1.1, gear_runout=5e-5, f_m=0.5, bearing_half_clearance=[40e-6] * 6),
    dict(omega_h=1.6, pinion_fault_severity=0.2, pinion_pitting_amplitude=3e-6,
         gear_runout=1e-5, gear_runout_phase=-1.0, split_at_clearances=False),
    dict(omega_h=1.0),
    dict(omega_h=0.8, pinion_fault_severity=0.5, mesh_damping='in_contact'),
    dict(omega_h=1.3, gear_fault_severity=0.3, gear_fault_tooth=12, lambda_e=40.0),   # diverges
]


@pytest.mark.parametrize('width', [len(FAULTY), 2 * len(FAULTY) + 3])
def test_each_faulty_lane_equals_the_scalar_kernel(width):
    """Over 3 chunks of 7 periods and a bit (so the teeth in mesh change at every phase wrap and
    across chunk ends): end state, F, phase trigonometry, section points and events."""
    plist = [GearParams(**FAULTY[k % len(FAULTY)]) for k in range(width)]
    y0 = np.stack([static_equilibrium(p) for p in plist])
    y0[:, 6] += np.linspace(-0.3, 0.3, width)
    y0[:, 15] = np.arange(width) % 9                 # lanes start in different mesh cycles
    carry = lanes.new_carry(y0)
    P = np.stack([pack(p) for p in plist])
    h = np.array([derive(p).step for p in plist])
    chunks, n = 3, 7 * 256 + 5
    out = lanes.new_outputs(width, chunks * n // 8 + 4, chunks * n * 30 + 200)
    total = np.zeros(width, dtype=np.int64)
    for _ in range(chunks):
        lanes.advance(carry, P, lanes.LaneRun(h, n, True, False, LIMIT), out)
        total += out.steps
    for k, p in enumerate(plist):
        rows, evs, ref, steps, status = _scalar(p, y0[k], chunks, n)
        assert carry.status[k] == status and total[k] == steps, k
        assert np.array_equal(carry.y[:, k], ref.y), k
        assert np.array_equal(carry.dy[:, k], ref.dy), k
        assert np.array_equal(carry.trig[:2, k], ref.trig[:2]), k
        assert carry.tau[k] == ref.tau[0]
        assert out.n_poincare[k] == len(rows)
        assert np.array_equal(out.poincare[k, :len(rows)], rows), k
        assert out.n_events[k] == len(evs)
        assert np.array_equal(out.events[k, :len(evs)], evs), k
    assert lanes.DIVERGED in carry.status.tolist() and lanes.OK in carry.status.tolist()


def test_a_fault_changes_the_lane_and_healthy_neighbours_stay_bit_identical():
    """The same point healthy and cracked in one block: the crack changes the motion (so the
    lanes really carry it), and the healthy lane equals a healthy lane in an all-healthy block
    (the plain SIMD pass)."""
    base = GearParams(omega_h=1.6)
    plist = [base, base.with_changes(pinion_fault_severity=1e-6)]
    y0 = np.stack([static_equilibrium(p) for p in plist])
    h = np.array([derive(p).step for p in plist])
    run = lanes.LaneRun(h, 40 * 256, False, False, LIMIT)
    mixed = lanes.new_carry(y0)
    lanes.advance(mixed, np.stack([pack(p) for p in plist]), run, lanes.new_outputs(2, 8))
    healthy = lanes.new_carry(y0[:1])
    lanes.advance(healthy, np.stack([pack(base)]),
                  lanes.LaneRun(h[:1], 40 * 256, False, False, LIMIT), lanes.new_outputs(1, 8))
    assert np.array_equal(mixed.y[:, 0], healthy.y[:, 0])
    assert not np.array_equal(mixed.y[:14, 0], mixed.y[:14, 1])


@pytest.mark.parametrize('fault', [dict(pinion_fault_severity=0.8),
                                   dict(gear_fault_severity=0.5, gear_fault_tooth=1,
                                        pinion_pitting_amplitude=3e-6)])
def test_statistics_of_a_faulty_lane_are_its_step_end_mesh_force(fault):
    """The force statistics follow K (1 - s W) in the cycles of the cracked tooth: against the
    Simulator's SI mesh force (faults.stiffness_factor) on a step-end sample grid, over the
    first 2 periods (the faulty teeth mesh in cycles 0 and 1; longer, the sample grid drifts
    off the step ends)."""
    from gear_dyn_ros.model import Simulator
    p = GearParams(omega_h=0.9, **fault)
    d = derive(p)
    n = 512
    out = lanes.new_outputs(1, 8)
    lanes.advance(lanes.new_carry(static_equilibrium(p)[None, :]), pack(p)[None, :],
                  lanes.LaneRun(np.array([d.step]), n, False, True, 1e3), out)
    sim = Simulator(p, sample_rate=0.0, events=False)
    sim.set_sample_rate(d.omega_n / d.step)
    s = sim.advance(n * d.step / d.omega_n).samples
    f = s.mesh_force[1:n + 1] / (d.k_m * d.b_c)
    acc = s.acc[1:n + 1] / (d.b_c * d.omega_n ** 2)
    np.testing.assert_allclose(out.stats[0, lanes.S_FORCE_MAX], f.max(), rtol=1e-9)
    np.testing.assert_allclose(out.stats[0, lanes.S_FORCE_MIN], f.min(), rtol=1e-9)
    np.testing.assert_allclose(out.stats[0, lanes.S_ACC2], np.sum(acc ** 2), rtol=1e-9)
