"""Issue 11 over DDS: a scenario given with -p scenario:=..., shaft JointState, tacho pulses,
ground truth in /diagnostics and the MCAP, with the installed ``sim`` executable.

One module fixture runs the whole session (the tests are shuffled; they only read what it
collected): start paused with a scenario, run to mid-ramp and hold, run past its end and hold,
refuse a bad scenario live, start another one live, then stop and read the recording back
with the independent ``mcap`` reader.  The reference is the offline driver
(``scenario_run.run_scenario``) on a direct Simulator at the block rate.
"""

from __future__ import annotations

import json
import math
import subprocess
import time

from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.model.shafts import GEAR_TACHO, PINION_TACHO
from gear_dyn_ros.recording import cloud_decode
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.scenario.format import Scenario
from gear_dyn_ros.scenario.offline import run_scenario
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterEvent
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from sim_harness import (fast_node, Harness, NODE, run_sim, SIM_EXE, SimProcess, signal,
                         spin_to, stamp_ns, START_TIMEOUT)

SCENARIO = """\
name: test_ramp
description: ramp with a step between two update points
duration: 0.3
update_interval: 0.01
initial: {omega_h: 0.8}
timeline:
  omega_h:
    - {t: 0.05, ramp_to: 1.2, over: 0.2}
    - {t: 0.275, set: 1.0}
"""
BAD = """\
name: bad
duration: 1.0
timeline:
  omega_h:
    - {t: 0.1, set: 1.1}
  omega_x: []
"""
LIVE = """\
name: live
duration: 0.02
initial: {omega_h: 1.3}
"""
MID, END, LIVE_STOP = 0.15, 0.35, 0.4
BLOCK_RATE = 51200.0
TEETH = {PINION_TACHO: 8, GEAR_TACHO: 41}


def _wait_holding(h: Harness, stop: float, timeout: float = 300.0) -> None:
    """Until a /diagnostics message stamped at stop_time says the node holds."""
    def held() -> bool:
        for msg in h.messages('diagnostics'):
            if stamp_ns(msg.header.stamp) >= round(stop * 1e9) and any(
                    s.message == 'holding at stop_time' for s in msg.status):
                return True
        return False
    assert h.spin_until(held, timeout), 'node did not reach stop_time'


def _ground_truth(msg) -> dict:
    for s in msg.status:
        if s.name == 'gear_dyn: ground truth':
            return {'message': s.message, 'level': s.level,
                    **{kv.key: kv.value for kv in s.values}}
    raise AssertionError('no ground truth status')


class Session:
    def __init__(self, tmp) -> None:
        self.tmp = tmp
        self.path = tmp / 'ramp.yaml'
        self.path.write_text(SCENARIO)
        (tmp / 'bad.yaml').write_text(BAD)
        (tmp / 'live.yaml').write_text(LIVE)
        self.mcap = tmp / 'run.mcap'
        rclpy.init()
        self.h = Harness('gear_dyn_nvh_test')
        self.events = []
        self.event_sub = self.h.node.create_subscription(
            ParameterEvent, '/parameter_events', self.events.append,
            QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
        self.proc = None
        try:
            self.proc = SimProcess(
                ['-p', f'scenario:={self.path}', '-p', 'paused:=true',
                 '-p', 'real_time_factor:=0.0', '-p', f'stop_time:={MID}',
                 '-p', 'status_period:=0.0', '-p', f'record_path:={self.mcap}'], tmp / 'node')
            self.h.wait_ready()
            self._wait_parameter_events_flow()
            self.start_omega_h = self.h.get(['omega_h'])['omega_h']
            self.h.set_ok(paused=False)
            _wait_holding(self.h, MID)
            self._one_more_diagnostics()        # one more diagnostics message while holding
            self.mid = [_ground_truth(m) for m in self.h.messages('diagnostics')
                        if stamp_ns(m.header.stamp) >= round(MID * 1e9)]
            self.h.set_ok(stop_time=END)
            _wait_holding(self.h, END)
            self._one_more_diagnostics()
            n_diag = len(self.h.messages('diagnostics'))
            self.end = [_ground_truth(m) for m in self.h.messages('diagnostics')
                        if stamp_ns(m.header.stamp) >= round(END * 1e9)]
            self.end_omega_h = self.h.get(['omega_h'])['omega_h']
            self.bad = self.h.set(scenario=str(tmp / 'bad.yaml'))[0]
            self.after_bad = self.h.get(['omega_h', 'scenario'])
            self.live = self.h.set(scenario=str(tmp / 'live.yaml'))[0]
            self.h.set_ok(stop_time=LIVE_STOP)
            _wait_holding(self.h, LIVE_STOP)
            self._one_more_diagnostics()
            self.live_omega_h = self.h.get(['omega_h'])['omega_h']
            self.live_truth = [_ground_truth(m) for m in self.h.messages('diagnostics', n_diag)
                               if stamp_ns(m.header.stamp) >= round(LIVE_STOP * 1e9)]
            self.code = self.proc.stop(signal.SIGINT)
            self.log = self.proc.log()
        finally:
            if self.proc is not None:
                self.proc.close()       # a start or a step that failed: the kit stops it
            self.h.destroy()
            rclpy.shutdown()
        self.reference()

    def _wait_parameter_events_flow(self) -> None:
        """At real_time_factor 0 the first scripted change is published milliseconds after the
        unpause, so /parameter_events must already flow from the node to this test's reader:
        the node holds paused at t = 0 until it does.  First this reader is matched with every
        publisher the graph shows on the topic, the node's among them (counts, not a delay);
        then the node's writer is shown to have matched this reader in turn: a change of the
        node's own (``paused`` set again, which changes nothing) whose event arrives here.  A
        probe published before that match is lost, so it is sent again until one arrives.
        The events from the probe on are the run's: ``first_event`` marks where they start."""
        node, topic = self.h.node, '/parameter_events'

        def matched() -> bool:
            infos = node.get_publishers_info_by_topic(topic)
            return (any(i.node_name == NODE.lstrip('/') for i in infos)
                    and self.event_sub.get_publisher_count() >= len(infos))
        assert self.h.spin_until(matched, START_TIMEOUT), 'node /parameter_events not matched'

        def probed() -> bool:
            return any(ev.node == NODE and any(p.name == 'paused' for p in ev.changed_parameters)
                       for ev in self.events)
        deadline = time.monotonic() + START_TIMEOUT
        while not probed():
            assert time.monotonic() < deadline, 'no /parameter_events from the node arrived'
            self.h.set_ok(paused=True)
            self.h.spin_until(probed, 2.0)
        # What came before (the start-up declarations and the scenario's values at t = 0,
        # received or not depending on how early this reader matched) is not a scripted change.
        self.first_event = len(self.events)

    def _one_more_diagnostics(self) -> None:
        """Until the next /diagnostics message (1 Hz of wall time) has arrived."""
        n = len(self.h.received['diagnostics'])
        assert self.h.spin_until(lambda: len(self.h.received['diagnostics']) > n, 300.0)

    def reference(self) -> None:
        sc = Scenario.from_text(SCENARIO, source=str(self.path))
        self.scenario = sc
        sim = Simulator(sc.start_params(), sample_rate=BLOCK_RATE)
        self.run = run_scenario(sc, sim=sim)
        tail = sim.advance(END - sim.t)
        self.ref_t = np.concatenate([self.run.t, tail.samples.t])
        self.ref_raw = np.concatenate([self.run.raw, tail.samples.raw])
        self.ref_delta = np.concatenate([c.samples.delta for c in self.run.chunks]
                                        + [tail.samples.delta])
        parts = [c.samples for c in self.run.chunks] + [tail.samples]
        if hasattr(tail.samples, 'phi_total'):      # the model's mesh counter: 2 pi m + phi
            self.ref_phi_total = np.concatenate([p.phi_total for p in parts])
        else:                                       # exact while a sample step is below pi
            self.ref_phi_total = np.unwrap(np.concatenate([p.phi for p in parts]))
        self.omega_n = sim.derived.omega_n


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    return Session(tmp_path_factory.mktemp('nvh'))


def _clouds(session, key):
    return [cloud_decode.decode(b) for b in session.h.received[key]]


def _columns(session, key, name):
    return np.concatenate([c.column(name) for c in _clouds(session, key)])


def _boundaries(session) -> np.ndarray:
    """Every time the scripted omega_h slope or value may change (grid and the step)."""
    return np.concatenate([np.arange(0.0, 0.3 + 1e-9, 0.01), [0.275]])


def _held(session, t: float) -> float:
    """omega_h held at t: its value at the last boundary before (sample and hold)."""
    b = _boundaries(session)
    return session.scenario.values_at(float(b[b <= t].max()))['omega_h']


def test_scenario_starts_the_node_at_its_initial_values_and_runs_it_bit_for_bit(session):
    assert session.start_omega_h == 0.8
    t = _columns(session, 'samples', 't')
    delta = _columns(session, 'samples', 'delta')
    n = session.ref_t.size
    assert t.size >= n, (t.size, n)
    # the blocks equal the offline driver's run at the same rate bit for bit
    assert np.array_equal(t[:n], session.ref_t)
    assert np.array_equal(delta[:n], session.ref_delta)
    assert session.end_omega_h == 1.0


def test_every_scripted_change_reaches_parameter_events_dds_and_mcap(session):
    want = [ch['omega_h'] for t0, ch in session.run.applied if t0 > 0 and 'omega_h' in ch]
    assert len(want) >= 20
    got = []
    for ev in session.events[session.first_event:]:
        if ev.node != '/gear_dyn':
            continue
        for p in ev.changed_parameters:
            if p.name == 'omega_h':
                got.append(p.value.double_value)
    assert got[:len(want)] == want
    with RunReader(str(session.mcap)) as run:
        changes = [(t, c['omega_h']) for t, c in run.parameter_changes() if 'omega_h' in c]
    slow = Simulator(GearParams(omega_h=0.8))
    step = slow.step / slow.derived.omega_n                  # the longest RK4 step here [s]
    times = [t0 for t0, ch in session.run.applied if t0 > 0 and 'omega_h' in ch]
    assert [v for _, v in changes[:len(want)]] == want
    for (t, _), t0 in zip(changes, times):
        assert t0 - 1e-9 <= t < t0 + step, (t, t0)           # at the first step at or after


def test_joint_states_are_the_shaft_angles_of_the_direct_run(session):
    msgs = session.h.messages('joint_states')
    assert len(msgs) >= int(END * 400) - 1
    ref_t, phi_total = session.ref_t, session.ref_phi_total
    checked = 0
    for m in msgs:
        assert list(m.name) == ['pinion', 'gear'] and len(m.effort) == 0
        t = stamp_ns(m.header.stamp) * 1e-9
        assert abs(t * 400 - round(t * 400)) < 1e-6         # on the live grid
        i = int(round(t * BLOCK_RATE))
        if i >= ref_t.size:
            continue
        assert abs(ref_t[i] - t) < 1e-9
        assert m.position[0] == pytest.approx(phi_total[i] / 8, abs=1e-9)
        assert m.position[1] == pytest.approx(phi_total[i] / 41, abs=1e-9)
        if np.min(np.abs(_boundaries(session) - t)) > 1e-4:
            w = _held(session, t) * session.omega_n
            assert m.velocity[0] == pytest.approx(w / 8, rel=1e-14)
            assert m.velocity[1] == pytest.approx(w / 41, rel=1e-14)
        checked += 1
    assert checked >= int(END * 400) - 2


def test_tacho_pulses_sit_at_the_exact_revolution_times(session):
    kind = _columns(session, 'events', 'kind').astype(int)
    t = _columns(session, 'events', 't')
    pos = _columns(session, 'events', 'position')
    vel = _columns(session, 'events', 'velocity')
    ref_t, phi = session.ref_t, session.ref_phi_total
    bounds = _boundaries(session)
    for code, z in TEETH.items():
        sel = kind == code
        k = np.rint(pos[sel] / (2 * math.pi)).astype(int)
        n_rev = int(math.floor(phi[-1] / (2 * math.pi * z)))
        assert n_rev > 10
        assert np.array_equal(k[:n_rev], np.arange(1, n_rev + 1))
        assert np.allclose(pos[sel], 2 * math.pi * k, rtol=0, atol=1e-12)
        tk = t[sel][:n_rev]
        target = 2 * math.pi * z * np.arange(1, n_rev + 1)
        i = np.searchsorted(phi, target) - 1          # phi[i] < target <= phi[i + 1]
        frac = (target - phi[i]) / (phi[i + 1] - phi[i])
        ref = ref_t[i] + frac * (ref_t[i + 1] - ref_t[i])
        clean = np.array([np.all((bounds < ref_t[j] - 1e-5) | (bounds > ref_t[j + 1] + 1e-5))
                          for j in i])
        assert clean.sum() > 0.5 * n_rev
        assert np.max(np.abs(tk[clean] - ref[clean])) < 1e-9
        # near a slope change the linear interpolation of the reference is off, not the pulse
        assert np.max(np.abs(tk - ref)) < 1.0 / BLOCK_RATE
        w = np.array([_held(session, x) for x in tk[clean]])
        assert np.allclose(vel[sel][:n_rev][clean], w * session.omega_n / z, rtol=1e-14)


def test_ground_truth_in_diagnostics(session):
    assert session.mid and session.end
    mid = session.mid[-1]
    assert mid['active_faults'] == 'none' and mid['message'].endswith('faults: none')
    assert mid['scenario'] == 'test_ramp' and mid['scenario_state'] == 'running'
    assert mid['scenario_file'] == str(session.path)
    assert 'line 8: ramp_to 1.2' in mid['step_omega_h']
    assert float(mid['scenario_time_s']) == pytest.approx(MID, abs=1e-4)
    end = session.end[-1]
    assert end['scenario_state'].startswith('ended') and float(end['scripted_omega_h']) == 1.0
    assert int(end['scripted_changes_applied']) >= 20
    assert end['scripted_changes_rejected'] == '0'


def test_bad_scenario_set_live_is_refused_and_a_good_one_starts_now(session):
    assert not session.bad.successful
    assert f'{session.tmp / "bad.yaml"}:6:' in session.bad.reason
    assert 'omega_x' in session.bad.reason
    assert session.after_bad == {'omega_h': 1.0, 'scenario': str(session.path)}
    assert session.live.successful, session.live.reason
    assert session.live_omega_h == 1.3
    live = session.live_truth[-1]
    assert live['scenario'] == 'live'
    assert float(live['scenario_started_at_s']) == pytest.approx(END, abs=1e-4)
    assert session.code == 0, session.log[-2000:]


def test_ground_truth_metadata_in_the_recording(session):
    from mcap.reader import make_reader
    with open(session.mcap, 'rb') as f:
        records = [m for m in make_reader(f).iter_metadata()
                   if m.name == 'gear_dyn_ground_truth']
    assert len(records) == 2                    # at the start, and when live.yaml started
    first, second = (dict(r.metadata) for r in records)
    assert first['scenario_text'] == SCENARIO and first['scenario_name'] == 'test_ramp'
    assert first['scenario_path'] == str(session.path)
    assert json.loads(first['scripted']) == ['omega_h']
    from gear_dyn_ros.ros.node.scenario_driver import fault_names
    assert json.loads(first['faults']) == {n: getattr(GearParams(), n) for n in fault_names()}
    assert second['scenario_text'] == LIVE
    assert float(second['scenario_started_at_s']) == pytest.approx(END, abs=1e-4)


def test_bad_scenario_at_startup_exits_2_naming_the_line(tmp_path, gear_dyn_domain):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(BAD)
    out = run_sim(gear_dyn_domain, '-p', f'scenario:={bad}', timeout=300)
    assert out.returncode == 2, out.stdout + out.stderr
    assert f'{bad}:6: unknown parameter' in out.stderr


def test_a_shipped_scenario_resolves_by_name(gear_dyn_domain):
    out = run_sim(gear_dyn_domain, '-p', 'scenario:=no_such_scenario', timeout=300)
    assert out.returncode == 2 and 'run_up.yaml' in out.stderr, out.stderr


def test_analyze_tracks_orders_on_the_recorded_shaft_angles(session, tmp_path):
    from gear_dyn_ros.analysis.nvh import report as nvh_report
    rec = nvh_report.from_recording(str(session.mcap))
    assert rec.angle_source.startswith('~/joint_states + pinion_tacho pulses')
    n = min(rec.t.size, session.ref_t.size)
    assert np.array_equal(rec.t[:n], session.ref_t[:n])
    # the exact recorded angles carried by the recorded omega_h history: the direct run's
    # shaft angles to the ns rounding of the stamps (measured: 4.6e-7 rad of mesh phase)
    assert np.max(np.abs(rec.gear_angle[:n] - session.ref_phi_total[:n] / 41)) < 1e-7
    assert np.max(np.abs(rec.pinion_angle[:n] - session.ref_phi_total[:n] / 8)) < 5e-7
    # omega_h from /parameter_events, as held
    w = np.array([_held(session, x) for x in rec.t[:n:613]])
    assert np.array_equal(rec.omega_h[:n:613], w)
    # a compact recording has the tacho pulses only: the same angles from them
    with RunReader(str(session.mcap)) as run:
        events = run.events()
        changes = [(t, c['omega_h']) for t, c in run.parameter_changes() if 'omega_h' in c]
    kt, kphi, how = nvh_report._knots(None, events)
    assert how == 'pinion_tacho pulses + gear_tacho pulses'
    t = session.ref_t[session.ref_t >= kt[0]]
    phi = nvh_report.phase_at(t, kt, kphi, np.array([c[0] for c in changes]),
                              np.array([c[1] for c in changes]), 0.8, session.omega_n)
    assert np.max(np.abs(phi - session.ref_phi_total[-t.size:])) < 1e-4
    out = subprocess.run([str(SIM_EXE.parent / 'analyze'), str(session.mcap), '--nvh-only',
                          '--out', str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / 'run_analysis.json').read_text())
    nvh = report['nvh']
    assert nvh['shafts']['pinion']['revolutions'] >= 100
    names = {'rms', 'crest_factor', 'kurtosis', 'fm0', 'fm4', 'na4', 'm6a',
             'sideband_level_factor'}
    assert set(nvh['shafts']['gear']['indicators']) >= names
    assert nvh['run_up'] is not None and (tmp_path / nvh['run_up']['campbell_png']).exists()


def test_a_shipped_scenario_runs_by_name(gear_dyn_sim):
    sim = gear_dyn_sim({'paused': True}, scenario='run_up.yaml')     # returns once it is up
    log = sim.log()
    code = sim.stop(signal.SIGINT)
    assert 'share/gear_dyn_ros/config/scenarios/run_up.yaml (run_up, 4.4 s) scripts omega_h' \
        in log, log
    assert 'omega_h 0.2,' in log and code == 0      # started at the scenario's initial value


STEPS = """\
name: steps
duration: 0.2
update_interval: 0.01
timeline:
  omega_h:
    - {t: 0.05, set: 1.1}
    - {t: 0.1, set: 1.2}
"""


def test_a_users_change_to_a_scripted_parameter_holds_until_the_scenario_changes_it(tmp_path):
    """In-process node (same router as over DDS): the scenario wins at its next change."""
    from rclpy.parameter import Parameter
    path = tmp_path / 'steps.yaml'
    path.write_text(STEPS)
    rclpy.init()
    node = fast_node(scenario=str(path), stop_time=0.07)
    seen = []

    def run_to(stop):
        node.set_parameters([Parameter('stop_time', value=stop)])
        spin_to(node, stop)
        seen.append(node.get_parameter('omega_h').value)
    try:
        run_to(0.07)
        assert node.set_parameters([Parameter('omega_h', value=0.9)])[0].successful
        run_to(0.095)
        run_to(0.12)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    assert seen == [1.1, 0.9, 1.2]


def test_a_compact_recording_gives_orders_from_the_daq_and_the_tacho(tmp_path):
    """No ~/samples, no ~/joint_states: the DAQ channel on the tacho pulses' angle."""
    from gear_dyn_ros.analysis.nvh import report as nvh_report
    path = tmp_path / 'compact.mcap'
    rclpy.init()
    # the DAQ channels as the bodies' accelerations (the housing path off, no noise floor):
    # what this test compares with the direct run's raw samples
    node = fast_node(stop_time=0.3, housing_transfer=False, accel_noise_density=0.0,
                     record_topics='compact', record_path=str(path))
    try:
        spin_to(node, 0.3)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    rec = nvh_report.from_recording(str(path))
    assert 'daq' in rec.signal_name and rec.angle_source.startswith('pinion_tacho pulses')
    got = nvh_report.nvh_analysis(rec)['shafts']
    want = nvh_report.nvh_analysis(nvh_report.simulate(GearParams(), 0.3))['shafts']
    for shaft in ('pinion', 'gear'):
        g, w = got[shaft]['indicators'], want[shaft]['indicators']
        # the anti-aliased DAQ channel (flat to 0.45 daq_rate) on the pulses' angle reads the
        # mesh tone of the direct run's raw samples on its exact phase
        assert g['mesh_amplitude'] == pytest.approx(w['mesh_amplitude'], rel=2e-3)
        assert g['rms'] == pytest.approx(w['rms'], rel=5e-3)


CRACK = """\
name: crack
duration: 0.1
update_interval: 0.01
initial: {pinion_fault_tooth: 3}
timeline:
  pinion_fault_severity:
    - {t: 0.02, ramp_to: 0.4, over: 0.05}
"""


def test_a_scripted_crack_is_applied_and_reported_as_ground_truth(tmp_path):
    """In-process node: the fault parameters go through the router like any other."""
    path = tmp_path / 'crack.yaml'
    path.write_text(CRACK)
    rclpy.init()
    node = fast_node(scenario=str(path), stop_time=0.08)
    try:
        spin_to(node, 0.08)
        level, message, values = node.scenario.status()
        severity = node.get_parameter('pinion_fault_severity').value
    finally:
        node.destroy_node()
        rclpy.shutdown()
    assert severity == 0.4 and node.simulator.params.pinion_fault_tooth == 3
    assert values['active_faults'] == 'pinion_fault_tooth=3 pinion_fault_severity=0.4'
    assert level == 0 and message.endswith('faults: pinion_fault_tooth=3 '
                                           'pinion_fault_severity=0.4')
