"""The ~/spectrum estimator against scipy.signal.welch, and its message layout.

The estimator must read a bin-centred tone of amplitude A as A, agree with scipy's Welch
power spectrum (periodic Hann, 50 % overlap) converted to amplitude, and the message must be the
documented 7 x 2049 row-major array whose rows a Foxglove Plot slices with constant indices.
"""

from gear_dyn_ros.sensors.live_spectrum import LiveSpectrum
from gear_dyn_ros.ros.foxglove.spectrum import N_FFT, ROWS, row_slice, SpectrumStream
import numpy as np
import pytest
import rclpy
from rclpy.serialization import deserialize_message
from scipy.signal import welch
from std_msgs.msg import Float64MultiArray

FS = 51200.0


def _signals(n: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    k = 120                                     # a bin-centred tone of amplitude 2.5
    tone = 2.5 * np.sin(2 * np.pi * k * FS / 1024 * t)
    return np.column_stack([tone + 0.1 * rng.standard_normal(n),
                            rng.standard_normal(n), 0.3 * np.cos(2 * np.pi * 1234.5 * t)])


def test_matches_scipy_welch_in_chunks_of_any_size():
    x = _signals(1024 * 20)
    est = LiveSpectrum(1024, channels=3)
    est.reset(FS)
    for chunk in np.array_split(x, 37):          # chunk boundaries must not matter
        est.add(chunk)
    freqs, amp, blocks = est.take()
    f, p = welch(x, FS, window='hann', nperseg=1024, noverlap=512, scaling='spectrum',
                 detrend=False, axis=0)
    ref = np.sqrt(p)
    ref[1:-1] *= np.sqrt(2.0)                   # one-sided power -> sinusoid amplitude
    assert blocks == 39
    np.testing.assert_allclose(freqs, f)
    np.testing.assert_allclose(amp, ref, rtol=1e-10, atol=1e-14)
    assert amp[120, 0] == pytest.approx(2.5, rel=0.02)
    assert est.take() is None                   # the average restarts


def test_rejects_bad_shapes_and_sizes():
    with pytest.raises(ValueError):
        LiveSpectrum(1023)
    est = LiveSpectrum(64, channels=6)
    with pytest.raises(ValueError):
        est.add(np.zeros((10, 5)))


@pytest.fixture
def node():
    rclpy.init()
    n = rclpy.create_node('gear_dyn_spectrum_test')
    yield n
    n.destroy_node()
    rclpy.shutdown()


def test_message_layout_and_rate(node):
    stream = SpectrumStream(node, rate_hz=4.0)
    assert stream.meta[0].endswith('/spectrum')
    rng = np.random.default_rng(1)
    out = []
    t = 0.0
    for _ in range(100):                        # 1 s of 10 ms chunks
        acc = rng.standard_normal((512, 6))
        acc[:, 2] += 7.0 * np.sin(2 * np.pi * 625.0 * (t + np.arange(512) / FS))
        t += 0.01
        got = stream.feed(t, acc, FS)
        if got is not None:
            out.append(got)
    assert [s for s, _ in out] == [250_000_000, 500_000_000, 750_000_000, 1_000_000_000]
    msg = deserialize_message(out[-1][1], Float64MultiArray)
    n = N_FFT // 2 + 1
    assert [d.size for d in msg.layout.dim] == [len(ROWS), n]
    assert [d.stride for d in msg.layout.dim] == [len(ROWS) * n, n]
    assert 'frequency' in msg.layout.dim[0].label and 'gear_z' in msg.layout.dim[0].label
    data = np.asarray(msg.data).reshape(len(ROWS), n)
    np.testing.assert_allclose(data[0], np.arange(n) * FS / N_FFT)
    assert int(np.argmax(data[3])) == 50 and data[3, 50] == pytest.approx(7.0, rel=0.02)
    assert row_slice(3) == f'[{3 * n}:{4 * n - 1}]'


def test_sample_rate_change_restarts_the_axis(node):
    stream = SpectrumStream(node, rate_hz=4.0)
    acc = np.ones((8192, 6))
    assert stream.feed(0.3, acc, FS) is None                  # first due at 0.5 s
    assert stream.feed(0.5, acc, FS) is not None
    assert stream.feed(0.75, acc[:100], 8192.0) is None       # reset: no block yet
    stamp, data = stream.feed(1.0, acc, 8192.0)
    freqs = np.asarray(deserialize_message(data, Float64MultiArray).data[:N_FFT // 2 + 1])
    assert stamp == 1_000_000_000 and freqs[1] == pytest.approx(2.0)
