"""The installed ``sim`` node over real DDS: streams, parameters, events, faults.

One node process for the whole module, started from install/.../lib/gear_dyn_ros/sim with
real_time_factor 0 and ``paused``; the tests drive it segment by segment with the
``stop_time`` parameter (the node integrates up to it, then holds), and a reference
``Simulator`` in this process is advanced in lockstep with the same parameter changes.
Because the model is chunk-independent, every block, Poincare point and event the node
streams must equal the reference exactly.  The tests share the node but not an order: each
one streams what it checks (or reads the whole history, which is order-free), and leaves the
node and the reference in lockstep.

The batched topics (~/samples, ~/poincare, ~/events, ~/daq/*) are one PointCloud2 per chunk;
they are read through rclpy's deserialisation and the rclpy-free cloud decoder, and compared
with the reference in float64, bit for bit (times included).  Segments run at
real_time_factor 0 (SEGMENT_RTF) and are waited for by counts: the blocks the reference
produced, its Poincare points and events, and the node's own totals (``messages_<key>`` of the
/diagnostics report that says it holds at the segment's end).  Every writer keeps 2 s of its
topic at the highest rate (contract.topics), far more than a segment here sends, so a slow
reader on a busy machine is late, never short.  Only the bad-values test keeps a paced
segment (PACED_RTF), so that its refusals arrive while the node streams; the divergence test
has its real-time stretch.
"""

import math
import os
import signal
import time

from gear_dyn_ros import contract
from gear_dyn_ros.model import CHANNEL_NAMES, KIND_NAMES, Simulator, static_equilibrium
from gear_dyn_ros.model.shafts import TACHO_KINDS
from gear_dyn_ros.model.params import GearParams
from gear_dyn_ros.model.params_file import default_params_file, load_gear_params
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.ros import parameters as node_parameters
from gear_dyn_ros.sensors.live import LiveStreams
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
import rclpy
from gear_dyn_ros.ros.node.sim_node import message_class as sim_message_class
from sim_harness import (HANG_TIMEOUT, Harness, raw_param, SIM_EXE, SimProcess, stamp_ns,
                         wait_exit)

SAMPLE_RATE = 51200.0
LIVE_RATE = 200.0               # set with -p: anti-alias decimated by 256
CLOCK_RATE = 100.0
FILE_DAMPING = 0.06             # set through our own --params-file
PACED_RTF = 0.4                 # a stream that lasts while a test sends it requests
SEGMENT_RTF = 0.0               # every other segment: as fast as possible, waited on counts


class Reference:
    """A direct Simulator run with the node's parameters, advanced like the node."""

    def __init__(self, params: GearParams) -> None:
        self.sim = Simulator(params, sample_rate=SAMPLE_RATE)
        self.samples = []
        self.poincare = []
        self.events = []
        self.divergences = 0
        self.follow_limit()

    def follow_limit(self) -> None:
        """The node's divergence bound: divergence_limit beyond the static deflection."""
        self.sim.divergence_limit = node_parameters.effective_limit(
            self.sim.params, node_parameters.NodeSettings().divergence_limit)

    def advance_to(self, stop: float) -> None:
        while stop - self.sim.t > 1e-12:
            chunk = self.sim.advance(stop - self.sim.t)
            self.samples.append(chunk.samples)
            self.poincare.append(chunk.poincare)
            self.events.append(chunk.events)
            if chunk.diverged:
                self.divergences += 1
                self.sim.reset()

    def cat(self, which: str, attr: str) -> np.ndarray:
        parts = [getattr(c, attr) for c in getattr(self, which)]
        return np.concatenate(parts) if parts else np.empty(0)


class Run:
    """The node process, the test node, the reference, and what was received so far."""

    def __init__(self, tmp_path_factory) -> None:
        tmp = tmp_path_factory.mktemp('sim_streams')
        params_file = tmp / 'override.yaml'
        params_file.write_text(
            f'gear_dyn:\n  ros__parameters:\n    bearing_damping_ratio: {FILE_DAMPING}\n')
        self.h = Harness()
        try:
            self.proc = SimProcess(
                ['--params-file', str(params_file), '-p', 'real_time_factor:=0.0',
                 '-p', 'paused:=true', '-p', f'live_rate:={LIVE_RATE}'], tmp / 'node')
        except BaseException:
            self.h.destroy()
            raise
        self.h.wait_ready()
        self.params = self.h.gear_params()
        self.initial = self.h.get(['pinion_mass', 'mesh_stiffness', 'bearing_damping_ratio',
                                   'live_rate', 'real_time_factor', 'paused', 'sample_rate',
                                   'force_sign'])
        self.ref = Reference(self.params)
        self.t = 0.0
        self.block_cache = []

    def run_to(self, stop: float, rtf: float = SEGMENT_RTF, lossless: bool = True,
               **changes) -> None:
        """Apply ``changes`` (held), then integrate to ``stop`` on both sides and collect.

        ``lossless``: the segment's Poincare points and events all arrive (paced segments);
        wait for as many as the reference produced.  Segments at real_time_factor 0 or
        diverging lose some (the writer's KEEP_LAST history): they are drained, and their
        checks filter by time."""
        if changes:
            self.h.set_ok(**changes)
            self.ref.sim.set_params(**{k: v for k, v in changes.items()
                                       if k in GearParams.__dataclass_fields__})
            self.ref.follow_limit()
        self.h.set_ok(real_time_factor=rtf)
        self.n_diag = len(self.h.received['diagnostics'])
        self.h.set_ok(stop_time=stop, paused=False)
        t0 = self.t
        self.ref.advance_to(stop)
        self.t = stop
        n_expected = sum(len(s) for s in self.ref.samples)
        got = self.wait(lambda: self.n_samples() >= n_expected, HANG_TIMEOUT)
        assert got, (self.n_samples(), n_expected, self.proc.log()[-2000:])
        if lossless:
            self.settle(t0)
        else:
            self.drain()

    def drain(self) -> None:
        """After a lossy segment: take what is still queued before the next segment starts,
        so that its flood cannot push the next segment's events out of the writer's history:
        until every topic holds what the node reports sent when it held at the segment's end
        (its /diagnostics totals; nothing is asserted on these counts)."""
        totals = self.h.wait_held(self.t, self.n_diag)
        keys = [k for k in self.h.received
                if k != 'diagnostics' and f'messages_{k}' in totals]
        self.h.wait_sent(totals, keys)

    def settle(self, t_from: float) -> None:
        """Wait until every Poincare point and event of [t_from, t) the reference produced
        has arrived (they follow the segment's blocks); a count, not a quiet interval."""
        lo, hi = round(t_from * 1e9), round(self.t * 1e9)
        want_p = _count_between(self.ref.cat('poincare', 't'), lo, hi)
        want_e = sum(_count_between(e.t, lo, hi) for e in self.ref.events)

        seen = {'poincare': 0, 'events': 0}
        got = {'poincare': 0, 'events': 0}

        def arrived() -> bool:
            # Incremental: one cloud per chunk, the points counted by their exact times.
            for key in got:
                new = self.h.messages(key, seen[key])
                seen[key] += len(new)
                for m in new:
                    c = _columns(m)[1]
                    t = np.rint(c['t'] * 1e9)
                    inside = (t >= lo) & (t < hi)
                    if key == 'events':     # contact events only (not the tacho pulses)
                        inside &= ~np.isin(c['kind'].astype(np.int64), TACHO_KINDS)
                    got[key] += int(np.count_nonzero(inside))
            return got['poincare'] >= want_p and got['events'] >= want_e
        assert self.wait(arrived, HANG_TIMEOUT), ('Poincare points or events missing', got,
                                                  (want_p, want_e), lo, hi)

    def wait(self, predicate, timeout: float) -> bool:
        """Spin in 0.2 s slices (every callback that is ready), testing between slices."""
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                return False
            self.h.spin_for(0.2)
        return True

    def n_samples(self) -> int:
        return sum(_n_points(b) for b in self.h.received['samples'])

    def streamed(self, seconds: float = 0.2) -> None:
        """Make sure something was streamed (a test run alone comes first)."""
        if not self.h.received['samples']:
            self.run_to(self.t + seconds)


def _count_between(t: np.ndarray, lo: int, hi: int) -> int:
    ns = np.rint(np.asarray(t) * 1e9)
    return int(np.count_nonzero((ns >= lo) & (ns < hi)))


def _n_points(data: bytes) -> int:
    return cloud_decode.decode(data).width


def _columns(msg):
    """An rclpy PointCloud2 as named float64/uint8 columns (and its stamp)."""
    return stamp_ns(msg.header.stamp), cloud_decode.from_message(msg).columns()


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    rclpy.init()
    r = Run(tmp_path_factory)
    yield r
    r.h.destroy()
    try:
        wait_exit(r.proc, signal.SIGINT)
    finally:
        rclpy.shutdown()


AXES = ('x1', 'y1', 'z1', 'x2', 'y2', 'z2')


def blocks(run: Run):
    """All received blocks as arrays (t [s], positions, velocities, accelerations, mesh
    force, block stamps), converted once per message (rclpy-deserialised)."""
    cache = run.block_cache
    for msg in run.h.messages('samples', len(cache)):
        assert msg.header.frame_id == contract.FRAME_GEAR_PAIR
        s0, c = _columns(msg)
        cache.append((
            s0, c['t'], np.column_stack([c['delta']] + [c[a] for a in AXES]).reshape(-1, 7),
            np.column_stack([c['delta_dot']] + [c[a + '_dot'] for a in AXES]).reshape(-1, 7),
            np.column_stack([c['delta_ddot']] + [c[a + '_ddot'] for a in AXES]).reshape(-1, 7),
            c['mesh_force']))
    return tuple(np.concatenate([c[i] for c in cache]) for i in range(1, 6)) + (
        np.array([c[0] for c in cache], dtype=np.int64),)


def expected_blocks(ref: Reference):
    t = ref.cat('samples', 't')
    pos = np.column_stack((ref.cat('samples', 'delta'), ref.cat('samples', 'disp')))
    vel = np.column_stack((ref.cat('samples', 'delta_dot'), ref.cat('samples', 'vel')))
    acc = np.column_stack((ref.cat('samples', 'delta_ddot'), ref.cat('samples', 'acc')))
    return t, pos, vel, acc, ref.cat('samples', 'mesh_force')


def assert_blocks_equal_reference(run: Run) -> None:
    t, p, v, a, f, stamps = blocks(run)
    te, pe, ve, ae, fe = expected_blocks(run.ref)
    assert len(t) == len(te), (len(t), len(te))
    assert np.all(np.diff(stamps) > 0), 'block stamps must strictly increase'
    assert np.all(np.diff(t) > 0), 'sample times must strictly increase'
    np.testing.assert_array_equal(t, te)            # gap-free, on the absolute grid, exact
    for got, want in ((p, pe), (v, ve), (a, ae), (f, fe)):
        np.testing.assert_array_equal(got, want)


def test_installed_executable_exists():
    assert SIM_EXE.is_file() and os.access(SIM_EXE, os.X_OK), SIM_EXE


def test_parameters_from_default_file_params_file_and_cli(run):
    values = run.initial            # as the node started (other tests change some of them)
    shipped = load_gear_params(default_params_file())
    assert values['pinion_mass'] == shipped.pinion_mass
    assert values['mesh_stiffness'] == shipped.mesh_stiffness
    assert values['force_sign'] == shipped.force_sign
    assert values['bearing_damping_ratio'] == FILE_DAMPING      # our --params-file wins
    assert values['live_rate'] == LIVE_RATE                     # -p wins
    assert values['real_time_factor'] == 0.0
    assert values['sample_rate'] == SAMPLE_RATE
    assert run.params == shipped.with_changes(bearing_damping_ratio=FILE_DAMPING)


def test_streams_equal_direct_simulation(run):
    t0 = run.t
    run.run_to(t0 + 0.2)
    assert_blocks_equal_reference(run)
    # Units and magnitudes: delta in metres around the static deflection (~4e-5 m), mesh
    # force in newtons around the static load, accelerations in m/s^2 (in this segment).
    t, p, v, a, e, _ = blocks(run)
    seg = t >= t0
    t, p, v, a, e = t[seg], p[seg], v[seg], a[seg], e[seg]
    d = run.ref.sim.derived
    rest = static_equilibrium(run.params)[6] * d.b_c
    steady = p[len(p) // 2:, 0]
    assert 0.5 * rest < steady.mean() < 1.5 * rest
    f_static = run.params.f_m * d.force_unit_mesh / d.a[5]
    assert 0.5 * f_static < e[len(e) // 2:].mean() < 1.5 * f_static
    assert 1e-3 < np.abs(v[:, 0]).max() < 10.0           # m/s
    assert 1e1 < np.abs(a[:, 0]).max() < 1e7             # m/s^2


def test_live_streams_are_the_anti_aliased_full_rate_samples(run):
    """The live streams are the block through the anti-alias decimator (sensors/live.py,
    whose alias and passband tests are in test/sensors): here, that the node feeds it the
    right signals and sends every output, on the grid k / live_rate, in the right frames."""
    # The linear-phase filter is 0.7 s long (350 ms latency): an output depends on 0.7 s of
    # input.  0.8 s of this test's own segment, so that the last 0.1 s checked below sees
    # none of another test's load (random order), nor the filter's start from zeros.
    run.run_to(max(run.t, 0.2) + 0.8, rtf=0.0)
    if run.ref.divergences:
        # a divergence restarts the node's filters at one of its chunks: only the grid
        t = np.array([stamp_ns(m.header.stamp) for m in run.h.messages('mesh_state')])
        assert len(t) > 20 and np.all(np.diff(t) > 0)
        assert np.isin(np.diff(t), [round(1e9 / LIVE_RATE) + k for k in (-1, 0, 1)]).mean() \
            > 0.9
        return
    live = LiveStreams(SAMPLE_RATE, LIVE_RATE)
    ref = [live.push(s) for s in run.ref.samples]
    t = np.concatenate([b.t for b in ref])
    want = np.concatenate([b.values for b in ref])
    assert len(t) > 20
    # DDS orders nothing across topics: the last live messages may follow the last block
    live_keys = ('mesh_state', 'mesh_force', 'pinion_accel', 'gear_accel')
    run.wait(lambda: all(len(run.h.received[k]) >= len(t) for k in live_keys), HANG_TIMEOUT)
    states = run.h.messages('mesh_state')
    assert len(states) == len(t), 'reliable live stream: every sample'
    np.testing.assert_array_equal([stamp_ns(m.header.stamp) for m in states],
                                  np.rint(np.arange(len(t)) * 1e9 / LIVE_RATE))
    np.testing.assert_array_equal([stamp_ns(m.header.stamp) for m in states],
                                  np.rint(t * 1e9).astype(np.int64))
    for i, msg in enumerate(states):
        assert list(msg.name) == ['mesh']
        assert (msg.position[0], msg.velocity[0], msg.effort[0]) == tuple(want[i, :3])
    forces = run.h.messages('mesh_force')
    assert len(forces) == len(t)
    for i, msg in enumerate(forces):
        assert msg.header.frame_id == contract.FRAME_GEAR_PAIR
        f = msg.wrench.force
        assert (f.x, f.y, f.z) == tuple(want[i, 3:6])
        assert (msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z) == (0, 0, 0)
    for key, cols, frame in (('pinion_accel', slice(6, 9), contract.FRAME_PINION),
                             ('gear_accel', slice(9, 12), contract.FRAME_GEAR)):
        msgs = run.h.messages(key)
        assert len(msgs) == len(t)
        for i, msg in enumerate(msgs):
            la = msg.linear_acceleration
            assert msg.header.frame_id == frame
            assert (la.x, la.y, la.z) == tuple(want[i, cols])
            assert msg.orientation_covariance[0] == -1.0
            assert msg.angular_velocity_covariance[0] == -1.0
    # the low-passed mesh force is the static load, not an alias of the mesh frequency
    d = run.ref.sim.derived
    f_static = run.params.f_m * d.force_unit_mesh / d.a[5]
    # (the last 0.1 s: outputs of inputs from this test's own segment only)
    late = want[-int(0.1 * LIVE_RATE):, 2]
    assert np.abs(late - late.mean()).max() < 0.2 * f_static


def test_daq_channels_are_the_fine_grid_through_the_daq(run):
    """~/daq: one cloud per chunk, every channel in one record per sample, on k / daq_rate."""
    run.streamed()
    n_blocks = len(run.h.received['samples'])
    channels = ('pinion_accel_x', 'pinion_accel_y', 'pinion_accel_z', 'gear_accel_x',
                'gear_accel_y', 'gear_accel_z', 'mesh_force')
    msgs = run.h.messages('daq')
    assert len(msgs) == n_blocks
    assert {m.header.frame_id for m in msgs} == {contract.FRAME_GEAR_PAIR}
    assert [stamp_ns(m.header.stamp) for m in msgs] == \
        [stamp_ns(m.header.stamp) for m in run.h.messages('samples')]
    assert [(f.name, f.datatype) for f in msgs[-1].fields] == \
        [('t', 8)] + [(name, 7) for name in channels]       # float64 t, float32 channels
    cols = [_columns(m)[1] for m in msgs]
    t = np.concatenate([c['t'] for c in cols])
    if not run.ref.divergences:     # (a divergence restarts the DAQ at a chunk)
        np.testing.assert_array_equal(t, np.arange(len(t)) / 51200.0)
    assert np.all(np.diff(t) > 0)
    assert t[-1] > run.t - 0.01
    # the DAQ's mesh force follows the block's within the band (static load to 1 %); after a
    # divergence (another test of the module, in random order) the DAQ restarted at a chunk
    # and the averages cover different transients
    f = np.concatenate([x['mesh_force'] for x in cols])
    _, _, _, _, fb, _ = blocks(run)
    if not run.ref.divergences:
        assert abs(f[len(f) // 2:].mean() - fb[len(fb) // 2:].mean()) < 0.01 * abs(fb.mean())


def test_clock_consistent_with_stamps(run):
    if run.t < 0.4:
        run.run_to(0.4, rtf=0.0)        # past the live filter's 350 ms latency (mesh_state)
    t0 = run.t
    run.run_to(t0 + 0.1)            # paced: no tick lost (at real_time_factor 0 some may be)
    clocks = np.array([stamp_ns(m.clock) for m in run.h.messages('clock')], dtype=np.int64)
    assert np.all(np.diff(clocks) > 0)
    tick = round(1e9 / CLOCK_RATE)
    assert np.all(clocks % tick == 0), 'every tick on the k / clock_rate grid'
    lo, hi = round(t0 * 1e9) + tick, round(run.t * 1e9) - tick
    inner = clocks[(clocks > lo) & (clocks < hi)]
    np.testing.assert_array_equal(inner, np.arange((lo // tick + 1) * tick, hi, tick))
    assert len(inner) >= 0.1 * CLOCK_RATE - 4
    t, *_ = blocks(run)
    t = np.rint(t * 1e9).astype(np.int64)
    # /clock ticks cover the streamed time: the last tick is the last 10 ms mark reached.
    assert clocks[-1] <= t[-1] + 1e9 / SAMPLE_RATE
    assert clocks[-1] > t[-1] - 1e9 / CLOCK_RATE
    for key in ('poincare', 'events', 'mesh_state', 'samples', 'daq'):
        stamps = np.array([stamp_ns(m.header.stamp) for m in run.h.messages(key)])
        if key == 'events' and not len(stamps):
            # Run first in random order, the first 0.1 s may hold no impact: then none is due.
            assert not sum(len(e) for e in run.ref.events)
            continue
        # One cloud per chunk (stamped at its start) and live samples: strictly increasing.
        bad = np.flatnonzero(np.diff(stamps) < 1)
        assert not len(bad), (key, [(stamps[i], stamps[i + 1]) for i in bad[:5]])
        assert len(stamps), key
        assert stamps[-1] <= clocks[-1] + 1e9 / CLOCK_RATE


def _poincare(run: Run, start: int = 0):
    cols = []
    for msg in run.h.messages('poincare', start):
        assert msg.header.frame_id == contract.FRAME_GEAR_PAIR
        cols.append(_columns(msg)[1])
    t = np.concatenate([c['t'] for c in cols])
    xyz = np.column_stack([np.concatenate([c[k] for c in cols])
                           for k in ('delta', 'delta_dot', 'mesh_force')])
    return t, xyz


def _assert_poincare_equal(run: Run, t_from: float = 0.0, t_to: float = math.inf) -> None:
    t, xyz = _poincare(run)
    keep = (t >= t_from) & (t < t_to)
    te = run.ref.cat('poincare', 't')
    keep_e = (te >= t_from) & (te < t_to)
    np.testing.assert_array_equal(t[keep], te[keep_e])          # exact float64 times
    np.testing.assert_array_equal(xyz[keep, 0], run.ref.cat('poincare', 'delta')[keep_e])
    np.testing.assert_array_equal(xyz[keep, 1], run.ref.cat('poincare', 'delta_dot')[keep_e])
    np.testing.assert_array_equal(xyz[keep, 2], run.ref.cat('poincare', 'mesh_force')[keep_e])


def test_poincare_and_events_equal_direct_simulation(run):
    # A paced segment of its own: segments at real_time_factor 0 or diverging lose events.
    t0 = run.t
    run.run_to(t0 + 0.1)
    _assert_poincare_equal(run, t0)
    _assert_events_equal(run, t0)
    assert _segment_events(run, t0), 'the default parameters give impacts in 0.1 s'


def _events(run: Run):
    """(chunk stamp, kind name, channel name, t, velocity, position, delta) per event."""
    out = []
    for msg in run.h.messages('events'):
        assert msg.header.frame_id == contract.FRAME_GEAR_PAIR
        stamp, c = _columns(msg)
        assert np.all(c['t'] >= stamp * 1e-9 - 1e-9)       # in the chunk the stamp starts
        for i in range(len(c['t'])):
            if int(c['kind'][i]) in TACHO_KINDS:     # the node's own pulses (test_sim_node_nvh)
                continue
            out.append((stamp, KIND_NAMES[int(c['kind'][i])],
                        CHANNEL_NAMES[int(c['channel'][i])], float(c['t'][i]),
                        float(c['velocity'][i]), float(c['position'][i]),
                        float(c['delta'][i])))
    return out


def _assert_events_equal(run: Run, t_from: float = 0.0, t_to: float = math.inf) -> None:
    """Events streamed with t_from <= t < t_to equal the reference's, one by one."""
    got = [g for g in _events(run) if t_from <= g[3] < t_to]
    ev = [e for e in run.ref.events if len(e)]
    t = np.concatenate([e.t for e in ev])
    inside = (t >= t_from) & (t < t_to)
    order = np.flatnonzero(inside)[np.argsort(t[inside], kind='stable')]
    kind = np.concatenate([e.kind for e in ev])[order]
    channel = np.concatenate([e.channel for e in ev])[order]
    vel = np.concatenate([e.velocity for e in ev])[order]
    pos = np.concatenate([e.position for e in ev])[order]
    t = t[order]
    assert len(got) == len(t)
    for i, g in enumerate(got):
        assert g[1] == KIND_NAMES[int(kind[i])] and g[2] == CHANNEL_NAMES[int(channel[i])]
        assert (g[3], g[4], g[5]) == (t[i], vel[i], pos[i])
        if channel[i] == 0:
            assert g[6] == pos[i]


def test_omega_h_and_load_change_the_stream_as_the_model_predicts(run):
    run.streamed()                  # samples before the change to compare the jump with
    n_p = len(run.h.received['poincare'])
    t0 = run.t
    run.run_to(t0 + 0.15, omega_h=1.3, f_m=0.15)
    assert_blocks_equal_reference(run)          # exactly the model with the change applied
    t, xyz = _poincare(run, n_p)
    w_n = run.ref.sim.derived.omega_n
    period = 2 * math.pi / (1.3 * w_n)
    t = t[t >= t0 + 2 * period]
    np.testing.assert_allclose(np.diff(t), period, rtol=0, atol=2e-9)
    # Heavier load: the mean mesh force over whole periods follows f_m.
    _, _, _, _, e, _ = blocks(run)
    late = e[-int(0.05 * SAMPLE_RATE):]
    d = run.ref.sim.derived
    f_static = 0.15 * d.force_unit_mesh / d.a[5]
    assert abs(late.mean() - f_static) < 0.1 * f_static
    # The change took effect at a step boundary, without a jump: no sample-to-sample step
    # near the change bigger than the largest elsewhere.
    tt, p, *_ = blocks(run)
    i = int(np.searchsorted(tt, round(t0 * 1e9)))
    jump = np.abs(np.diff(p[i - 3:i + 3, 0])).max()
    assert jump <= 2 * np.abs(np.diff(p[i - 300:i - 3, 0])).max()
    run.run_to(run.t + 0.05, omega_h=1.0, f_m=0.1)
    assert_blocks_equal_reference(run)
    _assert_poincare_equal(run, t0)
    _assert_events_equal(run, t0)


def test_as_fast_as_possible_blocks_are_lossless(run):
    t0 = run.t
    n_blocks = len(run.h.received['samples'])
    run.run_to(t0 + 0.5, rtf=0.0, lossless=False)
    assert_blocks_equal_reference(run)
    assert len(run.h.received['samples']) > n_blocks
    assert run.wait(lambda: _segment_events(run, t0), HANG_TIMEOUT)
    # Events still flow at full speed (reliable, but the writer's history may drop some):
    # every one received in the segment is one of the reference's.
    ref = {(round(t * 1e9), KIND_NAMES[int(k)])
           for ev in run.ref.events for t, k in zip(ev.t, ev.kind) if t >= t0}
    got = [(round(e[3] * 1e9), e[1]) for e in _segment_events(run, t0)]
    assert got and set(got) <= ref, (len(got), len(ref))


BAD = [
    ('omega_h', 'fast', 'type'),
    ('omega_h', 50.0, 'range'),
    ('omega_h', -1.0, 'range'),
    ('omega_h', float('nan'), None),
    ('omega_h', float('inf'), None),
    ('f_m', float('-inf'), None),
    ('lambda_e', 200.0, 'range'),
    ('epsilon', 1.0, 'range'),          # declared [0, 0.99]: describe tells the truth
    ('steps_per_period', 2.5, 'type'),
    ('steps_per_period', 4, None),
    ('half_backlash', -1e-6, None),
    ('bearing_half_clearance', [1e-5, 1e-5, 1e-5], '6'),
    ('bearing_half_clearance', [1e-5] * 5 + [float('nan')], 'finite'),
    ('bearing_damping_ratios', [0.1] * 5, '6'),
    ('mesh_stiffness', 2.0e9, 'read-only'),
    ('force_sign', 'printed', 'read-only'),
    ('divergence_limit', 5e3, 'read-only'),
    ('live_rate', 2.0e6, 'range'),
    ('live_rate', 300.0, 'integer'),    # 51200 / 300: not an integer decimation
    ('sample_rate', 48000.0, 'power-of-two'),
    ('daq_rate', 25600.0, 'read-only'),
    ('pinion_torque', 1.0e6, 'range'),
    ('real_time_factor', -1.0, 'range'),
    ('sample_rate', 0.0, 'range'),
    ('half_backlash', 5e-2, 'range'),   # any in-range backlash is accepted now
    ('paused', 'no', 'type'),
]


def test_bad_values_rejected_and_stream_continues(run):
    t_start = run.t
    # Keep streaming while the bad values arrive.
    run.h.set_ok(real_time_factor=PACED_RTF, stop_time=t_start + 0.4, paused=False)
    before = run.h.get([name for name, _, _ in BAD])
    for name, value, hint in BAD:
        (result,) = run.h.set(**{name: value})
        assert not result.successful, (name, value)
        assert result.reason, (name, value)
        if hint:
            assert hint.lower() in result.reason.lower(), (name, value, result.reason)
    (result,) = run.h.set(omega_h=raw_param('omega_h', ParameterType.PARAMETER_NOT_SET))
    assert not result.successful
    assert run.h.get([name for name, _, _ in BAD]) == before       # nothing changed
    run.ref.advance_to(t_start + 0.4)
    run.t = t_start + 0.4
    n_expected = sum(len(s) for s in run.ref.samples)
    assert run.wait(lambda: run.n_samples() >= n_expected, HANG_TIMEOUT)
    run.settle(t_start)
    assert_blocks_equal_reference(run)              # no gap, simulation untouched
    _assert_events_equal(run, t_start)


def test_pinion_torque_and_f_m_stay_consistent(run):
    """Setting either sets the other (both read back); an atomic request setting both
    inconsistently is rejected and changes nothing."""
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter
    d = run.ref.sim.derived
    per_f_m = d.force_unit_mesh * run.params.pinion_base_radius      # N m per unit of f_m
    got = run.h.get(['f_m', 'pinion_torque'])
    assert got['pinion_torque'] == pytest.approx(got['f_m'] * per_f_m, rel=1e-12)
    run.h.set_ok(f_m=0.12)
    got = run.h.get(['f_m', 'pinion_torque'])
    assert got['f_m'] == 0.12
    assert got['pinion_torque'] == pytest.approx(0.12 * per_f_m, rel=1e-12)
    run.h.set_ok(pinion_torque=40.0)
    got = run.h.get(['f_m', 'pinion_torque'])
    assert got['pinion_torque'] == 40.0
    assert got['f_m'] == pytest.approx(40.0 / per_f_m, rel=1e-12)
    atomic = run.h.node.create_client(SetParametersAtomically,
                                      contract.NODE + '/set_parameters_atomically')
    assert atomic.wait_for_service(timeout_sec=HANG_TIMEOUT)

    def both(f_m, torque):
        req = SetParametersAtomically.Request(parameters=[
            Parameter('f_m', value=f_m).to_parameter_msg(),
            Parameter('pinion_torque', value=torque).to_parameter_msg()])
        return run.h.call(atomic, req).result

    bad = both(0.1, 99.0)
    assert not bad.successful and 'disagree' in bad.reason, bad.reason
    assert run.h.get(['f_m', 'pinion_torque']) == got               # nothing changed
    assert both(0.1, 0.1 * per_f_m).successful
    got = run.h.get(['f_m', 'pinion_torque'])
    assert got['f_m'] == 0.1 and got['pinion_torque'] == 0.1 * per_f_m
    # the model runs with the load it reports (the reference has f_m = 0.1 throughout)
    run.run_to(run.t + 0.02)
    assert_blocks_equal_reference(run)


def test_every_topic_reaches_reliable_and_best_effort_subscribers(run):
    """REP 2003: every publisher is reliable; a best-effort subscriber matches it too, and
    the reliable (default QoS) subscriber got every message the node reports sending."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    be = Harness('gear_dyn_best_effort')
    try:
        for key, (topic, type_name, _) in contract.TOPICS.items():
            be._subs.append(be.node.create_subscription(
                sim_message_class(type_name), contract.resolve(topic),
                be._callback(key + '_be'), QoSProfile(
                    depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True))
            be.received[key + '_be'] = []
            be.arrival[key + '_be'] = []
        # Matched with every publisher before the segment starts (counts, not a delay).
        assert be.spin_until(lambda: all(sub.get_publisher_count() >= 1 for sub in be._subs),
                             HANG_TIMEOUT)
        n_diag = len(run.h.received['diagnostics'])
        t0 = run.t
        run.h.set_ok(real_time_factor=SEGMENT_RTF, stop_time=run.t + 0.6, paused=False)
        run.ref.advance_to(run.t + 0.6)
        run.t += 0.6
        end = time.monotonic() + HANG_TIMEOUT
        while time.monotonic() < end and not all(
                be.received[k + '_be'] for k in contract.TOPICS):
            be.spin_for(0.1)
            run.h.spin_for(0.1)
        for key in contract.TOPICS:
            assert be.received[key + '_be'], f'best effort got nothing on {key}'
            assert run.h.received[key], f'reliable got nothing on {key}'
        run.settle(t0)
        # The report that says the node holds at the segment's end was sent after its last
        # data: its totals are final.
        totals = run.h.wait_held(run.t, n_diag)
        keys = [k for k in contract.TOPICS if k not in ('diagnostics', 'clock')]
        # The totals may count messages still in flight on other topics (no order across
        # topics): wait for them, then the counts must be equal.
        run.h.spin_until(lambda: all(len(run.h.received[k]) >= int(totals[f'messages_{k}'])
                                     for k in keys), HANG_TIMEOUT)
        for key in keys:
            assert int(totals[f'messages_{key}']) == len(run.h.received[key]), key
        assert_blocks_equal_reference(run)
    finally:
        be.destroy()


def _segment_events(run: Run, t_from: float):
    return [e for e in _events(run) if e[3] >= t_from]


PAPER_CASES = [  # (omega_h, lambda_e, impacts expected)
    (1.4, 0.3, True),
    (1.8, 0.3, True),
    (1.8, 0.05, False),
    (1.4, 0.05, None),      # grazes contact loss: report what the model gives
]


def test_impacts_at_the_papers_light_and_heavy_load(run, capsys):
    t0 = run.t
    report = []
    for omega_h, lam, impacts in PAPER_CASES:
        run.run_to(run.t + 0.1, omega_h=omega_h, f_m=0.1, lambda_e=lam)
        measured = run.t
        run.run_to(run.t + 0.1)
        events = _segment_events(run, measured)
        kinds = {}
        for e in events:
            kinds[e[1]] = kinds.get(e[1], 0) + 1
        report.append((omega_h, lam, kinds))
        # The node's events of the measured 0.1 s are the model's, one by one.
        _assert_events_equal(run, measured, run.t)
        if impacts is True:
            assert kinds.get('drive_impact', 0) > 0, (omega_h, lam, kinds)
            assert all(e[4] > 0 for e in events if e[1] == 'drive_impact')
        elif impacts is False:
            assert not kinds, (omega_h, lam, kinds)
        else:   # grazing: whatever the model gives, but teeth never reach the back side
            assert not {'back_impact', 'back_release'} & set(kinds), (omega_h, lam, kinds)
    _assert_events_equal(run, t0)
    _assert_poincare_equal(run, t0)
    assert_blocks_equal_reference(run)
    with capsys.disabled():
        for omega_h, lam, kinds in report:
            print(f'\n  events in 0.1 s at omega_h={omega_h} f_m=0.1 lambda={lam}: {kinds}')
    run.run_to(run.t + 0.02, omega_h=1.0, lambda_e=0.3)


def _levels(msg):
    return {st.name: (ord(st.level) if isinstance(st.level, bytes) else st.level,
                      st.message, {kv.key: kv.value for kv in st.values})
            for st in msg.status}


def _diagnostic_levels(run: Run, start: int):
    return [_levels(msg) for msg in run.h.messages('diagnostics', start)]


def test_divergence_is_reported_reset_and_streaming_continues(run):
    n_diag = len(run.h.received['diagnostics'])
    diverging = dict(zeta=0.0, bearing_damping_ratio=0.0, epsilon=0.95, omega_h=2.0,
                     lambda_e=10.0)
    # (The diverging state crosses every clearance: ~10^5 events per second, more than a
    # Python subscriber drains, so events are compared only after the recovery.)
    run.run_to(run.t + 0.2, rtf=0.5, lossless=False, **diverging)
    assert run.ref.divergences > 0, 'the chosen parameter set must diverge'
    t0 = run.t
    run.run_to(run.t + 0.1, zeta=0.08, bearing_damping_ratio=FILE_DAMPING, epsilon=0.2,
               omega_h=1.0, lambda_e=0.3)
    assert_blocks_equal_reference(run)      # gap-free, and reset exactly like the model's
    _assert_events_equal(run, t0)
    _, p, v, a, _, _ = blocks(run)
    assert np.isfinite(p).all() and np.isfinite(v).all() and np.isfinite(a).all()
    limit = node_parameters.NodeSettings().divergence_limit * run.params.characteristic_length
    assert np.abs(p).max() <= 1.5 * limit
    run.h.spin_until(lambda: any(
        d[f'{contract.NODE_NAME}: dynamics'][0] == 2 for d in _diagnostic_levels(run, n_diag)),
        HANG_TIMEOUT)
    levels = _diagnostic_levels(run, n_diag)
    dyn = [d[f'{contract.NODE_NAME}: dynamics'] for d in levels]
    assert any(lvl == 2 and 'divergence' in message for lvl, message, _ in dyn), dyn
    log = run.proc.log()
    assert 'numerical divergence' in log and "'epsilon': 0.95" in log, log[-2000:]
    # Back to the paper's parameters: healthy again (the reference kept in lockstep, so that
    # the tests after this one compare as before).
    start, stop = run.t, run.t + 2.5
    n_diag = len(run.h.received['diagnostics'])
    run.n_diag = n_diag
    run.h.set_ok(real_time_factor=1.0, stop_time=stop)

    def late():
        """Reports stamped 1.5 s or more into the healthy stretch (sim-clock stamps): at real
        time a 1 s window spans about 1 s of simulation (less when the node falls behind),
        so the first one's lies past the recovery's transient, however slow the machine."""
        return [m for m in run.h.messages('diagnostics', n_diag)
                if stamp_ns(m.header.stamp) >= round((start + 1.5) * 1e9)]
    assert run.h.spin_until(lambda: late(), HANG_TIMEOUT)
    last = _levels(late()[0])[f'{contract.NODE_NAME}: dynamics']
    run.ref.advance_to(stop)
    run.t = stop
    n_expected = sum(len(s) for s in run.ref.samples)
    assert run.wait(lambda: run.n_samples() >= n_expected, HANG_TIMEOUT)
    run.drain()         # at real time, ~22 000 points and events per second: some are lost
    assert_blocks_equal_reference(run)
    assert last[0] == 0, last
    assert last[2]['regime'] == 'single-sided impact'
