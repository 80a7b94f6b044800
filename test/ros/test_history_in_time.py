"""Histories sized in time (issue 9, item 6): every KEEP_LAST depth holds contract.HISTORY_S of
its topic at the highest rate the declared parameter ranges allow, and a reliable Python
subscriber on ~/samples loses nothing at the shortest chunk_duration.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys

from gear_dyn_ros import contract
from gear_dyn_ros.model import spec
from gear_dyn_ros.ros.settings import NodeSettings
import numpy as np
import pytest
import rclpy
from sim_harness import HANG_TIMEOUT, Harness, SimProcess, wait_exit

SPECS = spec.specs(NodeSettings)
PER_CHUNK = ('samples', 'poincare', 'events', 'daq')
LIVE = ('mesh_state', 'mesh_force', 'pinion_accel', 'gear_accel', 'joint_states')  # live_rate
STOP = 2.5                      # simulated s at the shortest chunk: 2 500 blocks
SAMPLE_RATE = 51200.0
PAUSE_S = 0.8                   # the subscriber process stopped for this long (wall s)
HERE = Path(__file__).resolve().parent


def _depth(key: str) -> int:
    return contract.TOPICS[key][2][2]


def test_every_depth_covers_the_window_at_the_highest_allowed_rate():
    window = contract.HISTORY_S
    assert window >= 2.0
    shortest = SPECS['chunk_duration'].lo
    for key in PER_CHUNK:       # one cloud per chunk (a chunk cut into pieces is longer work)
        assert _depth(key) >= window / shortest, key
    for key in LIVE:
        assert _depth(key) >= window * SPECS['live_rate'].hi, key
    assert _depth('clock') >= window * SPECS['clock_rate'].hi
    assert set(PER_CHUNK + LIVE + ('clock', 'diagnostics')) == set(contract.TOPICS)
    # /diagnostics is 1 Hz of wall time
    assert _depth('diagnostics') >= window * 1.0


def test_the_shortest_chunk_is_the_timer_period():
    """Below the 1 ms timer a chunk gives no lower latency, only more messages: refused."""
    assert SPECS['chunk_duration'].lo == pytest.approx(1e-3)
    with pytest.raises(ValueError, match='chunk_duration'):
        NodeSettings().with_changes(chunk_duration=1e-4)
    NodeSettings().with_changes(chunk_duration=1e-3)


def _timing_totals(h: Harness) -> dict:
    diag = h.messages('diagnostics')[-1]
    timing = next(st for st in diag.status if st.name.endswith(': timing'))
    return {kv.key: kv.value for kv in timing.values}


def run_paused_subscriber(tmp_path, extra_args=(), pause_s: float = PAUSE_S):
    """(blocks the node sent, the subscriber's JSON report) for one run at the shortest chunk.

    The installed node at chunk_duration = 1 ms (1 000 blocks per second), real time; a plain
    rclpy reliable subscriber in its own process with a queue of the same 2 s (its own queue
    has to cover its own pauses); the subscriber's whole process is stopped for ``pause_s``
    mid-run (a descheduled process: its DDS threads too), so the blocks sent meanwhile reach
    it only as repairs from the node's history.
    """
    sub = subprocess.Popen([sys.executable, str(HERE / 'history_subscriber.py'),
                            str(contract.CHUNK_DEPTH)], stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, text=True)
    rclpy.init()
    h = Harness('gear_dyn_history_test', keys=('diagnostics',))
    proc = None
    try:
        proc = SimProcess(['-p', 'chunk_duration:=0.001', '-p', 'real_time_factor:=1.0',
                           '-p', 'paused:=true', '-p', f'stop_time:={STOP}',
                           '-p', 'status_period:=0.0', '-p', 'live_rate:=0.0', *extra_args],
                          tmp_path / 'node')
        h.wait_ready()
        assert sub.stdout.readline().strip() == 'ready'
        h.set_ok(paused=False)
        h.spin_for(0.5)
        os.kill(sub.pid, signal.SIGSTOP)
        h.spin_for(pause_s)
        os.kill(sub.pid, signal.SIGCONT)

        def held() -> bool:
            return 'holding at stop_time' in proc.log()

        assert h.spin_until(held, HANG_TIMEOUT), proc.log()[-2000:]
        n_diag = len(h.received['diagnostics'])
        assert h.spin_until(lambda: len(h.received['diagnostics']) > n_diag + 2, HANG_TIMEOUT)
        sent = int(_timing_totals(h)['messages_samples'])
        # Repairs (resent on NACKs, heartbeats every few s): the subscriber waits for all
        # `sent` blocks, up to its REPAIR_TIMEOUT_S, then reports.
        out, _ = sub.communicate(f'{sent}\n', timeout=HANG_TIMEOUT)
        return sent, json.loads(out.strip().splitlines()[-1])
    finally:
        if sub.poll() is None:
            sub.kill()
        h.destroy()
        try:
            if proc is not None:
                wait_exit(proc, signal.SIGINT)
        finally:
            rclpy.shutdown()


def test_reliable_subscriber_loses_no_block_at_the_shortest_chunk(tmp_path):
    sent, got = run_paused_subscriber(tmp_path)
    assert sent >= STOP / 1e-3 - 1
    assert got['blocks'] == sent
    first, count = np.array(got['first']), np.array(got['count'])
    np.testing.assert_array_equal(first[1:], first[:-1] + count[:-1])   # contiguous, in order
    assert first[0] == 0
