"""Order tracking against signals whose angle-domain content is known exactly."""

import math

import numpy as np
import pytest

from gear_dyn_ros.analysis.nvh import orders as od

Z1, Z2 = 8, 41                  # Table 1 of the paper
FS = 51200.0                    # accelerometer rate [Hz]


def _ramp(duration=2.0, f0=50.0, f1=150.0):
    """Pinion angle of a linear speed ramp f0 -> f1 [rev/s]: theta = 2 pi (f0 t + a t^2 / 2)."""
    t = np.arange(int(duration * FS)) / FS
    a = (f1 - f0) / duration
    theta = 2 * math.pi * (f0 * t + 0.5 * a * t * t)
    return t, theta, f0, a


def _content(theta):
    return (1.0 * np.cos(Z1 * theta) + 0.5 * np.cos(2 * Z1 * theta + 0.3)
            + 0.1 * np.cos(theta + 1.0))


def test_an_order_stays_one_line_while_the_frequency_sweeps():
    t, theta, _, _ = _ramp()
    x = _content(theta)
    sig = od.resample_to_angle(x, theta, 256)
    spec = od.order_spectrum(sig, window='rect')
    assert spec.revolutions == int(theta[-1] / (2 * math.pi))
    assert spec.at(Z1) == pytest.approx(1.0, abs=2e-3)
    assert spec.at(2 * Z1) == pytest.approx(0.5, abs=2e-3)
    assert spec.at(1) == pytest.approx(0.1, abs=1e-3)
    others = np.ones(spec.order.size, bool)
    for k in (1, Z1, 2 * Z1):
        others[k * spec.revolutions] = False
    assert spec.amplitude[others].max() < 2e-3
    # The same signal's frequency spectrum smears order 8 over 400..1200 Hz: no line near 1.
    amp_f = 2 * np.abs(np.fft.rfft(x)) / x.size
    assert amp_f.max() < 0.2


def test_resampled_values_equal_the_signal_at_the_grid_angles():
    t, theta, f0, a = _ramp()
    sig = od.resample_to_angle(_content(theta), theta, 256)
    assert np.max(np.abs(sig.values - _content(sig.angle))) < 3e-3
    assert sig.angle[0] == pytest.approx(2 * math.pi * sig.first_revolution)
    # Grid times invert theta(t) = 2 pi (f0 t + a t^2 / 2).
    tg = sig.times(0.0, FS)
    exact = (-f0 + np.sqrt(f0 * f0 + 2 * a * sig.angle / (2 * math.pi))) / a
    assert np.max(np.abs(tg - exact)) < 1e-8


def test_resampling_agrees_with_scipy_cubic_spline():
    interpolate = pytest.importorskip('scipy.interpolate')
    t, theta, _, _ = _ramp(0.5)
    x = _content(theta) + 0.01 * np.random.default_rng(3).standard_normal(t.size)
    sig = od.resample_to_angle(x, theta, 128)
    ref = interpolate.CubicSpline(t, x)(sig.times(0.0, FS))
    assert np.max(np.abs(sig.values - ref)) < 2e-2
    assert np.sqrt(np.mean((sig.values - ref) ** 2)) < 5e-3


def test_angle_from_joint_state_samples():
    t, theta, f0, a = _ramp(1.0)
    tj = np.arange(0.0, 1.0 + 1e-12, 1e-3)              # JointState at 1 kHz
    pos = 2 * math.pi * (f0 * tj + 0.5 * a * tj * tj)
    vel = 2 * math.pi * (f0 + a * tj)
    sel = t <= tj[-1]
    hermite = od.angle_at(t[sel], tj, pos, vel)
    linear = od.angle_at(t[sel], tj, pos)
    assert np.max(np.abs(hermite - theta[sel])) < 1e-9
    assert np.max(np.abs(linear - theta[sel])) > 1e-5        # linear is only second order
    with pytest.raises(ValueError, match='outside'):
        od.angle_at(np.array([2.0]), tj, pos)


def test_tsa_removes_the_other_shaft_and_averages_noise_down():
    revs, spr = 4 * Z2, 256
    theta = np.linspace(0.0, 2 * math.pi * revs, revs * 400, endpoint=False) + 1e-9
    gear = theta * Z1 / Z2                                   # gear turns Z1/Z2 as fast
    healthy = np.cos(Z1 * theta)
    other = 0.7 * np.cos(gear) + 0.3 * np.cos(3 * gear + 0.5)
    avg = od.tsa(healthy + other, theta, spr)
    ref = od.tsa(healthy, theta, spr)
    assert avg.revolutions == revs - 2           # the grid starts and ends on whole turns
    # Revolutions not a multiple of 41: the gear's content leaves a small residue only.
    assert np.max(np.abs(avg.values - ref.values)) < 0.02
    sig = od.resample_to_angle(healthy + other, theta, spr)
    exact = od.synchronous_average(sig, revolutions=3 * Z2)   # whole gear periods: exact
    clean = od.synchronous_average(od.resample_to_angle(healthy, theta, spr), 3 * Z2)
    assert np.max(np.abs(exact.values - clean.values)) < 1e-6
    assert np.max(np.abs(exact.values - np.cos(Z1 * exact.angle))) < 1e-3
    noise = np.random.default_rng(1).standard_normal(theta.size)
    n_avg = od.tsa(noise, theta, spr)
    # Band-limited interpolation keeps the std of white noise; averaging divides it by sqrt(R).
    assert np.std(n_avg.values) * math.sqrt(n_avg.revolutions) == pytest.approx(1.0, abs=0.15)
    assert np.std(n_avg.values) < 0.1


def test_shaft_angles_and_tooth_in_mesh_follow_the_mesh_counter():
    m = np.arange(0, 400)                                    # mesh cycles
    phi_total = 2 * math.pi * (m + 0.5)                      # middle of each mesh cycle
    pinion, gear = od.shaft_angles(phi_total)
    assert np.array_equal(od.tooth_in_mesh(pinion, Z1), m % Z1)
    assert np.array_equal(od.tooth_in_mesh(gear, Z2), m % Z2)
    s = od.tooth_sector(5, Z1, 256)
    assert (s.start, s.stop) == (160, 192)
    assert od.tooth_sector(Z2 - 1, Z2, 1024).stop == 1024


def test_hann_order_spectrum_reads_on_bin_amplitudes():
    theta = np.linspace(0.0, 2 * math.pi * 20, 20 * 512, endpoint=False) + 1e-9
    sig = od.resample_to_angle(0.4 * np.sin(Z1 * theta) + 2.0, theta, 128)
    spec = od.order_spectrum(sig)
    assert spec.at(Z1) == pytest.approx(0.4, rel=1e-3)
    assert spec.at(Z1 + 1 / spec.revolutions) == pytest.approx(0.2, rel=1e-2)
    assert spec.at(0) < 1e-9                                 # mean removed


@pytest.mark.parametrize('angle, message', [
    (np.r_[0.0, 1.0, 0.5, 20.0], 'increase strictly'),
    (np.linspace(0.1, 3.0, 4), 'whole revolution'),
])
def test_bad_angles_are_refused(angle, message):
    with pytest.raises(ValueError, match=message):
        od.resample_to_angle(np.zeros(angle.size), angle, 64)


@pytest.mark.parametrize('f_hz', [1000.0, 7384.0, 14768.0, 20000.0])   # up to 0.39 fs
def test_band_limited_interpolation_holds_up_to_near_nyquist(f_hz):
    t = np.arange(int(FS)) / FS
    x = np.cos(2 * math.pi * f_hz * t + 0.2)
    idx = np.linspace(100.0, t.size - 100.0, 5000) + 0.37
    exact = np.cos(2 * math.pi * f_hz * idx / FS + 0.2)
    assert np.max(np.abs(od.sinc_at(x, idx) - exact)) < 2e-4
    cubic = np.max(np.abs(od.cubic_at(x, idx) - exact))
    assert cubic < 1e-4 if f_hz == 1000.0 else cubic > 1e-2      # why sinc is the default


def test_tabulated_sinc_kernel_equals_the_direct_formula():
    rng = np.random.default_rng(4)
    x = rng.standard_normal(400)
    idx = rng.uniform(20.0, 380.0, 300)
    direct = np.zeros(idx.size)
    norm = np.zeros(idx.size)
    i = np.floor(idx).astype(int)
    for k in range(-15, 17):                                   # 32 taps, Kaiser beta = 8
        d = idx - (i + k)
        w = np.sinc(d) * np.i0(8.0 * np.sqrt(np.clip(1 - (d / 16) ** 2, 0, 1))) / np.i0(8.0)
        direct += w * x[i + k]
        norm += w
    assert np.max(np.abs(od.sinc_at(x, idx) - direct / norm)) < 1e-6 * np.max(np.abs(x))
