"""Simulator behaviour: chunking, live changes, dense output, events, divergence."""

import math

import numpy as np
import pytest

from gear_dyn_ros.model import GearParams, KIND_NAMES, Simulator


def test_chunking_is_bit_identical():
    p = GearParams(omega_h=1.6)                       # chaotic: any difference would grow
    whole = Simulator(p).advance(0.01)
    sim = Simulator(p)
    parts = [sim.advance(0.01 / 13) for _ in range(13)]
    raw = np.concatenate([c.samples.raw for c in parts])
    n = min(len(raw), len(whole.samples))
    assert n > 500
    assert np.array_equal(raw[:n], whole.samples.raw[:n])
    times = np.concatenate([c.events.t for c in parts])
    assert np.array_equal(times, whole.events.t[:len(times)])


def test_samples_on_an_absolute_grid_not_a_multiple_of_the_step():
    sim = Simulator(GearParams(), sample_rate=51200.0)
    s = sim.advance(0.002).samples
    k = np.arange(len(s))
    np.testing.assert_allclose(s.t, k / 51200.0, rtol=0, atol=1e-15)
    assert len(s) == 103                  # t = 0 .. 0.002 inclusive, plus the overshoot step
    assert s.t[-1] <= sim.t


def test_dense_output_matches_a_direct_step_grid():
    """Hermite samples agree with the state of a run whose steps land on the sample times."""
    p = GearParams(omega_h=1.0)
    sim = Simulator(p, sample_rate=0.0)
    period = 2 * math.pi / sim.derived.omega_n
    sim.set_sample_rate(1.0 / (period / 8))       # 8 samples per period: every 32nd step end
    s = sim.advance_periods(5).samples
    sim2 = Simulator(p, sample_rate=3.0 / period)  # 3 per period: between step ends
    s2 = sim2.advance_periods(5).samples
    assert len(s2) >= 15
    # the 8-per-period samples fall on step ends; interpolating the 3-per-period grid must
    # agree with a finer run to RK4 accuracy
    fine = Simulator(p.with_changes(steps_per_period=2048), sample_rate=3.0 / period)
    s3 = fine.advance_periods(5).samples
    np.testing.assert_allclose(s2.coords, s3.coords[:len(s2)], atol=1e-6)
    assert len(s) >= 40
    # The step-end samples equal the states of a run stopped every 32 steps (no output).
    stepped = Simulator(p, sample_rate=0.0)
    ends = [stepped.state]
    for _ in range(len(s) - 1):
        stepped.advance(32 * stepped.step / stepped.derived.omega_n)
        ends.append(stepped.state)
    np.testing.assert_allclose(s.raw[:, 1:15], np.array(ends)[:, :14], rtol=0, atol=1e-12)


def test_live_change_keeps_state_and_phase_continuous():
    p = GearParams(omega_h=1.0)
    sim = Simulator(p, sample_rate=200000.0)
    before = sim.advance(0.003)
    state = sim.state
    sim.set_params(omega_h=1.5, f_m=0.2)
    assert np.array_equal(sim.state, state)           # a change never touches the state
    after = sim.advance(0.003)
    # Across the boundary the trajectory is continuous: last/first samples differ by what
    # 1/200 kHz of motion allows, and the phase advances by at most omega_h dt.
    dtau = sim.derived.omega_n / 200000.0
    s0, s1 = before.samples, after.samples
    gap = s1.coords[0] - s0.coords[-1]
    speed = np.max(np.abs(np.vstack([s0.velocities[-1], s1.velocities[0]])), axis=0)
    assert np.all(np.abs(gap) <= 1.5 * speed * dtau + 1e-12)
    dphi = (s1.phi[0] - s0.phi[-1]) % (2 * math.pi)
    assert 0.0 < dphi <= 1.5 * dtau + 1e-12
    # The new frequency is in force: successive section points are 2 pi / 1.5 apart in tau.
    taus = after.poincare.tau
    np.testing.assert_allclose(np.diff(taus), 2 * math.pi / 1.5, rtol=1e-9)


def test_structural_and_invalid_changes_leave_the_simulator_untouched():
    sim = Simulator(GearParams())
    sim.advance(0.001)
    state, params = sim.state, sim.params
    with pytest.raises(ValueError, match='structural'):
        sim.set_params(gear_mass=6.0)
    with pytest.raises(ValueError, match='finite'):
        sim.set_params(omega_h=float('inf'))
    assert sim.params == params
    assert np.array_equal(sim.state, state)


def test_impact_events_agree_with_a_fine_step_reference():
    p = GearParams(omega_h=1.0)
    coarse = Simulator(p, sample_rate=0.0).advance_periods(30).events
    fine = Simulator(p.with_changes(steps_per_period=4096), sample_rate=0.0)
    ref = fine.advance_periods(30).events
    assert len(coarse) == len(ref) >= 40
    assert np.array_equal(coarse.kind, ref.kind)
    period = 2 * math.pi / fine.derived.omega_n
    # Stated tolerance: event times within 1e-6 mesh periods, velocities within 1e-5 m/s.
    np.testing.assert_allclose(coarse.t, ref.t, rtol=0, atol=1e-6 * period)
    np.testing.assert_allclose(coarse.velocity, ref.velocity, rtol=0, atol=1e-5)
    names = set(coarse.names())
    assert {'drive_contact_loss', 'drive_impact'} <= names
    impacts = coarse.kind == [k for k, v in KIND_NAMES.items() if v == 'drive_impact'][0]
    assert np.all(coarse.velocity[impacts] > 0)       # re-contact: D rising through +b


def test_event_crossing_is_at_the_clearance():
    """Event times are where delta crosses +-b in a finer run's samples (dense output, not
    the event locator), with the kind the crossing direction implies."""
    p = GearParams(omega_h=1.0)
    sim = Simulator(p, sample_rate=0.0)
    chunk = sim.advance_periods(10)
    ev = chunk.events
    mesh = ev.channel == 0
    assert mesh.sum() >= 10
    fine = Simulator(p.with_changes(steps_per_period=4096),
                     sample_rate=8192 / sim.derived.mesh_period)
    s = fine.advance_periods(10).samples
    names = ev.names()
    for i in np.flatnonzero(mesh):
        level = ev.position[i]
        assert abs(abs(level) - p.half_backlash) < 1e-12 * p.half_backlash
        g = s.delta - level
        k = np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:]))
        # the crossing of the fine samples nearest to the event, linearly interpolated
        j = k[np.argmin(np.abs(s.t[k] - ev.t[i]))]
        t_cross = s.t[j] - g[j] * (s.t[j + 1] - s.t[j]) / (g[j + 1] - g[j])
        assert abs(t_cross - ev.t[i]) < 1e-5 * sim.derived.mesh_period, (i, names[i])
        rising = g[j + 1] > 0
        want = {(True, True): 'drive_impact', (True, False): 'drive_contact_loss',
                (False, True): 'back_release', (False, False): 'back_impact'}
        assert names[i] == want[(level > 0, bool(rising))]
        assert np.sign(ev.velocity[i]) == (1 if rising else -1)


def test_divergence_is_reported_and_state_stays_finite():
    sim = Simulator(GearParams(), divergence_limit=4.5)   # D ~ 4.1..5: trips within a period
    chunk = sim.advance(0.01)
    assert chunk.diverged
    assert np.all(np.isfinite(sim.state))
    assert np.all(np.isfinite(chunk.samples.raw))
    sim.reset()
    assert sim.state[6] == pytest.approx(Simulator(GearParams()).state[6])


@pytest.mark.parametrize('r1,r2,t1,on_grid', [
    (25600.0, 51200.0, 0.01, True),     # faster: every old sample time is on the new grid
    (51200.0, 51200.0, 0.01, True),     # the same rate set again: the grid must not move
    (51200.0, 12800.0, 0.01, True),     # slower, the last sample on the new grid
    (51200.0, 12800.0, 0.0101, False),  # slower, the last sample between new grid points
])
def test_sample_grid_continues_across_a_live_rate_change(r1, r2, t1, on_grid):
    """After ``set_sample_rate(r2)`` the grid restarts one new period after the last sample
    emitted: t_last + k / r2, k = 1, 2, ..., with no missing first point.  Where t_last lies on
    the r2 grid, that is the absolute grid k / r2 of a run sampled at r2 from the start, and
    the samples are that run's: bit for bit where the two grids give the same tau, to the
    rounding of tau elsewhere (the state between step ends does not depend on the grid)."""
    p = GearParams(omega_h=1.6)
    sim = Simulator(p, sample_rate=r1)
    t_last = float(sim.advance(t1).samples.t[-1])
    sim.set_sample_rate(r2)
    after = sim.advance(0.01).samples
    k = np.arange(1, len(after) + 1)
    assert len(after) >= 100
    np.testing.assert_allclose(after.t, t_last + k / r2, rtol=0, atol=1e-12)
    assert sim.t - after.t[-1] < 1.0 / r2           # none missing at the end either
    k_last = t_last * r2
    assert (abs(k_last - round(k_last)) < 1e-9) is on_grid
    if not on_grid:
        return
    direct = Simulator(p, sample_rate=r2).advance(t1 + 0.01).samples
    ref = direct.raw[int(round(k_last)) + 1:]
    assert len(ref) == len(after)
    np.testing.assert_allclose(after.t, (round(k_last) + k) / r2, rtol=0, atol=1e-12)
    tau, ref_tau = after.raw[:, 0], ref[:, 0]
    assert np.all(np.abs(tau - ref_tau) <= 2 * np.spacing(ref_tau))
    same = tau == ref_tau
    assert np.count_nonzero(same) >= len(after) // 2
    assert np.array_equal(after.raw[same], ref[same])
    scale = np.max(np.abs(ref), axis=0)
    assert np.all(np.abs(after.raw - ref) <= 1e-11 * scale)


def test_a_rate_set_before_the_first_step_keeps_the_grid_at_zero():
    sim = Simulator(GearParams(), sample_rate=25600.0)
    sim.set_sample_rate(51200.0)                    # nothing emitted yet: no last sample
    s = sim.advance(0.002).samples
    np.testing.assert_allclose(s.t, np.arange(len(s)) / 51200.0, rtol=0, atol=1e-15)
    assert len(s) == 103


@pytest.mark.parametrize('r1', [1000.0, 1.0])
def test_after_a_single_sample_the_new_grid_starts_one_new_period_later(r1):
    sim = Simulator(GearParams(), sample_rate=r1)
    assert len(sim.advance(2e-5).samples) == 1      # only t = 0
    sim.set_sample_rate(20000.0)                    # 1 / r2 = 5e-5 s: still ahead
    s = sim.advance(1e-3).samples
    np.testing.assert_allclose(s.t, np.arange(1, len(s) + 1) / 20000.0, rtol=0, atol=1e-15)
    assert len(s) == 20


def test_samples_switched_off_live_and_on_again():
    sim = Simulator(GearParams(), sample_rate=51200.0)
    sim.advance(0.001)
    sim.set_sample_rate(0.0)
    assert len(sim.advance(0.001).samples) == 0
    t_on = sim.t                                    # no last sample: the grid starts now
    sim.set_sample_rate(51200.0)
    s = sim.advance(0.001).samples
    np.testing.assert_allclose(s.t, t_on + np.arange(len(s)) / 51200.0, rtol=0, atol=1e-15)
    assert len(s) == 52
    sim.set_sample_rate(0.5)                        # next sample 2 s after the last one
    assert len(sim.advance(0.001).samples) == 0


@pytest.mark.parametrize('bad', [-1.0, float('inf'), float('nan')])
def test_a_refused_sample_rate_changes_nothing(bad):
    sim = Simulator(GearParams(), sample_rate=51200.0)
    sim.advance(0.001)
    with pytest.raises(ValueError, match='sample_rate'):
        sim.set_sample_rate(bad)
    assert sim.sample_rate == 51200.0
    s = sim.advance(0.001).samples
    np.testing.assert_allclose(s.t, np.arange(52, 52 + len(s)) / 51200.0, rtol=0, atol=1e-15)


@pytest.mark.xfail(strict=True, reason='model/simulator.py: a new grid point behind the state '
                   'is extrapolated from the next step (a known defect, not fixed here)')
def test_a_new_grid_point_behind_the_state_is_never_extrapolated():
    """A faster rate can put the new grid's first point between the last sample and the state
    (0.01 + 1/51200 s < t = 0.01003 s).  The kernel writes a grid point wherever it falls, so
    it comes out of the next step's Hermite cubic, extrapolated some 20 steps back, and not from
    the trajectory: delta off by 6e-4 relative.  Every sample emitted must be the trajectory's
    (a direct run's at the same grid point), whichever grid points a fix chooses to emit."""
    p = GearParams(omega_h=1.6)
    sim = Simulator(p, sample_rate=25600.0)
    t_last = float(sim.advance(0.01003).samples.t[-1])
    assert t_last + 1.0 / 51200.0 < sim.t
    sim.set_sample_rate(51200.0)
    after = sim.advance(0.001).samples
    direct = Simulator(p, sample_rate=51200.0).advance(0.01103).samples
    k = np.rint(after.t * 51200.0).astype(int)
    np.testing.assert_allclose(after.t, k / 51200.0, rtol=0, atol=1e-12)
    keep = k < len(direct)
    assert np.count_nonzero(keep) >= 40
    ref = direct.raw[k[keep]]
    assert np.all(np.abs(after.raw[keep] - ref) <= 1e-11 * np.max(np.abs(ref), axis=0))
