"""SIGINT and SIGTERM in the middle of a replay: exit 0, no traceback, 10 of 10 each (issue 9).

The signal comes while the replay is publishing (a subscriber in this process has received
messages), which is when rclpy's own handler used to invalidate the publisher's context.
"""

import os
import signal
import subprocess
import sys
import time

from bad_files import FIXTURE
import pytest
from test_recording_replay import CLOUD_TYPES, Listener

TRIES = 10


@pytest.mark.slow          # 10 replay processes per signal
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_replay_stops_cleanly_on_signal(context, signum):
    listener = Listener(context, ['/gear_dyn/poincare'], CLOUD_TYPES)
    try:
        for attempt in range(TRIES):
            proc = subprocess.Popen(
                [sys.executable, '-m', 'gear_dyn_ros.cli.replay', str(FIXTURE), '--loop',
                 '--rate', '0.5', '--topics', '/gear_dyn/poincare', '/gear_dyn/samples'],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                env=dict(os.environ))
            seen = len(listener.got['/gear_dyn/poincare'])
            deadline = time.monotonic() + 30.0
            while (len(listener.got['/gear_dyn/poincare']) < seen + 3
                   and time.monotonic() < deadline and proc.poll() is None):
                time.sleep(0.01)
            assert proc.poll() is None, proc.communicate()[1]
            assert len(listener.got['/gear_dyn/poincare']) >= seen + 3, 'replay never published'
            time.sleep(0.05 * attempt)             # vary the moment inside the loop
            proc.send_signal(signum)
            out, err = proc.communicate(timeout=30)
            assert proc.returncode == 0, (attempt, err)
            assert 'Traceback' not in err and 'RCLError' not in err, (attempt, err)
    finally:
        listener.close()
