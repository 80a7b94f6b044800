"""Recording faults and live control as /diagnostics shows them, on the installed node.

An unwritable record_path must give a clear ERROR (log and /diagnostics) while streaming
continues; a live record_path then starts a file (OK, 'recording to ...') and '' stops it.
"""

import signal

from diagnostic_msgs.msg import DiagnosticStatus
from gear_dyn_ros.recording.reader import RunReader
import pytest
import rclpy
from sim_harness import HANG_TIMEOUT, Harness, SimProcess

UNWRITABLE = '/proc/gear_dyn_no_such_dir/run.mcap'    # not creatable, even as root


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    rclpy.init()
    tmp = tmp_path_factory.mktemp('sim_recording_status')
    proc = SimProcess(['-p', 'omega_h:=0.5', '-p', f'record_path:={UNWRITABLE}'],
                      tmp / 'sim.log')
    h = Harness('gear_dyn_rec_status_test', keys=('samples', 'diagnostics'))
    try:
        h.wait_ready()
        # The status the node started with (the tests below change record_path live, in any
        # order).
        startup = _recording_status(h, 0)
        yield proc, h, tmp, startup
    finally:
        h.destroy()
        proc.stop(signal.SIGINT)
        rclpy.shutdown()


def _recording_status(h: Harness, start: int) -> DiagnosticStatus:
    """The recorder's status in the newest /diagnostics message after index ``start``."""
    assert h.spin_until(lambda: len(h.received['diagnostics']) > start, HANG_TIMEOUT)
    statuses = [s for s in h.messages('diagnostics')[-1].status
                if s.name == 'gear_dyn: recording']
    assert len(statuses) == 1
    return statuses[0]


def test_unwritable_path_is_an_error_and_streaming_continues(node):
    proc, h, _, status = node
    assert status.level == DiagnosticStatus.ERROR, status
    assert status.message, 'the reason must be stated'
    n = len(h.received['samples'])
    assert h.spin_until(lambda: len(h.received['samples']) > n + 20, HANG_TIMEOUT), \
        'stream stalled'
    assert 'gear_dyn_no_such_dir' in proc.log()


def test_live_record_path_starts_and_stops_a_file(node):
    _, h, tmp, _ = node
    path = tmp / 'live.mcap'
    h.set_ok(record_path=str(path))
    seen = len(h.received['diagnostics'])
    status = _recording_status(h, seen)
    assert status.level == DiagnosticStatus.OK and 'recording to' in status.message, status
    n = len(h.received['samples'])
    assert h.spin_until(lambda: len(h.received['samples']) > n + 20, HANG_TIMEOUT)
    h.set_ok(record_path='')
    seen = len(h.received['diagnostics'])
    status = _recording_status(h, seen)
    assert status.level == DiagnosticStatus.OK and status.message == 'not recording', status
    with RunReader(str(path)) as run:          # finished, indexed, and holds the blocks
        assert len(run.samples().t) > 0
        assert '/gear_dyn/samples' in run.topics
