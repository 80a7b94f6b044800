"""The DAQ chain (fir.py, daq.py) against scipy.signal as the independent reference.

Tones are put through the real chain (sensor response, sensitivity, decimation); the gain of
each is measured by a least-squares fit in the steady part of the output.
"""

import math

from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.sensors import fir
from gear_dyn_ros.sensors.daq import (channel_inputs, ChannelSpec, Daq, DaqConfig,
                                      default_channels, second_order_lowpass)
import numpy as np
import pytest
import scipy.signal as ss

RATE = 25600.0
M = 8


def _config(**kw) -> DaqConfig:
    return DaqConfig(rate=RATE, oversampling=M, **kw)


def _tone(cfg: DaqConfig, f: float, t: np.ndarray, phase: float) -> np.ndarray:
    """Unit tone sin(2 pi f t + phase) for every channel: its integral for the
    ``integrated_input`` ones (the accelerometers are fed with velocities)."""
    w = 2 * np.pi * f
    cols = []
    for c in cfg.channels:
        if c.integrated_input:
            cols.append(-np.cos(w * t + phase) / w if f > 0 else np.sin(phase) * t)
        else:
            cols.append(np.sin(w * t + phase) if f > 0 else np.full_like(t, np.sin(phase)))
    return np.column_stack(cols)


def _tone_gain(cfg: DaqConfig, f: float, seconds: float = 0.25, phase: float = 0.3):
    """|output| / |input| of a unit tone at f [Hz], per channel."""
    daq = Daq(cfg)
    fs = cfg.fine_rate
    t = np.arange(int(seconds * fs)) / fs
    block = daq.push(0.0, _tone(cfg, f, t, phase))
    keep = block.t > 0.05                       # past the start of the filter
    tt = block.t[keep]
    # an aliased tone lands at |f - k rate|: fit both the input frequency and its alias
    alias = abs(f - RATE * round(f / RATE))
    basis = [np.ones_like(tt)]
    for g in {f, alias}:
        if 0 < g < RATE / 2:
            basis += [np.sin(2 * np.pi * g * tt), np.cos(2 * np.pi * g * tt)]
    gains = []
    for j in range(daq.n_channels):
        y = block.values[keep, j]
        coef, *_ = np.linalg.lstsq(np.column_stack(basis), y, rcond=None)
        fit_amp = math.sqrt(float(np.sum(coef[1:] ** 2))) if len(coef) > 1 else 0.0
        gains.append(max(fit_amp, math.sqrt(2.0) * float(np.std(y))))
    return np.array(gains)


@pytest.mark.parametrize('f_over_rate', [0.5001, 0.52, 0.6, 0.77, 1.0, 1.31, 2.5, 3.97])
def test_tone_above_output_nyquist_attenuated_60db(f_over_rate):
    gain = _tone_gain(_config(), f_over_rate * RATE)
    assert np.all(20 * np.log10(gain + 1e-300) <= -60.0)


@pytest.mark.parametrize('f_over_rate', [0.0, 0.01, 0.1, 0.2, 0.288, 0.35, 0.41, 0.449])
def test_passband_flat_within_0p1_db(f_over_rate):
    f = f_over_rate * RATE
    if f == 0.0:
        cfg = _config()
        t = np.arange(8000) / cfg.fine_rate
        y = Daq(cfg).push(0.0, _tone(cfg, 0.0, t, math.asin(0.325))).values
        gain = y[-1] / 0.325
    else:
        gain = _tone_gain(_config(), f)
    assert np.all(np.abs(20 * np.log10(gain)) <= 0.05)     # +-0.05 dB: flat within 0.1 dB


def test_cascade_response_matches_scipy_freqz():
    dec = fir.Decimator(RATE * M, RATE, 1)
    f = np.linspace(0.0, 0.45 * RATE, 200)
    total = np.ones_like(f)
    for s in dec.stages:
        _, h = ss.freqz(s.taps, worN=f, fs=s.rate_in)
        total = total * np.abs(h)
    np.testing.assert_allclose(dec.response_db(f), 20 * np.log10(total), atol=1e-9)
    assert np.max(np.abs(20 * np.log10(total))) < 0.01
    stop = np.linspace(0.5 * RATE, 0.5 * RATE * M, 4000)
    assert dec.response_db(stop).max() < -fir.DEFAULT_ATTENUATION_DB + 1.0


def test_taps_are_scipy_kaiser_designs():
    for s in fir.design_cascade(RATE * M, RATE):
        n = len(s.taps)
        beta = fir.kaiser_beta(fir.DEFAULT_ATTENUATION_DB)
        _, ref_beta = ss.kaiserord(fir.DEFAULT_ATTENUATION_DB, 0.1)
        assert beta == pytest.approx(ref_beta, rel=1e-12)
        m = np.arange(n) - (n - 1) / 2
        assert np.allclose(s.taps, s.taps[::-1], rtol=0, atol=0)
        assert s.taps.sum() == pytest.approx(1.0, abs=1e-14)
        assert np.argmax(s.taps) == (n - 1) // 2 and m[np.argmax(s.taps)] == 0


def test_lowpass_equals_scipy_firwin():
    n, cutoff, att = 259, 0.2375, 100.0
    ours = fir.lowpass(n, cutoff, att)
    ref = ss.firwin(n, 2 * cutoff, window=('kaiser', fir.kaiser_beta(att)))
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-15)
    numtaps, _ = ss.kaiserord(att, 2 * 0.025)
    assert fir.kaiser_taps(att, 0.025) in (numtaps, numtaps + 1)


def test_decimator_equals_scipy_upfirdn_stage_by_stage():
    rng = np.random.default_rng(7)
    x = rng.normal(size=(20000, 3))
    dec = fir.Decimator(RATE * M, RATE, 3)
    ours, k0 = dec.push(x)
    assert k0 == 0
    ref = x
    for s in dec.stages:
        d = s.delay
        padded = np.concatenate((np.repeat(ref[:1], d, axis=0), ref))
        # scipy output j = sum_i h[i] padded[j m - i]; ours k = sum h[j] x[k m + d - j]
        full = ss.upfirdn(s.taps, padded, up=1, down=1, axis=0)
        ref = full[2 * d::s.factor][:(len(ref) - 1 - d) // s.factor + 1]
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)


def test_chunking_is_bit_identical_with_noise_and_sensor_response():
    channels = tuple(ChannelSpec(c.name, c.unit, c.sensitivity, noise_density=1e-3,
                                 bandwidth_hz=9000.0, damping=0.05, full_scale_v=2.0)
                     for c in default_channels())
    cfg = _config(channels=channels, noise_seed=42)
    rng = np.random.default_rng(3)
    x = rng.normal(size=(60000, 7)) * 50.0
    fs = cfg.fine_rate
    one = Daq(cfg).push(0.125, x)
    daq = Daq(cfg)
    parts, i = [], 0
    while i < len(x):
        n = int(rng.choice([0, 1, 2, 7, 333, 4096]))
        parts.append(daq.push(0.125 + i / fs, x[i:i + n]))
        i += n
    values = np.concatenate([p.values for p in parts])
    t = np.concatenate([p.t for p in parts])
    assert np.array_equal(values, one.values)
    assert np.array_equal(t, one.t)
    assert [p.index0 for p in parts if len(p)] == list(np.cumsum(
        [0] + [len(p) for p in parts if len(p)])[:-1])


def test_runs_differing_in_noise_seed_share_the_filtering():
    """push_clean once, with_noise per seed: each run's blocks are its own Daq's, bit for bit
    (what a corpus's replicates rely on), over uneven chunks."""
    channels = tuple(ChannelSpec(c.name, c.unit, c.sensitivity, noise_density=1e-3,
                                 bandwidth_hz=9000.0, damping=0.05)
                     for c in default_channels())
    seeds = (5, 6, 7)
    own = [Daq(_config(channels=channels, noise_seed=k)) for k in seeds]
    shared = Daq(_config(channels=channels, noise_seed=0))
    noise = [Daq.new_noise(k) for k in seeds]
    rng = np.random.default_rng(4)
    x = rng.normal(size=(20000, 7)) * 50.0
    fs = shared.config.fine_rate
    i = 0
    while i < len(x):
        n = int(rng.choice([1, 3, 500, 2048]))
        k0, volts = shared.push_clean(0.5 + i / fs, x[i:i + n])
        for daq, gen in zip(own, noise):
            ref = daq.push(0.5 + i / fs, x[i:i + n])
            got = shared.with_noise(k0, volts, gen)
            assert got.index0 == ref.index0
            assert np.array_equal(got.values, ref.values) and np.array_equal(got.t, ref.t)
            assert np.array_equal(got.volts, ref.volts)
        i += n
    a, b = (shared.with_noise(0, np.zeros((8, 7)), Daq.new_noise(k)).values for k in (5, 6))
    assert not np.array_equal(a, b)                 # and the seeds do differ


def test_stamps_are_t0_plus_k_over_rate_and_the_delay_is_compensated():
    cfg = _config()
    f = 5000.0
    t0 = 1.7
    fs = cfg.fine_rate
    daq = Daq(cfg)
    n = int(0.2 * fs)
    block = daq.push(t0, _tone(cfg, f, np.arange(n) / fs, 0.0))
    k = np.arange(len(block))
    assert np.array_equal(block.t, t0 + k / RATE)
    steady = block.t > t0 + 0.02
    expected = np.sin(2 * np.pi * f * (block.t[steady] - t0))
    # passband ripple ~1e-5: a residual delay of even 1 ns would show as 3e-5; both the
    # accelerometers (box-car of velocities, equalised) and the force channel (point values)
    for j in range(7):
        assert np.max(np.abs(block.values[steady, j] - expected)) < 2e-5
    eq = daq.equalizer.stage.delay
    assert daq.latency_s == pytest.approx((daq.decimator.latency_inputs + 1) / fs + eq / RATE)
    # the last output is the last instant the filter chain has fully seen
    assert ((len(block) - 1 + eq) * M + daq.decimator.latency_inputs + 1) <= n - 1


def test_sensor_response_is_scipy_butterworth_and_minus_3db_at_bandwidth():
    fs = RATE * M
    b, a = second_order_lowpass(5000.0, 1 / math.sqrt(2), fs)
    rb, ra = ss.butter(2, 5000.0, fs=fs)
    np.testing.assert_allclose(b, rb, rtol=1e-12)
    np.testing.assert_allclose(a, ra, rtol=1e-12, atol=1e-15)
    channels = tuple(ChannelSpec(c.name, c.unit, c.sensitivity, bandwidth_hz=5000.0)
                     for c in default_channels())
    gain = _tone_gain(_config(channels=channels), 5000.0)
    np.testing.assert_allclose(20 * np.log10(gain), -3.0103, atol=0.01)


def test_resonance_peak_of_a_lightly_damped_sensor():
    channels = tuple(ChannelSpec(c.name, c.unit, c.sensitivity, bandwidth_hz=8000.0,
                                 damping=0.05) for c in default_channels())
    gain = _tone_gain(_config(channels=channels), 8000.0, seconds=0.3)[-1]
    w0 = 2 * np.pi * 8000
    _, h = ss.freqs([w0 ** 2], [1, 2 * 0.05 * w0, w0 ** 2], worN=[w0])
    assert gain == pytest.approx(abs(h[0]), rel=2e-3)       # 1 / (2 zeta) = 10


def test_noise_floor_seeded_density_and_off_by_default():
    quiet = Daq(_config()).push(0.0, np.zeros((40000, 7)))
    assert not quiet.values.any()
    density = 2e-3
    channels = tuple(ChannelSpec(c.name, c.unit, c.sensitivity, noise_density=density)
                     for c in default_channels())
    a = Daq(_config(channels=channels, noise_seed=1)).push(0.0, np.zeros((400000, 7)))
    b = Daq(_config(channels=channels, noise_seed=1)).push(0.0, np.zeros((400000, 7)))
    c = Daq(_config(channels=channels, noise_seed=2)).push(0.0, np.zeros((400000, 7)))
    assert np.array_equal(a.values, b.values) and not np.array_equal(a.values, c.values)
    f, psd = ss.welch(a.values[:, 0], fs=RATE, nperseg=1024)   # one-sided [unit^2/Hz]
    assert math.sqrt(np.mean(psd[5:-5])) == pytest.approx(density, rel=0.05)


def test_sensitivity_scales_volts_not_engineering_units():
    lo = ChannelSpec('mesh_force', 'N', 1e-3)
    hi = ChannelSpec('mesh_force', 'N', 5e-3)
    x = np.linspace(0, 1, 9000)[:, None] * 400.0
    a = Daq(_config(channels=(lo,))).push(0.0, x)
    b = Daq(_config(channels=(hi,))).push(0.0, x)
    np.testing.assert_allclose(a.values, b.values, rtol=1e-12)
    np.testing.assert_allclose(b.volts, 5 * a.volts, rtol=1e-12)
    clipped = Daq(_config(channels=(ChannelSpec('f', 'N', 1e-2, full_scale_v=1.0),))).push(
        0.0, x)
    # clipped before the anti-alias filter (a saturated amplifier): the filter may ring a
    # little above full scale at the corner, then the output sits at full scale
    assert clipped.volts.max() <= 1.0 + 1e-3
    assert clipped.volts[-100:, 0] == pytest.approx(1.0, abs=1e-12)
    assert clipped.values[-1, 0] == pytest.approx(100.0, abs=1e-9)


def test_bad_input_is_a_clear_error():
    daq = Daq(_config())
    with pytest.raises(ValueError, match='array'):
        daq.push(0.0, np.zeros((10, 3)))
    daq.push(0.0, np.zeros((10, 7)))
    with pytest.raises(ValueError, match='contiguous'):
        daq.push(1.0, np.zeros((10, 7)))
    with pytest.raises(ValueError, match='non-finite'):
        daq.push(10 / (RATE * M), np.full((10, 7), np.nan))
    with pytest.raises(ValueError, match='oversampling'):
        Daq(DaqConfig(oversampling=1))
    with pytest.raises(ValueError, match='integer'):
        fir.Decimator(51200.0, 300.0, 1)
    with pytest.raises(ValueError, match='integer >= 2'):
        fir.Decimator(51200.0, 51200.0, 1)
    with pytest.raises(ValueError, match='sensitivity'):
        Daq(_config(channels=(ChannelSpec('a', 'm/s^2', 0.0),)))


def test_simulator_dense_output_through_the_daq_in_chunks():
    """The node's path: Simulator(sample_rate=M rate) chunks -> channel_inputs -> Daq."""
    cfg = _config()
    whole = Simulator(GearParams(), sample_rate=cfg.fine_rate)
    ref = whole.advance(0.02).samples
    sim = Simulator(GearParams(), sample_rate=cfg.fine_rate)
    daq = Daq(cfg)
    blocks = []
    for _ in range(8):
        s = sim.advance(0.0025).samples
        blocks.append(daq.push(float(s.t[0]), channel_inputs(s, cfg.channels)))
    one = Daq(cfg).push(float(ref.t[0]), channel_inputs(ref, cfg.channels))
    got = np.concatenate([b.values for b in blocks])
    assert np.array_equal(got, one.values)
    # time of output k is the fine sample k M of the simulator's own grid
    t_out = np.concatenate([b.t for b in blocks])
    np.testing.assert_allclose(t_out, ref.t[::M][:len(t_out)], rtol=0, atol=1e-12)


def test_a_rejected_chunk_changes_nothing():
    channels = tuple(ChannelSpec(c.name, c.unit, c.sensitivity, bandwidth_hz=7000.0,
                                 noise_density=1e-3) for c in default_channels())
    cfg = _config(channels=channels, noise_seed=5)
    x = np.random.default_rng(9).normal(size=(30000, 7))
    fs = cfg.fine_rate
    ref = Daq(cfg)
    want = [ref.push(0.0, x[:10000]).values, ref.push(10000 / fs, x[10000:]).values]
    daq = Daq(cfg)
    bad = x[:10].copy()
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match='non-finite'):
        daq.push(0.0, bad)                          # before the first good chunk
    got = [daq.push(0.0, x[:10000]).values]
    with pytest.raises(ValueError, match='non-finite'):
        daq.push(10000 / fs, bad)
    with pytest.raises(ValueError, match='contiguous'):
        daq.push(0.5, x[10000:])
    got.append(daq.push(10000 / fs, x[10000:]).values)
    for a, b in zip(got, want):
        assert np.array_equal(a, b)


@pytest.mark.parametrize('m', [4, 8])
def test_every_mth_fine_sample_is_the_full_rate_sample_bit_for_bit(m):
    """The wiring the node can use: one Simulator at M x 51.2 kHz feeds the DAQ, and every
    M-th sample is the lossless full-rate block, identical to a direct 51.2 kHz run (M a power
    of two: the grid step divides exactly)."""
    fine = Simulator(GearParams(), sample_rate=51200.0 * m)
    coarse = Simulator(GearParams(), sample_rate=51200.0)
    index = 0                   # absolute fine-sample index of the chunk's first sample
    for _ in range(5):
        a = fine.advance(0.0041).samples
        b = coarse.advance(0.0041).samples
        sel = slice((-index) % m, None, m)
        index += len(a)
        assert len(a.raw[sel]) == len(b.raw)
        assert np.array_equal(a.raw[sel], b.raw)
        assert np.array_equal(a.t[sel], b.t) and np.array_equal(a.acc[sel], b.acc)
