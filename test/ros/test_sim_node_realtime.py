"""The installed ``sim`` node at real_time_factor 1: pacing against the wall clock, SIGTERM.

A second node process (default sample rate 51.2 kHz) with a listener process subscribed to
every topic (so the node does all its DDS work; the listener's DDS threads receive it all,
its Python only samples the queues) while this test subscribes only to the
blocks, /clock and /diagnostics (few messages: its arrival times stay a fair wall clock).  Run
below resonance (omega_h = 0.5, paper load otherwise) where the mesh never loses contact:
no impact messages and half the RK4 steps and Poincare messages of omega_h = 1.  That keeps
the node well inside this shared 2-core machine and lets this Python subscriber keep up,
This checks the pacing; what the node sustains
at full load is measured by bench/bench_node.py.
"""

import json
import signal
import time

from gear_dyn_ros import interface
from gear_dyn_ros.params_file import default_params_file, load_gear_params
import numpy as np
import pytest
import rclpy
from sim_harness import Harness, SimProcess, stamp_ns, start_listener

OVERRIDES = {'omega_h': 0.5}
WINDOW_S = 4.0          # wall seconds over which the achieved factor is measured


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    rclpy.init()
    tmp = tmp_path_factory.mktemp('sim_realtime')
    args = []
    for k, v in OVERRIDES.items():
        args += ['-p', f'{k}:={v}']
    proc = SimProcess(args, tmp / 'sim.log')
    h = Harness('gear_dyn_rt_test', keys=('samples', 'clock', 'diagnostics'))
    try:
        h.wait_ready()
        yield proc, h
    finally:
        h.destroy()
        proc.stop(signal.SIGINT)
        rclpy.shutdown()


def test_defaults_come_from_the_installed_params_file(live):
    _, h = live
    shipped = load_gear_params(default_params_file()).with_changes(**OVERRIDES)
    assert h.gear_params() == shipped
    got = h.get(['real_time_factor', 'sample_rate', 'live_rate', 'paused'])
    assert got == {'real_time_factor': 1.0, 'sample_rate': 51200.0, 'live_rate': 400.0,
                   'paused': False}


def test_real_time_factor_one_is_kept(live, capsys):
    proc, h = live
    listener = start_listener(WINDOW_S + 4.0)
    assert h.spin_until(lambda: len(h.received['samples']) > 0, 60.0), proc.log()[-2000:]
    h.spin_for(2.0)             # past start-up, listener matched
    first = len(h.received['samples'])
    n_diag = len(h.received['diagnostics'])
    h.spin_for(WINDOW_S)
    blocks = h.messages('samples', first)
    arrivals = np.array(h.arrival['samples'][first:first + len(blocks)])
    stamps = np.array([stamp_ns(b.header.stamp) for b in blocks]) * 1e-9
    assert len(blocks) > 10
    # The node publishes a block when its first sample is due, so sim time / wall time
    # between the first and last block of the window is the achieved factor.
    achieved = (stamps[-1] - stamps[0]) / (arrivals[-1] - arrivals[0])
    # Lead of simulation over wall time relative to the first block (printed only).
    ahead = (stamps - stamps[0]) - (arrivals - arrivals[0])
    diags = h.messages('diagnostics', n_diag)
    reported = []
    for msg in diags:
        for st in msg.status:
            if st.name == f'{interface.NODE_NAME}: timing':
                reported.append(float({kv.key: kv.value for kv in st.values}
                                      ['real_time_factor_achieved']))
    counts = json.loads(listener.communicate(timeout=60)[0])
    with capsys.disabled():
        print(f'\n  listener received {counts}')
        print(f'  achieved real-time factor {achieved:.4f} over {arrivals[-1] - arrivals[0]:.2f}'
              f' s wall; node reports {reported}; max lead {ahead.max() * 1e3:.1f} ms')
    assert abs(achieved - 1.0) < 0.05, (achieved, reported, proc.log()[-1500:])
    assert reported and all(abs(r - 1.0) < 0.05 for r in reported[1:] or reported)
    assert counts['samples'] > 0 and counts['poincare'] > 0 and counts['mesh_state'] > 0


def test_sigterm_stops_cleanly(live, capsys):
    proc, h = live
    t0 = time.monotonic()
    code = proc.stop(signal.SIGTERM, timeout=30.0)
    elapsed = time.monotonic() - t0
    with capsys.disabled():
        print(f'\n  SIGTERM -> exit in {elapsed:.3f} s (code {code})')
    assert code == 0, proc.log()[-2000:]
    assert 'Traceback' not in proc.log()
