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

from gear_dyn_ros import contract
from gear_dyn_ros.model.params_file import default_params_file, load_gear_params
import numpy as np
import pytest
import rclpy
from gear_dyn_ros.recording import cloud_decode
from sim_harness import HANG_TIMEOUT, Harness, SimProcess, stamp_ns, start_listener

OVERRIDES = {'omega_h': 0.5}
WINDOW_S = 4.0          # wall seconds over which the achieved factor is measured


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    rclpy.init()
    tmp = tmp_path_factory.mktemp('sim_realtime')
    args = []
    for k, v in OVERRIDES.items():
        args += ['-p', f'{k}:={v}']
    h = Harness('gear_dyn_rt_test', keys=('samples', 'clock', 'diagnostics'))
    proc = None
    try:
        proc = SimProcess(args, tmp / 'node')
        h.wait_ready()
        yield proc, h
    finally:
        h.destroy()
        if proc is not None:
            proc.stop(signal.SIGINT)
        rclpy.shutdown()


def test_defaults_come_from_the_installed_params_file(live):
    _, h = live
    shipped = load_gear_params(default_params_file()).with_changes(**OVERRIDES)
    assert h.gear_params() == shipped
    got = h.get(['real_time_factor', 'sample_rate', 'live_rate', 'paused'])
    assert got == {'real_time_factor': 1.0, 'sample_rate': 51200.0, 'live_rate': 400.0,
                   'paused': False}


def _timing(msg):
    """(sim stamp [ns], timing values) of one /diagnostics message."""
    for st in msg.status:
        if st.name == f'{contract.NODE_NAME}: timing':
            return stamp_ns(msg.header.stamp), {kv.key: kv.value for kv in st.values}
    raise AssertionError('no timing status')


def _newest_sample_ns(h: Harness) -> float:
    """Simulation time [ns] of the last sample of the newest block received."""
    data = h.received['samples']
    return float(cloud_decode.decode(data[-1]).column('t')[-1]) * 1e9 if data else -1.0


def test_real_time_factor_one_streams_on_the_sim_clock(live, capsys):
    """Deterministic checks only: blocks gap-free on the sample grid, every sample the node
    counts in /diagnostics received, /clock complete.  The achieved factor and the lead over
    the wall clock are printed here (arrival times on a shared machine jitter by 100s of ms)
    and measured by bench/bench_node.py."""
    proc, h = live
    listener = start_listener(WINDOW_S + 4.0)
    assert h.spin_until(lambda: len(h.received['samples']) > 0, HANG_TIMEOUT), \
        proc.log()[-2000:]
    # Past start-up: the listener's subscription is in the graph beside this one (a count).
    blocks_topic = contract.resolve(contract.TOPICS['samples'][0])
    assert h.spin_until(lambda: h.node.count_subscribers(blocks_topic) >= 2, HANG_TIMEOUT)
    first = len(h.received['samples'])
    n_diag = len(h.received['diagnostics'])
    n_clock = len(h.received['clock'])
    assert h.spin_until(lambda: len(h.received['diagnostics']) >= n_diag + 2, HANG_TIMEOUT)
    # The window ends at the last of these reports; the blocks and /clock ticks up to its
    # stamp (simulation time) are waited for, not a wall-clock interval.
    n_window = len(h.received['diagnostics']) - n_diag
    s_end = stamp_ns(h.messages('diagnostics', n_diag)[n_window - 1].header.stamp)
    assert h.spin_until(lambda: _newest_sample_ns(h) >= s_end and h.received['clock']
                        and stamp_ns(h.messages('clock')[-1].clock) >= s_end, HANG_TIMEOUT)
    blocks = h.messages('samples', first)
    arrivals = np.array(h.arrival['samples'][first:first + len(blocks)])
    stamps = np.array([stamp_ns(b.header.stamp) for b in blocks])
    assert len(blocks) > 10
    # Gap-free on the absolute grid t_k = k / sample_rate (rounded to the ns).
    # (the block is a PointCloud2: exact float64 sample times in its field t)
    t = np.rint(np.concatenate([cloud_decode.from_message(b).column('t')
                                for b in blocks]) * 1e9)
    rate = 51200.0
    k0 = round(t[0] * rate / 1e9)
    # (t_k comes from tau / omega_n in the kernel: 1 ns of rounding either way)
    np.testing.assert_allclose(t, (k0 + np.arange(len(t))) * 1e9 / rate, rtol=0, atol=1.0)
    # The node's own totals: samples published between two /diagnostics are the samples
    # received with stamps in between (the diagnostics stamp is the simulation time).
    diags = [_timing(m) for m in h.messages('diagnostics', n_diag)[:n_window]]
    (s1, v1), (s2, v2) = diags[0], diags[-1]
    # (a diagnostics stamp may fall inside the sample period just before the first block we
    # kept: no grid sample lies between, so the counts below still cover the window)
    assert s1 >= t[0] - 1e9 / rate and s2 <= t[-1] + 1e9 / rate
    published = int(v2['samples_published']) - int(v1['samples_published'])
    assert published == int(np.count_nonzero((t > s1) & (t <= s2))), (published, s1, s2)
    assert int(v2['blocks_published']) - int(v1['blocks_published']) == \
        int(np.count_nonzero((stamps > s1) & (stamps <= s2)))
    # /clock: every 10 ms tick of the window, in order.
    clocks = np.array([stamp_ns(m.clock) for m in h.messages('clock', n_clock)])
    inner = clocks[(clocks > s1) & (clocks <= s2)]
    np.testing.assert_array_equal(inner, np.arange(inner[0], s2 + 1, 10_000_000))
    # Lead of simulation over wall time relative to the first block (printed only).
    ahead = (stamps - stamps[0]) * 1e-9 - (arrivals - arrivals[0])
    achieved = (stamps[-1] - stamps[0]) * 1e-9 / (arrivals[-1] - arrivals[0])
    reported = [float(v['real_time_factor_achieved']) for _, v in diags]
    counts = json.loads(listener.communicate(timeout=HANG_TIMEOUT)[0])
    with capsys.disabled():
        print(f'\n  listener received {counts}')
        print(f'  achieved real-time factor {achieved:.4f} over {arrivals[-1] - arrivals[0]:.2f}'
              f' s wall; node reports {reported}; max lead {ahead.max() * 1e3:.1f} ms')
    assert all(float(v['real_time_factor_requested']) == 1.0 for _, v in diags)
    assert counts['samples'] > 0 and counts['poincare'] > 0 and counts['mesh_state'] > 0


@pytest.mark.last          # stops the module's node
def test_sigterm_stops_cleanly(live, capsys):
    proc, h = live
    t0 = time.monotonic()
    code = proc.stop(signal.SIGTERM, timeout=30.0)
    elapsed = time.monotonic() - t0
    with capsys.disabled():
        print(f'\n  SIGTERM -> exit in {elapsed:.3f} s (code {code})')
    assert code == 0, proc.log()[-2000:]
    assert 'Traceback' not in proc.log()
