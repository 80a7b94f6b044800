"""Every reading of the printed equations, against the independent matrix form.

The readings (docs/model.md): ``mesh_damping_factor`` 2 | 4 (the printed "2[... 2 zeta_m a6]"),
``load_term`` f_m | a6_f_m (the mesh row's right-hand side), ``force_sign`` consistent |
printed, ``mesh_damping`` always | in_contact (damping only while the teeth touch).  Each is
checked against ``matrix_reference.solve`` (DOP853 on the matrix form, written from the
readings' documented meaning), by the change it makes to the right-hand side, and, for the
gated damping, by what the published mesh force does inside the backlash and by the work
balance of every coordinate.
"""

import math

from matrix_reference import solve
import numpy as np
import pytest

from gear_dyn_ros.model import describe, GearParams, kernel, Simulator, static_equilibrium
from gear_dyn_ros.model.derived import derive, pack
from gear_dyn_ros.model.layout import N_STATE

LIGHT = dict(omega_h=0.7, f_m=0.02, lambda_e=0.6)                 # long flights apart
DOUBLE_SIDED = dict(omega_h=1.2, half_backlash=1e-5, lambda_e=0.6)  # back-side impacts too
READINGS = {
    'default': {},
    'damping_factor_4': dict(mesh_damping_factor=4),
    'load_a6_f_m': dict(load_term='a6_f_m'),
    'printed_sign': dict(force_sign='printed'),
    'in_contact': dict(mesh_damping='in_contact'),
    'all_non_default': dict(mesh_damping_factor=4, load_term='a6_f_m', force_sign='printed',
                            mesh_damping='in_contact'),
}
# Where the motion is more sensitive (the default reading too differs by 6e-7 from DOP853
# after 10 periods at 256 steps): 1024 steps per period over 4 periods.
SENSITIVE = {
    'in_contact_light': dict(LIGHT, mesh_damping='in_contact'),
    'in_contact_double_sided': dict(DOUBLE_SIDED, mesh_damping='in_contact'),
}


def _against_reference(p: GearParams, periods: int, rtol: float) -> None:
    sim = Simulator(p, sample_rate=0.0)
    y0 = sim.state
    chunk = sim.advance_periods(periods + 0.5)
    section = chunk.poincare
    assert len(section) == periods
    ref = solve(p, y0[:14], section.tau, rtol=rtol, atol=rtol * 1e-2)
    np.testing.assert_allclose(section.coords, ref[:7].T, rtol=0, atol=1e-7)
    np.testing.assert_allclose(section.velocities, ref[7:].T, rtol=0, atol=1e-7)
    mesh = chunk.events.channel == 0
    assert np.count_nonzero(mesh) >= periods - 1    # the teeth really part and meet again


@pytest.mark.parametrize('name', sorted(READINGS))
def test_each_reading_agrees_with_the_matrix_reference(name):
    """Section points over 10 mesh periods (omega_h = 1, impacts every period) within 1e-7 b_c
    (coordinates and velocities) of DOP853 at rtol 1e-11 on the matrix form with the same
    reading."""
    _against_reference(GearParams(**dict(dict(omega_h=1.0), **READINGS[name])), 10, 1e-11)


@pytest.mark.parametrize('name', sorted(SENSITIVE))
def test_gated_damping_agrees_where_the_motion_is_sensitive(name):
    """Long flights apart (light load), back-side impacts (small backlash)."""
    _against_reference(GearParams(steps_per_period=1024, **SENSITIVE[name]), 4, 1e-12)


def test_gated_damping_keeps_fourth_order_across_its_jumps():
    """The gated force jumps by c_m delta' where the teeth meet or part; the split sub-steps
    each integrate one region's law, so RK4 keeps its order (ratio 12-20 per halving, as at
    the kinks of test_order_across_clearance_kinks: measured 17.5, 15.9); plain RK4 steps
    with stages across the jumps fall to first order (measured 1.2-1.8)."""
    p = GearParams(omega_h=1.0, mesh_damping='in_contact')

    def end(steps, split=True):
        sim = Simulator(p.with_changes(steps_per_period=steps, split_at_clearances=split),
                        sample_rate=0.0, events=False)
        sim.advance_periods(20)
        return sim.state[:14]

    ref = end(8192)
    errors = [np.max(np.abs(end(n) - ref)) for n in (256, 512, 1024)]
    assert all(12.0 < errors[k] / errors[k + 1] < 20.0 for k in range(2)), errors
    plain = [np.max(np.abs(end(n, split=False) - ref)) for n in (256, 512)]
    assert plain[0] / plain[1] < 3.0 and plain[1] > 1e3 * errors[1], plain


def _rhs(p: GearParams, y: np.ndarray) -> np.ndarray:
    dy = np.empty(N_STATE)
    kernel.rhs(y, pack(p), dy)
    return dy


def _states(rng, n=20):
    return [np.concatenate([rng.normal(0, 3, 14), [rng.uniform(0, 2 * math.pi), 0.0]])
            for _ in range(n)]


def test_damping_factor_and_load_term_change_only_the_mesh_row():
    """4 zeta_m a6 adds -2 zeta_m a6 D' to D''; a6_f_m adds (a6 - 1) f_m; nothing else."""
    base = GearParams()
    d = derive(base)
    a6 = d.a[5]
    for y in _states(np.random.default_rng(5)):
        f0 = _rhs(base, y)
        f4 = _rhs(base.with_changes(mesh_damping_factor=4), y)
        fa = _rhs(base.with_changes(load_term='a6_f_m'), y)
        want = np.zeros(N_STATE)
        want[13] = -2.0 * d.zeta_m * a6 * y[13]
        np.testing.assert_allclose(f4 - f0, want, rtol=1e-12, atol=1e-13)
        want[13] = (a6 - 1.0) * base.f_m
        np.testing.assert_allclose(fa - f0, want, rtol=1e-12, atol=1e-13)


def test_in_contact_drops_the_mesh_damping_inside_the_backlash_only():
    base = GearParams()
    gated = base.with_changes(mesh_damping='in_contact')
    d = derive(base)
    b = d.backlash_bar
    seen = set()
    for y in _states(np.random.default_rng(9), 60):
        f0, fg = _rhs(base, y), _rhs(gated, y)
        inside = abs(y[6]) <= b
        seen.add(inside)
        if not inside:
            assert np.array_equal(f0, fg)           # in contact: the same bits
            continue
        # apart: the mesh force on every body is only the damping, and it is gone
        n1, n2 = 2 * d.zeta_mj[0] * y[13], 2 * d.zeta_mj[1] * y[13]
        want = np.zeros(N_STATE)
        coef = (-d.a[0], -d.a[1], d.a[2], d.a[0], d.a[1], -d.a[2])
        for i in range(6):
            want[7 + i] = -coef[i] * (n1 if i < 3 else n2)
        want[13] = (d.a[3] * (want[7] - want[10]) - d.a[4] * (want[8] - want[11])
                    - d.a[5] * (want[9] - want[12]) + 2 * d.zeta_m * d.a[5] * y[13])
        np.testing.assert_allclose(fg - f0, want, rtol=1e-12, atol=1e-12)
    assert seen == {True, False}


def test_a6_f_m_settles_where_the_mean_mesh_force_is_f_m():
    """load_term a6_f_m: the rest state has f(D) = f_m (F_n = F_m), and the kernel settles
    there from rest at 0 (lambda = eps = 0)."""
    p = GearParams(lambda_e=0.0, epsilon=0.0, load_term='a6_f_m')
    eq = static_equilibrium(p)
    assert eq[6] - derive(p).backlash_bar == pytest.approx(p.f_m, rel=1e-15)
    sim = Simulator(p, sample_rate=0.0, state=np.zeros(15), events=False)
    sim.advance(0.05)
    np.testing.assert_allclose(sim.state[:7], eq[:7], rtol=0, atol=1e-9)
    sim.set_sample_rate(1e5)
    f_n = sim.advance(0.001).samples.mesh_force
    d = derive(p)
    np.testing.assert_allclose(f_n, p.f_m * d.force_unit_mesh, rtol=1e-8)


def _light_run(kw, periods=12, per_period=1024):
    p = GearParams(**dict(LIGHT, **kw))
    sim = Simulator(p, sample_rate=per_period / Simulator(p).derived.mesh_period)
    return p, sim, sim.advance_periods(periods)


def test_in_contact_mesh_force_is_exactly_zero_inside_the_backlash():
    p, sim, chunk = _light_run(dict(mesh_damping='in_contact'))
    s = chunk.samples
    d = sim.derived
    D = s.coords[:, 6]
    apart = np.abs(D) <= d.backlash_bar
    assert 0.1 < np.mean(apart) < 0.9                   # both kinds of samples, plenty
    assert np.all(s.mesh_force[apart] == 0.0)
    assert np.all(s.gear_force[apart] == 0.0)
    # in SI terms: wherever delta lies inside the backlash
    assert np.all(s.mesh_force[np.abs(s.delta) < p.half_backlash * (1 - 1e-12)] == 0.0)
    # in contact it is eq. (5) in full
    k_t = d.k_m * (1.0 - p.epsilon * np.cos(s.phi))
    f_n = k_t * (s.delta - np.sign(s.delta) * p.half_backlash) + d.c_m * s.delta_dot
    np.testing.assert_allclose(s.mesh_force[~apart], f_n[~apart], rtol=0,
                               atol=1e-9 * np.abs(f_n).max())
    # the ungated reading publishes c_m delta' there (what the gate removes)
    _, _, always = _light_run({})
    a = always.samples
    inside = np.abs(a.coords[:, 6]) <= d.backlash_bar
    assert inside.any() and np.all(a.mesh_force[inside] != 0.0)


def _work_balance(p: GearParams, d, s, mesh_force: np.ndarray) -> np.ndarray:
    """Residuals (7) of the work balance of each bearing coordinate and of the torsion over
    the samples, each relative to the work terms' size.

    Bearing i: 1/2 m v^2 + 1/2 k f(x)^2 changes by the work of the bearing damping and of the
    mesh force component on it, (+a1, +s a2, -a3) F_n on the gear, the opposite on the pinion.
    Torsion u' = delta' - a4 (x1' - x2') + a5 (y1' - y2') + a6 (z1' - z2'): 1/2 m_e u'^2
    changes by the work of -a6 F_t + g F_m + m_e e'' (F_t = F_n with the mesh row's damping
    factor, g = 1 or a6, e'' the static transmission error's)."""
    t, v, x = s.t, s.vel, s.disp
    a = d.a
    sign = 1.0 if p.force_sign == 'consistent' else -1.0
    on_gear = mesh_force[:, None] * np.array([a[0], sign * a[1], -a[2]])[None, :]
    force = np.column_stack((-on_gear, on_gear))
    zetas = p.bearing_damping_ratios or [p.bearing_damping_ratio] * 6
    res = []

    def integral(g):
        return float(np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(t)))

    for i in range(6):
        m = p.pinion_mass if i < 3 else p.gear_mass
        k, b = p.bearing_stiffness[i], p.bearing_half_clearance[i]
        f = x[:, i] - np.clip(x[:, i], -b, b)
        energy = 0.5 * m * v[:, i] ** 2 + 0.5 * k * f ** 2
        c = 2 * zetas[i] * m * d.omega_n
        damping, mesh = integral(-c * v[:, i] ** 2), integral(force[:, i] * v[:, i])
        scale = abs(damping) + abs(mesh) + np.ptp(energy)
        res.append((energy[-1] - energy[0] - damping - mesh) / scale)
    u = (s.delta_dot - a[3] * (v[:, 0] - v[:, 3]) + a[4] * (v[:, 1] - v[:, 4])
         + a[5] * (v[:, 2] - v[:, 5]))
    contact = np.abs(s.coords[:, 6]) > d.backlash_bar
    damping = d.c_m * s.delta_dot * (contact if p.mesh_damping == 'in_contact' else 1.0)
    f_t = mesh_force + (p.mesh_damping_factor / 2.0 - 1.0) * damping
    load = (a[5] if p.load_term == 'a6_f_m' else 1.0) * p.f_m * d.force_unit_mesh
    e_dd = p.lambda_e * p.omega_h ** 2 * np.sin(s.phi) * d.b_c * d.omega_n ** 2
    terms = [integral(-a[5] * f_t * u), integral(load * u), integral(d.m_e * e_dd * u)]
    energy = 0.5 * d.m_e * u ** 2
    res.append((energy[-1] - energy[0] - sum(terms))
               / (sum(abs(w) for w in terms) + np.ptp(energy)))
    return np.array(res)


BALANCE = {'default': {}, 'in_contact': dict(mesh_damping='in_contact'),
           'every_reading': dict(mesh_damping='in_contact', mesh_damping_factor=4,
                                 load_term='a6_f_m', force_sign='printed')}


@pytest.mark.parametrize('name', sorted(BALANCE))
def test_published_mesh_force_does_the_work_the_motion_shows(name):
    """Energy balance of every coordinate with the published F_n, at the light-load point
    (long flights apart, a drive impact per period): each residual below 2e-3 of its terms,
    the trapezoid rule's error at 1024 samples per period across the force's jumps."""
    p, sim, chunk = _light_run(BALANCE[name])
    s = chunk.samples
    res = _work_balance(p, sim.derived, s, s.mesh_force)
    assert np.all(np.abs(res) < 2e-3), res
    if p.mesh_damping == 'in_contact':
        # the ungated force (c_m delta' while apart too) does not balance this motion
        d = sim.derived
        ungated = s.mesh_force + np.where(np.abs(s.coords[:, 6]) <= d.backlash_bar,
                                          d.c_m * s.delta_dot, 0.0)
        assert np.max(np.abs(_work_balance(p, d, s, ungated))) > 2e-2


@pytest.mark.parametrize('change, word', [
    (dict(mesh_damping_factor=3), 'not one of'),
    (dict(mesh_damping_factor=2.0), 'integer'),
    (dict(load_term='f_v'), 'load_term'),
    (dict(mesh_damping='sometimes'), 'mesh_damping'),
])
def test_bad_readings_are_refused(change, word):
    with pytest.raises(ValueError, match=word):
        GearParams().with_changes(**change)


def test_readings_are_read_only_and_described():
    sim = Simulator(GearParams(), sample_rate=0.0)
    for change in (dict(mesh_damping_factor=4), dict(load_term='a6_f_m'),
                   dict(mesh_damping='in_contact')):
        with pytest.raises(ValueError, match='structural'):
            sim.set_params(**change)
    text = describe(GearParams(mesh_damping_factor=4, load_term='a6_f_m',
                               mesh_damping='in_contact'))
    d = derive(GearParams())
    assert f'4 zeta_m a6 = {4 * d.zeta_m * d.a[5]:.6g}' in text
    assert f'a6 f_m = {d.a[5] * 0.1:.6g}' in text
    assert 'in_contact' in text
    default = describe(GearParams())
    assert f'2 zeta_m a6 = {2 * d.zeta_m * d.a[5]:.6g}' in default and 'always' in default
