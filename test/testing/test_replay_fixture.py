"""gear_dyn_replay: the installed ``replay`` into the test's domain, checked against the file.

The expectation comes from the recording itself, read by the package's reader (message
bytes, counts after the start offset); the replayed bytes must be the recorded ones.
"""

from pathlib import Path

from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.testing.replay import ReplayError
import numpy as np
import pytest

FIXTURE = Path(__file__).resolve().parents[1] / 'fixtures' / 'periodic_omega1.mcap'
DAQ, MESH, CLOCK = '/gear_dyn/daq', '/gear_dyn/mesh_state', '/clock'


def recorded(topic, start_ns=None):
    with RunReader(str(FIXTURE)) as run:
        return [m.data for _, _, m in run.raw_messages([topic])
                if start_ns is None or m.log_time >= start_ns]


def same_bytes(got, want):
    """The recorded CDR, as DDS delivers it: padded with zeros to a multiple of 4 bytes."""
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g[:len(w)] == w and g[len(w):] == bytes(len(g) - len(w)) and len(g) % 4 == 0


def test_replay_delivers_the_recording_bit_for_bit(gear_dyn_replay):
    run = gear_dyn_replay(FIXTURE, rate=0.0, topics=[DAQ, MESH, CLOCK])
    assert run.exit_code == 0 and run.topics == sorted([DAQ, MESH, CLOCK])
    for topic in (DAQ, MESH, CLOCK):
        same_bytes(run.streams[topic].raw(), recorded(topic))
    daq = run.collect(DAQ)
    with RunReader(str(FIXTURE)) as rec:
        q = rec.daq()
    np.testing.assert_array_equal(daq['t'], q.t)
    assert set(daq) == {'t'} | set(q.channels)
    for name, values in q.channels.items():
        np.testing.assert_array_equal(daq[name], values)
    mesh = run.collect(MESH)
    assert set(mesh) == {'t', 'mesh_position', 'mesh_velocity', 'mesh_effort'}
    assert len(mesh) == len(recorded(MESH))
    part = run.collect(DAQ, since=0.05, until=0.1)
    assert part['t'][0] >= 0.05 and part['t'][-1] < 0.1
    assert len(part) == np.count_nonzero((q.t >= 0.05 - 1e-9) & (q.t < 0.1 - 1e-9))


def test_start_offset_rate_and_no_clock(gear_dyn_replay):
    with RunReader(str(FIXTURE)) as rec:
        first = min(m.log_time for _, _, m in rec.raw_messages([MESH]))
    start_ns = first + int(0.1 * 1e9)
    run = gear_dyn_replay(FIXTURE, rate=4.0, topics=[MESH], start=0.1, clock=False)
    assert run.topics == [MESH]
    same_bytes(run.streams[MESH].raw(), recorded(MESH, start_ns))
    assert '--no-clock' in run.command and '--start' in run.command


def test_unknown_topic_is_one_clear_error(gear_dyn_replay):
    with pytest.raises(ReplayError, match='has no topic /no/such'):
        gear_dyn_replay(FIXTURE, topics=['/no/such'])
