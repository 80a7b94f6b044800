"""analyze on a compact recording (record_topics compact: DAQ, events, section points only).

The installed node records 0.5 simulated s at the default (impacting, 1T) point; the
installed ``analyze`` reads it; the classification and the spectrum within the DAQ band are
compared with a direct ``Simulator`` run of the same parameters.
"""

import json
import subprocess

import numpy as np
import pytest

from gear_dyn_ros.analysis.run.analyze import analyze_direct, simulate_arrays
from gear_dyn_ros.analysis.run.compact import band_spectrum, compact_segments
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.testing import TestDomain
from sim_harness import fast_node, PREFIX, spin_to, START_TIMEOUT

STOP = 0.5                                      # simulated s
ANALYZE_EXE = PREFIX / 'lib' / 'gear_dyn_ros' / 'analyze'
FINE_RATE = 204800.0                            # the node's fine grid (4 x 51.2 kHz)
TRUE_RATE = 409600.0                            # a direct run fine enough to be the truth


@pytest.fixture(scope='module')
def compact(tmp_path_factory):
    """(file, analysis report) of a compact recording made by the installed node."""
    folder = tmp_path_factory.mktemp('compact')
    path = folder / 'run.mcap'
    with TestDomain(folder / 'gear_dyn') as domain:
        proc = domain.sim({'real_time_factor': 0.0, 'status_period': 0.0,
                           'record_topics': 'compact', 'record_path': str(path)},
                          start_timeout=START_TIMEOUT)
        proc.advance_to(STOP)                   # holds at STOP, everything up to it written
        assert proc.stop() == 0, proc.log()[-3000:]
    out = folder / 'analysis'
    res = subprocess.run([str(ANALYZE_EXE), str(path), '--out', str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads((out / 'run_analysis.json').read_text())['segments']
    assert len(report) == 1
    assert (out / 'run_segment0.png').stat().st_size > 10_000
    return path, report[0]


def test_compact_file_has_no_samples(compact):
    path, _ = compact
    with RunReader(str(path)) as run:
        assert '/gear_dyn/samples' not in run.topics
        q = run.daq()
        assert len(q) > 0.9 * STOP * 51200
        assert sorted(q.channels) == sorted(
            [f'{b}_accel_{a}' for b in ('pinion', 'gear') for a in 'xyz'] + ['mesh_force'])
        assert q.rate == pytest.approx(51200.0, rel=1e-9)


def test_same_classification_as_a_direct_run(compact):
    path, rep = compact
    seg = compact_segments(str(path))[0]
    periods = int(STOP / rep['mesh_period_s'])
    direct = analyze_direct(seg.params, periods=periods)
    c, d = rep['classification'], direct['classification']
    assert c['motion'] == d['motion'] == '1T-periodic'
    assert c['period_n'] == d['period_n'] == 1
    assert c['impact_regime'] == d['impact_regime'] == 'single-sided impact'
    assert c['consistent_with_spectrum'] is True
    # the exponent starts on the recorded trajectory (replayed, checked against the section)
    assert rep['lyapunov']['start']['replay_mismatch_b_c'] <= 1e-9
    lam, err = c['lyapunov_per_mesh_period'], c['lyapunov_stderr']
    assert lam < 0
    assert abs(lam - d['lyapunov_per_mesh_period']) <= max(0.01, 3 * (err + d['lyapunov_stderr']))
    # impact counts per mesh period agree (the window edges differ by < 1 period)
    for kind, n in rep['impacts']['per_mesh_period'].items():
        assert n == pytest.approx(direct['impacts']['per_mesh_period'][kind], abs=0.01), kind


def test_same_spectrum_within_the_daq_band(compact):
    """The DAQ mesh force's spectrum against the direct run's mesh force, bin by bin, up to
    the DAQ's flat band (0.45 x 51.2 kHz = 3.12 omega_h at the default point).

    Tolerances, as fractions of the largest line: 1e-4 against a direct run on the node's fine
    grid (what the DAQ filters: passband ripple, float32); 5e-3 against a 409.6 kHz run
    (the truth): the node point-samples the mesh force on its 204.8 kHz grid
    (daq_oversampling 4), which folds its 25th harmonic to 2.73 omega_h at -53 dB
    (docs/stream.md section 1)."""
    path, rep = compact
    seg = compact_segments(str(path))[0]
    sp = rep['spectrum']
    assert sp['band_hz'] == pytest.approx(0.45 * 51200.0)
    t0 = rep['segment']['analysed_from_s']
    top = min(4.0, sp['band_ratio'])
    ours = band_spectrum(seg.daq_t, seg.daq['mesh_force'], seg.params, t0, sp['n_periods'],
                         top)
    assert ours.ratio[-1] <= sp['band_ratio']
    for rate, tol in ((FINE_RATE, 1e-4), (TRUE_RATE, 5e-3)):
        d = simulate_arrays(seg.params, STOP, sample_rate=rate)
        ref = band_spectrum(d.t, d.mesh_force, seg.params, t0, sp['n_periods'], top)
        assert ref.ratio.shape == ours.ratio.shape
        big = ref.amplitude[1:].max()
        assert np.max(np.abs(ours.amplitude[1:] - ref.amplitude[1:])) <= tol * big, rate
    # the lines of the report: the mesh harmonics within the band, in order of size
    assert [round(ln['ratio'], 6) for ln in sp['lines'][:3]] == [1.0, 2.0, 3.0]


def test_a_live_change_is_replayed_to_the_recorded_trajectory(tmp_path):
    """Segment 2 of a compact run (omega_h 1 -> 1.6 live, chaotic after): the exponent's
    start state comes from integrating the recorded parameter history, and it lands on the
    recorded section point exactly; the class is that of a direct run at 1.6."""
    import rclpy
    from rclpy.parameter import Parameter
    from gear_dyn_ros.analysis.run.compact import analyze_compact
    path = tmp_path / 'change.mcap'
    rclpy.init()
    try:
        node = fast_node(stop_time=0.15, record_topics='compact', record_path=str(path))
        try:
            spin_to(node, 0.15)
            assert all(r.successful for r in node.set_parameters(
                [Parameter('omega_h', value=1.6), Parameter('stop_time', value=0.4)]))
            spin_to(node, 0.4)
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()
    segs = compact_segments(str(path))
    assert [s.params.omega_h for s in segs] == [1.0, 1.6]
    rep = analyze_compact(segs[1], lyapunov_periods=300)
    assert rep['lyapunov']['start']['replay_mismatch_b_c'] <= 1e-9
    assert 'replay' in rep['lyapunov']['start']['from']
    direct = analyze_direct(segs[1].params, periods=2000, lyapunov_periods=300)
    assert rep['classification']['motion'] == direct['classification']['motion'] == 'chaotic'
    assert rep['classification']['impact_regime'] == direct['classification']['impact_regime']
