"""Seeded faults and the mesh counter (issue 11) against independent solutions.

* the mesh counter unwraps the phase; shaft angles and teeth in mesh follow analysis.orders;
* every fault at once: RK4 keeps its fourth order (smooth case, as the core order test);
* every fault at once on the full nonlinear model against scipy's DOP853 on the independently
  assembled matrix form of matrix_reference.py, with the fault terms written here from their
  definitions (crack window, pitting bump differentiated numerically, run-out in explicit time);
* run-out against the linear frequency response (linear limit, and small amplitude in contact);
* chunking stays bit-identical with faults; validation of the fault parameters.
"""

import math

from matrix_reference import linear_response, MatrixModel
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_dyn_ros.analysis.nvh import orders
from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.model.derived import lane_table, pack

LINEAR = dict(half_backlash=0.0, bearing_half_clearance=[0.0] * 6)
ALL_FAULTS = dict(pinion_fault_tooth=1, pinion_fault_severity=0.5, gear_fault_tooth=2,
                  gear_fault_severity=0.3, pinion_pitting_tooth=3,
                  pinion_pitting_amplitude=0.3e-6, pinion_pitting_width=0.5,
                  gear_pitting_tooth=4, gear_pitting_amplitude=0.2e-6, gear_pitting_width=1.0,
                  pinion_runout=2e-6, pinion_runout_phase=0.5, gear_runout=5e-6,
                  gear_runout_phase=-1.0)


def test_mesh_counter_unwraps_the_phase_and_gives_shaft_angles_and_teeth():
    sim = Simulator(GearParams(omega_h=1.0), sample_rate=51200.0)
    chunk = sim.advance(0.02)
    s = chunk.samples
    w = sim.derived.omega_n
    # 0.9 rad per sample at omega_h = 1: np.unwrap can follow, and must agree.
    np.testing.assert_allclose(s.phi_total, np.unwrap(s.phi), rtol=0, atol=1e-9)
    np.testing.assert_allclose(s.phi_total, 1.0 * w * s.t, rtol=1e-12)
    assert np.all(s.mesh_cycle == np.floor(s.mesh_cycle)) and s.mesh_cycle[-1] > 100
    # Section point k ends mesh cycle k: phi = 0, counter k + 1, phi_total = 2 pi (k + 1).
    k = np.arange(1, len(chunk.poincare) + 1)
    assert np.array_equal(chunk.poincare.mesh_cycle, k.astype(float))
    assert np.array_equal(chunk.poincare.phi_total, 2 * np.pi * k)
    np.testing.assert_array_equal(s.pinion_angle, s.phi_total / 8)
    np.testing.assert_array_equal(s.gear_angle, s.phi_total / 41)
    # The analysis convention: tooth m mod z of each shaft meshes during cycle m.
    inner = (s.phi > 1e-6) & (s.phi < 2 * np.pi - 1e-6)
    assert np.array_equal(orders.tooth_in_mesh(s.pinion_angle, 8)[inner],
                          np.fmod(s.mesh_cycle, 8)[inner])
    assert np.array_equal(orders.tooth_in_mesh(s.gear_angle, 41)[inner],
                          np.fmod(s.mesh_cycle, 41)[inner])


def test_mesh_counter_where_unwrapping_cannot_follow_and_across_live_changes():
    """omega_h = 4 at 51.2 kHz: 3.6 rad per sample, beyond np.unwrap; phi_total still advances
    by omega dt per sample, also across a live change of omega_h and a reset."""
    sim = Simulator(GearParams(omega_h=4.0), sample_rate=51200.0)
    w = sim.derived.omega_n
    a = sim.advance(0.01).samples
    sim.set_params(omega_h=3.0)
    sim.reset()
    b = sim.advance(0.01).samples
    assert not np.allclose(np.diff(np.unwrap(a.phi)), 4.0 * w / 51200.0, rtol=1e-6)
    np.testing.assert_allclose(np.diff(a.phi_total), 4.0 * w / 51200.0, rtol=1e-9)
    np.testing.assert_allclose(np.diff(b.phi_total)[1:], 3.0 * w / 51200.0, rtol=1e-9)
    assert a.phi_total[-1] < b.phi_total[0] < a.phi_total[-1] + 4.0 * w / 51200.0 + 1e-9


def test_a_state_without_the_counter_starts_at_cycle_zero():
    rest = Simulator(GearParams()).state
    sim = Simulator(GearParams(), state=rest[:15])
    assert np.array_equal(sim.state, rest)
    rest[15] = 0.5
    with pytest.raises(ValueError, match='whole number'):
        Simulator(GearParams(), state=rest)


def test_chunking_is_bit_identical_with_every_fault_and_a_live_fault_change():
    """13 chunks against 1 (chaotic omega_h = 1.6), then a live change of the faults at the
    same step boundary in both and one more chunk: every row and event bit-identical."""
    p = GearParams(omega_h=1.6, **ALL_FAULTS)
    one, many = Simulator(p), Simulator(p)
    b = [many.advance(0.004 / 13) for _ in range(13)]
    # advance() rounds up to whole steps: half a step short of many's end is its step count.
    a = [one.advance((many.tau - 0.5 * many.step) / many.derived.omega_n)]
    assert one.tau == many.tau
    for sim, parts in ((one, a), (many, b)):
        sim.set_params(pinion_fault_severity=0.7, gear_runout_phase=2.0)
        parts.append(sim.advance(0.003))
    for attr in ('samples', 'poincare'):
        ra = np.concatenate([getattr(c, attr).raw for c in a])
        rb = np.concatenate([getattr(c, attr).raw for c in b])
        assert np.array_equal(ra, rb), attr
    assert np.array_equal(np.concatenate([c.events.t for c in a]),
                          np.concatenate([c.events.t for c in b]))
    assert np.array_equal(one.state, many.state)


def _end_state(p: GearParams, steps: int, periods: float) -> np.ndarray:
    sim = Simulator(p.with_changes(steps_per_period=steps), sample_rate=0.0, events=False)
    sim.advance_periods(periods)
    return sim.state[:14]


def test_rk4_stays_fourth_order_with_every_fault():
    """The crack window and the pitting bump are C7 where they switch teeth or end, run-out is
    smooth: the error ratio per step halving stays ~16 (measured 16.2, 16.2, 15.9)."""
    p = GearParams(**LINEAR, **ALL_FAULTS)
    ref = _end_state(p, 4096, 12)
    errors = [np.max(np.abs(_end_state(p, n, 12) - ref)) for n in (32, 64, 128, 256)]
    ratios = [errors[i] / errors[i + 1] for i in range(3)]
    assert all(13.0 < r < 19.0 for r in ratios), (errors, ratios)
    healthy = _end_state(GearParams(**LINEAR), 4096, 12)
    assert np.max(np.abs(ref - healthy)) > 1e3 * errors[1]          # the faults act


# -- an independent statement of the fault terms, in explicit time ------------------------------

def _bump(phi: float, width: float) -> float:
    c0 = -math.cos(math.pi * width)
    return (max(c0 - math.cos(phi), 0.0) / (1.0 + c0)) ** 8


def _bump_dd(phi: float, width: float, h: float = 1e-3) -> float:
    """d2B/dphi2 by the fourth-order central difference (not the kernel's closed form)."""
    f = [_bump(phi + k * h, width) for k in (-2, -1, 0, 1, 2)]
    return (-f[0] + 16 * f[1] - 30 * f[2] + 16 * f[3] - f[4]) / (12 * h * h)


class FaultyMatrixModel(MatrixModel):
    """matrix_reference's model plus the faults of docs/explanation/model.md, by their
    definitions."""

    def __call__(self, tau: float, y: np.ndarray) -> np.ndarray:
        p = self.p
        w = p.omega_h
        total = w * tau
        m = math.floor(total / (2 * math.pi))
        phi = total - 2 * math.pi * m
        s = [0.0, 0.0]
        for j, (body, z) in enumerate((('pinion', 8), ('gear', 41))):
            if m % z == getattr(p, f'{body}_fault_tooth'):
                s[j] = getattr(p, f'{body}_fault_severity')
        crack = (1 - s[0]) * (1 - s[1])             # at the window's peak
        window = math.sin(phi / 2) ** 8
        k_t = (1.0 - p.epsilon * math.cos(phi)) * (1.0 - (1.0 - crack) * window)
        te_dd = 0.0                                 # d2e/dtau2 of the transmission errors
        for body, z in (('pinion', 8), ('gear', 41)):
            if m % z == getattr(p, f'{body}_pitting_tooth'):
                te_dd += (getattr(p, f'{body}_pitting_amplitude') * w * w
                          * _bump_dd(phi, getattr(p, f'{body}_pitting_width')))
            r = getattr(p, f'{body}_runout')
            te_dd -= r * (w / z) ** 2 * math.sin(total / z + getattr(p, f'{body}_runout_phase'))
        te_dd /= p.characteristic_length
        q, v = y[:7], y[7:]
        fq = np.where(q > self.b, q - self.b, np.where(q < -self.b, q + self.b, 0.0))
        force = np.zeros(7)
        force[6] = p.f_m + p.lambda_e * w ** 2 * math.sin(phi) - te_dd
        rhs = force - self.c @ v - (self.kb + k_t * self.mesh_col) @ fq
        return np.concatenate([v, self.m_inv @ rhs])


def test_full_model_with_every_fault_agrees_with_scipy_dop853():
    """Nonlinear model at omega_h = 1 (impacts every period), 20 periods: the faulty teeth of
    both shafts all mesh in the first 20 cycles.  Tolerance as the healthy test: 1e-7 b_c."""
    p = GearParams(omega_h=1.0, **dict(ALL_FAULTS, pinion_pitting_amplitude=2e-6,
                                       gear_pitting_amplitude=1e-6))
    sim = Simulator(p, sample_rate=0.0)
    y0 = sim.state
    section = sim.advance_periods(20.5).poincare
    assert len(section) == 20
    sol = solve_ivp(FaultyMatrixModel(p), (0.0, section.tau[-1]), y0[:14], method='DOP853',
                    rtol=1e-11, atol=1e-13, t_eval=section.tau, max_step=0.05)
    assert sol.success
    np.testing.assert_allclose(section.coords, sol.y[:7].T, rtol=0, atol=1e-7)
    np.testing.assert_allclose(section.velocities, sol.y[7:].T, rtol=0, atol=1e-7)
    healthy = Simulator(GearParams(omega_h=1.0), sample_rate=0.0).advance_periods(20.5)
    assert np.max(np.abs(healthy.poincare.coords - section.coords)) > 1e-2   # faults act


def _line(samples, omega: float, n: int) -> np.ndarray:
    """Complex amplitude at dimensionless frequency omega of the coordinates (first n rows)."""
    tau = samples.tau[:n]
    return 2.0 * np.mean(samples.coords[:n] * np.exp(-1j * omega * tau)[:, None], axis=0)


@pytest.mark.parametrize('body, z, psi', [('pinion', 8, 0.7), ('gear', 41, -1.2)])
@pytest.mark.parametrize('case', ['linear_limit', 'small_in_contact'])
def test_runout_line_matches_the_linear_frequency_response(body, z, psi, case):
    """The line at the shaft frequency omega_h / z: linear limit (zero clearances, eps = 0, the
    static transmission error still on: superposition), and the default clearances at small
    amplitude (lambda = eps = 0: every contact stays closed, so the model is linear about its
    static deflection).  Stated tolerance: 1e-6 of the expected amplitude (measured 1e-9 to
    2e-8 in the linear limit)."""
    run_out = 1e-6 if case == 'linear_limit' else 1e-7
    kw = dict(LINEAR) if case == 'linear_limit' else dict(lambda_e=0.0)
    p = GearParams(epsilon=0.0, omega_h=1.0, **kw,
                   **{f'{body}_runout': run_out, f'{body}_runout_phase': psi})
    sim = Simulator(p, sample_rate=0.0)
    sim.advance_periods(600)                      # slowest bearing mode decays ~exp(-0.009 tau)
    per_period = 16
    sim.set_sample_rate(per_period * sim.derived.omega_n / (2 * math.pi))
    chunk = sim.advance_periods(41 * 8)           # 41 pinion and 8 gear revolutions
    if case == 'small_in_contact':
        assert len(chunk.events) == 0             # no contact opens: the linear regime
    omega = 1.0 / z
    got = _line(chunk.samples, omega, 41 * 8 * per_period)
    # r (w/z)^2 sin(w tau / z + psi): linear_response's forcing lambda w^2 sin(w tau), times
    # exp(i psi), with lambda = r / b_c.
    want = linear_response(p.with_changes(lambda_e=run_out / p.characteristic_length),
                           omega) * np.exp(1j * psi)
    for coord in (6, 0, 4):                       # mesh, pinion x, gear y
        assert abs(got[coord] - want[coord]) < 1e-6 * abs(want[coord]), (coord, got, want)


def test_fault_parameters_are_validated_and_live():
    for bad, match in ((dict(pinion_fault_tooth=8), r'pinion_fault_tooth: 8 outside'),
                       (dict(gear_fault_tooth=-1), 'gear_fault_tooth'),
                       (dict(pinion_fault_tooth=2.0), 'expected an integer'),
                       (dict(gear_fault_severity=1.0), r'outside \[0, 1\)'),
                       (dict(pinion_pitting_width=0.01), 'several RK4 steps'),
                       (dict(gear_pitting_amplitude=-1e-6), 'gear_pitting_amplitude'),
                       (dict(pinion_runout=2e-3), 'pinion_runout'),
                       (dict(gear_runout_phase=7.0), 'gear_runout_phase')):
        with pytest.raises(ValueError, match=match):
            GearParams().with_changes(**bad)
    sim = Simulator(GearParams())
    sim.advance(0.001)
    state = sim.state
    sim.set_params(pinion_fault_severity=0.3, gear_runout=1e-6)   # live, state untouched
    assert np.array_equal(sim.state, state)
    # the lanes carry the faults (test_model_lanes_faults.py): a faulty set is no longer refused
    faulty = [GearParams(), GearParams(gear_runout=1e-6)]
    assert np.array_equal(lane_table(faulty, 'sweep'), np.stack([pack(p) for p in faulty]))


def test_a_change_undone_before_the_next_step_leaves_the_run_bit_identical():
    """The node sets parameters between chunks; a change set and undone (or a no-op set) before
    any step must leave the run as it was.  Recomputing F(y) would not: after a step split at
    an impact it was made with libm's cos/sin, the carried pair is the rotated one (this broke
    the node's stream-equals-reference test whenever its pause fell after such a step)."""
    p = GearParams(omega_h=1.0)
    a = Simulator(p).advance(0.006).samples.raw

    def stepped(between) -> np.ndarray:
        sim = Simulator(p)
        h = sim.step / sim.derived.omega_n
        parts = []
        while sim.t < 0.004:
            parts.append(sim.advance(0.5 * h).samples.raw)        # one step per call
            between(sim)
        parts.append(sim.advance(0.006 - sim.t).samples.raw)
        return np.concatenate(parts)

    def undone(sim):
        sim.set_params(f_m=0.12, pinion_fault_severity=0.3)
        sim.set_params(f_m=0.1, pinion_fault_severity=0.0)

    b = stepped(undone)
    assert b.shape == a.shape and np.array_equal(a, b)
    # The premise: F(y) recomputed after every step (reset to the same state) does differ.
    c = stepped(lambda sim: sim.reset(sim.state))
    assert c.shape == a.shape and not np.array_equal(a, c)
