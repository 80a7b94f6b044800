"""The lane-batched kernel reproduces the scalar kernel bit for bit, lane by lane."""

import numpy as np
import pytest

from gear_dyn_ros.model import GearParams, kernel, lanes
from gear_dyn_ros.model.derived import derive, pack, static_equilibrium
from gear_dyn_ros.model.layout import (C_EVENTS, C_POINCARE, C_STATUS, C_STEPS, EVENT_ROW,
                                       N_COUNTS, N_STATE, PHI, ROW, T_VALID)

LIMIT = 8.0
# Periodic, chaotic, impacting (single- and double-sided), bearing contact, diverging (beyond
# LIMIT), kinks stepped over (no splitting), a finer step: every lane has its own omega_h and
# step size.
MIX = [
    dict(omega_h=1.0),
    dict(omega_h=1.6),
    dict(omega_h=0.7, f_m=0.02, lambda_e=0.6),
    dict(omega_h=1.1, f_m=0.5, bearing_half_clearance=[40e-6] * 6),
    dict(omega_h=1.3, lambda_e=40.0),
    dict(omega_h=1.6, split_at_clearances=False),
    dict(omega_h=0.7, f_m=0.02, lambda_e=0.6, split_at_clearances=False),
    dict(omega_h=1.45, steps_per_period=384),
    dict(omega_h=0.55, zeta=0.02, f_m=0.05),
    dict(omega_h=0.5, f_m=0.0, lambda_e=2.0, half_backlash=5e-6),
    dict(omega_h=1.0, f_m=0.01, lambda_e=1.0, half_backlash=10e-6, steps_per_period=200),
    # every reading of the printed equations (docs/model.md), alone and together
    dict(omega_h=1.0, mesh_damping='in_contact'),
    dict(omega_h=0.7, f_m=0.02, lambda_e=0.6, mesh_damping='in_contact'),
    dict(omega_h=1.2, half_backlash=1e-5, lambda_e=0.6, mesh_damping='in_contact'),
    dict(omega_h=0.7, f_m=0.02, lambda_e=0.6, mesh_damping='in_contact',
         split_at_clearances=False),
    dict(omega_h=1.6, mesh_damping_factor=4),
    dict(omega_h=1.1, load_term='a6_f_m'),
    dict(omega_h=1.3, force_sign='printed'),
    dict(omega_h=0.9, f_m=0.03, lambda_e=0.8, mesh_damping_factor=4, load_term='a6_f_m',
         force_sign='printed', mesh_damping='in_contact'),
]


def _scalar(p: GearParams, y0: np.ndarray, chunks: int, n: int):
    """kernel.integrate in the same chunks; every section row, event row, end state."""
    carry = kernel.Carry(y0.copy(), np.zeros(N_STATE),
                         np.array([np.cos(y0[PHI]), np.sin(y0[PHI]), 0.0]), np.zeros(1))
    rows, evs, steps, status = [], [], 0, kernel.OK
    for _ in range(chunks):
        out = kernel.Outputs(np.empty((1, ROW)), np.empty((n // 8 + 4, ROW)),
                             np.empty((n * 30 + 200, EVENT_ROW)),
                             np.zeros(N_COUNTS, dtype=np.int64))
        kernel.integrate(carry, pack(p), kernel.Run(derive(p).step, n, 0.0, 0.0, True, LIMIT),
                         out)
        rows.append(out.poincare[:out.counts[C_POINCARE]])
        evs.append(out.events[:out.counts[C_EVENTS]])
        steps += int(out.counts[C_STEPS])
        status = int(out.counts[C_STATUS])
        if status == kernel.DIVERGED:
            break
    return np.concatenate(rows), np.concatenate(evs), carry, steps, status


@pytest.mark.parametrize('width', [len(MIX), 3 * len(MIX) + 2])
def test_each_lane_equals_the_scalar_kernel(width):
    plist = [GearParams(**MIX[k % len(MIX)]) for k in range(width)]
    y0 = np.stack([static_equilibrium(p) for p in plist])
    y0[:, 6] += np.linspace(-0.3, 0.3, width)      # lanes of one parameter set differ too
    carry = lanes.new_carry(y0)
    P = np.stack([pack(p) for p in plist])
    h = np.array([derive(p).step for p in plist])
    chunks, n = 3, 7 * 256 + 5                       # not a whole number of periods
    out = lanes.new_outputs(width, chunks * n // 8 + 4, chunks * n * 30 + 200)
    total = np.zeros(width, dtype=np.int64)
    for _ in range(chunks):
        lanes.advance(carry, P, lanes.LaneRun(h, n, True, False, LIMIT), out)
        total += out.steps
    kinds_seen = set()
    for k, p in enumerate(plist):
        rows, evs, ref, steps, status = _scalar(p, y0[k], chunks, n)
        assert carry.status[k] == status and total[k] == steps
        assert np.array_equal(carry.y[:, k], ref.y)
        assert np.array_equal(carry.dy[:, k], ref.dy)
        assert np.array_equal(carry.trig[:2, k], ref.trig[:2])
        assert carry.tau[k] == ref.tau[0]
        assert out.n_poincare[k] == len(rows)
        assert np.array_equal(out.poincare[k, :len(rows)], rows)
        assert out.n_events[k] == len(evs)
        assert np.array_equal(out.events[k, :len(evs)], evs)
        assert out.kinds[k].tolist() == np.bincount(evs[:, 1].astype(int),
                                                    minlength=kernel.N_KINDS).tolist()
        kinds_seen |= set(np.unique(evs[:, 1]).astype(int).tolist())
        assert ref.trig[T_VALID] == 1.0
    # the mix really exercises every path: divergence, all event kinds, long quiet lanes
    assert kernel.DIVERGED in carry.status.tolist() and kernel.OK in carry.status.tolist()
    assert kinds_seen == set(range(kernel.N_KINDS))


GATED_LIGHT = dict(f_m=0.02, lambda_e=0.6, omega_h=0.7, mesh_damping='in_contact')


@pytest.mark.parametrize('reading', [{}, GATED_LIGHT])
def test_statistics_are_the_step_end_mesh_force_and_accelerations(reading):
    p = GearParams(**dict(dict(omega_h=0.9), **reading))
    carry = lanes.new_carry(static_equilibrium(p)[None, :])
    n = 512
    out = lanes.new_outputs(1, 8)
    run = lanes.LaneRun(np.array([derive(p).step]), n, False, True, 1e3)
    lanes.advance(carry, pack(p)[None, :], run, out)
    # the same quantities from the Simulator's SI conversion of a step-end sample grid
    from gear_dyn_ros.model import Simulator
    sim = Simulator(p, sample_rate=0.0, events=False)
    d = derive(p)
    sim.set_sample_rate(d.omega_n / d.step)          # one sample per step end
    s = sim.advance(n * d.step / d.omega_n).samples
    f = s.mesh_force[1:n + 1] / (d.k_m * d.b_c)
    acc = s.acc[1:n + 1] / (d.b_c * d.omega_n ** 2)
    np.testing.assert_allclose(out.stats[0, lanes.S_FORCE_MAX], f.max(), rtol=1e-9)
    np.testing.assert_allclose(out.stats[0, lanes.S_FORCE_MIN], f.min(), rtol=1e-9)
    np.testing.assert_allclose(out.stats[0, lanes.S_ACC2], np.sum(acc ** 2), rtol=1e-9)
    assert out.stats[0, lanes.S_STEPS] == n


def test_the_lane_step_compiles_to_vector_arithmetic():
    """The SIMD pass really is SIMD on this host: its optimised IR does the RK4 arithmetic on
    LLVM vectors of doubles (any width the host's target picks; no instruction set named).

    Compiled afresh, without the cache: numba cannot inspect code loaded from its cache."""
    import re
    import numba as nb
    fresh = nb.njit(fastmath=kernel.FASTMATH)(lanes._vector_step.py_func)
    fresh.compile((nb.float64[::1], nb.float64))
    (ir,) = fresh.inspect_llvm().values()
    widths = re.findall(r'= f(?:mul|add|sub) <(\d+) x double>', ir)
    scalar = re.findall(r'= f(?:mul|add|sub) double ', ir)
    # one RK4 step is about 530 flops per lane: most of them must be vector operations
    assert len(widths) >= 100 and min(int(w) for w in widths) >= 2
    assert len(widths) > len(scalar)
    # codegen.simd_frame reached LLVM: the step's frame is realigned (aligned spills in every
    # process) and it asks for the host's widest vectors
    assert 'alignstack=64' in ir or 'alignstack(64)' in ir
    assert '"prefer-vector-width"="512"' in ir
