"""record_topics chooses what the in-process recorder writes; /tf_static is in every file."""

from gear_dyn_ros.model import Simulator
from gear_dyn_ros.model.params import GearParams
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.ros.settings import record_keys
import numpy as np
import pytest
import rclpy
from sim_harness import fast_node, spin_to


def _record(tmp_path, choice, events=None):
    path = tmp_path / f'{choice.replace(",", "_")}.mcap'
    node = fast_node(stop_time=0.05, record_topics=choice, record_path=str(path))
    try:
        spin_to(node, 0.05)
    finally:
        node.destroy_node()
    with RunReader(str(path)) as run:
        if events is not None:
            events.append(run.events())
        return {t: run.count(t) for t in run.topics}


def _direct_events(duration):
    """The events of a direct Simulator run with the node's default parameters."""
    return Simulator(GearParams()).advance(duration).events


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.shutdown()


def test_compact_recording_holds_the_daq_events_and_section_only(ros, tmp_path):
    events = []
    counts = _record(tmp_path, 'compact', events)
    assert set(counts) == {'/gear_dyn/daq', '/gear_dyn/events',
                           '/gear_dyn/poincare', '/clock', '/diagnostics', '/tf_static',
                           '/parameter_events'}
    assert counts['/tf_static'] == 1
    # One events cloud per piece with events: 5 chunks of 10 ms, more pieces when the machine
    # is slow (the node cuts chunks to a wall-time budget).  Every event exactly once:
    got, want = events[0], _direct_events(0.05)
    keep = want.t < 0.049
    assert counts['/gear_dyn/events'] >= 5 and keep.sum() > 5
    contact = (got.t < 0.049) & ~np.isin(got.kind, ['pinion_tacho', 'gear_tacho'])
    np.testing.assert_array_equal(np.sort(got.t[contact]), np.sort(want.t[keep]))


def test_default_records_everything_and_bad_choices_are_refused(ros, tmp_path):
    counts = _record(tmp_path, 'all')
    assert {'/gear_dyn/samples', '/gear_dyn/mesh_state', '/tf_static'} <= set(counts)
    assert counts['/gear_dyn/samples'] >= 5          # one cloud per piece: 10 ms chunks or less
    with pytest.raises(ValueError, match='unknown'):
        record_keys('samples,impacts')
    with pytest.raises(ValueError, match='empty'):
        record_keys(' , ')
