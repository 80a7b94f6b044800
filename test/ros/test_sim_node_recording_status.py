"""Recording faults and live control as /diagnostics shows them, on the installed node.

An unwritable record_path must give a clear ERROR (log and /diagnostics) while streaming
continues; a live record_path then starts a file (OK, 'recording to ...') and '' stops it.
The node is the ``gear_dyn_ros.testing`` handle's (a domain of the module's own), stepped in
simulation time: "streaming continues" is a count of the blocks up to the stop.
"""

from diagnostic_msgs.msg import DiagnosticStatus
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.testing import TestDomain
import pytest
from sim_harness import HANG_TIMEOUT

UNWRITABLE = '/proc/gear_dyn_no_such_dir/run.mcap'    # not creatable, even as root


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('sim_recording_status')
    with TestDomain(tmp / 'gear_dyn') as domain:
        sim = domain.sim({'omega_h': 0.5, 'record_path': UNWRITABLE}, topics=['samples'])
        # The status the node started with (the tests below change record_path live, in any
        # order).
        startup = _recording_status(sim, 0)
        yield sim, tmp, startup


def _recording_status(sim, start: int) -> DiagnosticStatus:
    """The recorder's status in the newest /diagnostics message after index ``start``."""
    diagnostics = sim.streams['diagnostics']
    sim.session.wait(lambda: len(diagnostics) > start, HANG_TIMEOUT, 'a /diagnostics report')
    statuses = [s for s in diagnostics.messages()[-1].status
                if s.name == 'gear_dyn: recording']
    assert len(statuses) == 1
    return statuses[0]


def _blocks_after_stepping(sim, seconds: float = 0.3) -> int:
    """Step the node on by ``seconds`` of simulation time (every message it sent until then
    delivered); the blocks received so far."""
    sim.advance_to(sim.time + seconds)
    return len(sim.streams['samples'])


def test_unwritable_path_is_an_error_and_streaming_continues(node):
    sim, _, status = node
    assert status.level == DiagnosticStatus.ERROR, status
    assert status.message, 'the reason must be stated'
    n = len(sim.streams['samples'])
    assert _blocks_after_stepping(sim) > n + 20, 'stream stalled'
    assert 'gear_dyn_no_such_dir' in sim.log()


def test_live_record_path_starts_and_stops_a_file(node):
    sim, tmp, _ = node
    path = tmp / 'live.mcap'
    sim.set(record_path=str(path))
    seen = len(sim.streams['diagnostics'])
    status = _recording_status(sim, seen)
    assert status.level == DiagnosticStatus.OK and 'recording to' in status.message, status
    n = len(sim.streams['samples'])
    assert _blocks_after_stepping(sim) > n + 20
    sim.set(record_path='')
    seen = len(sim.streams['diagnostics'])
    status = _recording_status(sim, seen)
    assert status.level == DiagnosticStatus.OK and status.message == 'not recording', status
    with RunReader(str(path)) as run:          # finished, indexed, and holds the blocks
        assert len(run.samples().t) > 0
        assert '/gear_dyn/samples' in run.topics
