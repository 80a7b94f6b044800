"""~/vibration_levels from the installed node, recorded to MCAP with the ~/daq channels it was
computed from, read back with the independent mcap-ros2 decoder: the live 10-1000 Hz RMS
velocity equals scipy's periodogram of the recorded DAQ window within 1 %."""

from __future__ import annotations

from gear_dyn_ros.sensors.levels import LEVELS
from gear_dyn_ros.testing import TestDomain
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from scipy import signal

from sim_harness import START_TIMEOUT

STOP = 0.6
WINDOW = 0.25
RATE = 51200.0
SENSORS = [f'{b}_accel_{a}' for b in ('pinion', 'gear') for a in 'xyz']


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    folder = tmp_path_factory.mktemp('levels')
    path = folder / 'run.mcap'
    with TestDomain(folder / 'gear_dyn') as domain:
        proc = domain.sim({'real_time_factor': 0.0, 'status_period': 0.0,
                           'levels_window': WINDOW,
                           'record_topics': 'daq,vibration_levels,clock,tf_static',
                           'record_path': str(path)}, start_timeout=START_TIMEOUT)
        proc.advance_to(STOP)
        assert proc.stop() == 0, proc.log()[-3000:]
    daq, levels = [], []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages():
            if channel.topic == '/gear_dyn/daq':
                daq.append(msg)
            elif channel.topic == '/gear_dyn/vibration_levels':
                levels.append((message.log_time, msg))
    assert daq and levels
    fields = [f.name for f in daq[0].fields]
    dtype = np.dtype({'names': fields, 'formats': ['<f8'] + ['<f4'] * (len(fields) - 1),
                      'offsets': [f.offset for f in daq[0].fields],
                      'itemsize': daq[0].point_step})
    rows = np.concatenate([np.frombuffer(bytes(m.data), dtype=dtype) for m in daq if m.width])
    return rows, levels


def test_levels_message_layout(recording):
    _, levels = recording
    msg = levels[0][1]
    assert list(msg.name) == [f'{s}/{lv}' for s in SENSORS for lv in LEVELS]
    assert len(msg.position) == len(msg.name) and not msg.velocity and not msg.effort
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in levels]
    n = int(WINDOW * RATE)
    np.testing.assert_allclose(stamps, (np.arange(len(levels)) + 1) * n / RATE - 1 / RATE,
                               atol=1e-9)
    assert len(levels) == int(STOP / WINDOW)


def test_live_rms_velocity_equals_the_recorded_daq_channel(recording):
    rows, levels = recording
    n = int(WINDOW * RATE)
    k = np.rint(rows['t'] * RATE).astype(int)
    assert np.array_equal(k, np.arange(k.size))
    for _, msg in levels:
        end = round((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec) * RATE)
        values = dict(zip(msg.name, msg.position))
        for s in SENSORS:
            x = rows[s][end - n + 1:end + 1].astype(float)
            f, psd = signal.periodogram(x, RATE, window='boxcar', detrend='constant')
            band = (f >= 10) & (f <= 1000)
            v = np.sqrt(np.sum(psd[band] / (2 * np.pi * f[band]) ** 2) * (f[1] - f[0]))
            assert values[f'{s}/velocity_rms'] == pytest.approx(v, rel=0.01), s
            assert values[f'{s}/accel_rms'] == pytest.approx(np.std(x), rel=0.01), s
    # the housing path and the noise floor: the levels move and are finite
    assert all(np.isfinite(m.position).all() for _, m in levels)
