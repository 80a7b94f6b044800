"""analyze's envelope analysis on a real recording: the installed node with an outer-race
defect on one bearing records the ~/daq housing channels and the shaft angles to MCAP, the
installed ``analyze`` reads it back.  It must name the faulty bearing and BPFO; the line is
checked independently on the recorded DAQ channel (scipy.signal.hilbert, numpy FFT)."""

from __future__ import annotations

import json
import subprocess

from gear_dyn_ros.model import GearParams
from gear_dyn_ros.recording.reader import RunReader
from gear_dyn_ros.testing import TestDomain
import numpy as np
import pytest
from scipy import signal

from sim_harness import PREFIX, START_TIMEOUT

STOP = 0.5
OMEGA_H = 1.0          # gear shaft 180 Hz: BPFO 646 Hz, the mesh (7.4 kHz) far above it
FAULTY = 'gear'
SEVERITY = 2000.0      # [N] peak force of the impulses
SIZE = 0.5e-3          # [m] a 0.02 in spall (the CWRU data's largest seeded defect: 0.028 in)
ANALYZE_EXE = PREFIX / 'lib' / 'gear_dyn_ros' / 'analyze'
TOPICS = 'daq,events,joint_states,clock,diagnostics,tf_static,parameter_events'


@pytest.fixture(scope='module')
def analysed(tmp_path_factory):
    folder = tmp_path_factory.mktemp('envelope')
    path = folder / 'run.mcap'
    with TestDomain(folder / 'gear_dyn') as domain:
        proc = domain.sim({'real_time_factor': 0.0, 'status_period': 0.0, 'omega_h': OMEGA_H,
                           f'{FAULTY}_bearing_outer_severity': SEVERITY,
                           f'{FAULTY}_bearing_outer_size': SIZE,
                           'record_topics': TOPICS, 'record_path': str(path)},
                          start_timeout=START_TIMEOUT)
        proc.advance_to(STOP)
        assert proc.stop() == 0, proc.log()[-3000:]
    out = folder / 'analysis'
    res = subprocess.run([str(ANALYZE_EXE), str(path), '--out', str(out), '--nvh-only'],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads((out / 'run_analysis.json').read_text())['nvh']
    return path, out, report, res.stdout


def test_analyze_names_the_bearing_and_bpfo(analysed):
    _, out, report, stdout = analysed
    assert '~/daq' in report['signal']
    env = report['envelope']
    b = env['bearings'][FAULTY]
    assert b['ground_truth'] == {'outer': SEVERITY}
    assert b['diagnosis'] == 'outer' and b['agrees']
    bpfo = GearParams().bearing(FAULTY).factors()['bpfo'] * b['shaft_hz']
    d = b['defects']['outer']
    assert d['frequency_hz'] == pytest.approx(bpfo, rel=1e-9)
    assert abs(d['harmonics'][0]['found_hz'] / bpfo - 1) <= 0.02
    assert d['harmonics'][0]['snr_db'] >= 10
    assert sum(h['snr_db'] >= 6 for h in d['harmonics'][1:]) >= 2
    assert f'{FAULTY} bearing' in stdout and 'outer defect at BPFO' in stdout
    other = 'gear' if FAULTY == 'pinion' else 'pinion'
    assert env['bearings'][other]['ground_truth'] == {}
    png = out / env['envelope_png']
    assert png.stat().st_size > 20_000


def test_bpfo_is_the_largest_envelope_line_of_the_recorded_channel(analysed):
    """Independent: the recorded DAQ channel the report chose, without the mesh lines, in its
    band, scipy's Hilbert envelope, numpy's FFT; the largest line in 0.5-5 x BPFO lies within
    2 % of BPFO."""
    path, _, report, _ = analysed
    b = report['envelope']['bearings'][FAULTY]
    with RunReader(str(path)) as run:
        daq = run.daq()
    keep = daq.t >= report['envelope']['from_s']
    x = np.asarray(daq.channels[b['channel']], float)[keep]
    fs = daq.rate
    spec = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(x.size, 1 / fs)
    lo, hi = b['band_hz']
    spec[(f < lo) | (f > hi)] = 0
    # The mesh's discrete lines, removed before the band is chosen (+-1 % of each harmonic of
    # the mesh rate, z2 = 41 times the gear shaft's measured rate).
    mesh = b['mesh_lines_removed_hz']
    assert mesh == pytest.approx(41 * report['envelope']['bearings']['gear']['shaft_hz'],
                                 rel=1e-9)
    for k in range(1, int(f[-1] / mesh) + 2):
        spec[np.abs(f - k * mesh) <= 0.01 * mesh] = 0
    e2 = np.abs(signal.hilbert(np.fft.irfft(spec, x.size))) ** 2
    ses = np.abs(np.fft.rfft(e2 - e2.mean()))
    bpfo = b['defects']['outer']['frequency_hz']
    sel = (f >= 0.5 * bpfo) & (f <= min(5 * bpfo, f[-1]))
    top = f[sel][np.argmax(ses[sel])]
    assert abs(top / bpfo - 1) <= 0.02, (top, bpfo)
