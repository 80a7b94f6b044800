"""Rolling-element bearing defects and shaft unbalance, checked with independent code.

The envelope spectra here are our own (scipy.signal band-pass and hilbert, numpy FFT), the
unbalance response is the linear model assembled as matrices (matrix_reference.py) and solved
with numpy; nothing of the package's analysis is used.
"""

import math

from matrix_reference import matrices
import numpy as np
import pytest
import scipy.signal as ss

from gear_dyn_ros.model import derive, GearParams, Simulator
from gear_dyn_ros.model.layout import N_PARAMS

FS = 51200.0
BASE = dict(omega_h=0.5)
ALL = dict(pinion_bearing_outer_severity=50.0, pinion_bearing_inner_severity=40.0,
           pinion_bearing_element_severity=30.0, pinion_bearing_cage_severity=20.0,
           gear_bearing_outer_severity=50.0, gear_bearing_inner_severity=40.0,
           gear_bearing_element_severity=30.0, gear_bearing_cage_severity=20.0,
           pinion_unbalance=2e-6, gear_unbalance=3e-6)


def shaft_hz(p: GearParams, z: int) -> float:
    return p.omega_h * derive(p).omega_n / (2.0 * math.pi * z)


def run(params: GearParams, seed: int = 0, settle: float = 0.02, span: float = 0.2,
        pieces: int = 1) -> np.ndarray:
    """Raw sample rows of ``span`` seconds after ``settle``, advanced in ``pieces`` chunks."""
    sim = Simulator(params, sample_rate=FS, bearing_seed=seed)
    sim.advance(settle)
    return np.concatenate([sim.advance(span / pieces).samples.acc for _ in range(pieces)])


def squared_envelope(x: np.ndarray, band) -> tuple:
    """(frequencies, |spectrum|) of the squared envelope of x band-passed to ``band`` [Hz]."""
    sos = ss.butter(4, np.asarray(band) / (FS / 2.0), 'bandpass', output='sos')
    e = np.abs(ss.hilbert(ss.sosfiltfilt(sos, x))) ** 2
    e = (e - e.mean()) * np.hanning(e.size)
    return np.fft.rfftfreq(e.size, 1.0 / FS), np.abs(np.fft.rfft(e)) / e.size


def band_between_mesh_harmonics(p: GearParams, n: int = 4) -> tuple:
    """A band between mesh harmonics n and n + 1: a lone tone there has a flat envelope."""
    f_mesh = p.omega_h * derive(p).omega_n / (2.0 * math.pi)
    return (n + 0.1) * f_mesh, (n + 0.9) * f_mesh


def line(fr: np.ndarray, spec: np.ndarray, f: float, rel: float = 0.004) -> float:
    """Largest bin within f (1 +- rel)."""
    m = np.abs(fr - f) <= rel * f + (fr[1] - fr[0])
    return float(spec[m].max())


def test_a_healthy_run_has_no_bearing_block_and_every_fault_run_is_chunk_independent():
    sim = Simulator(GearParams(**BASE), sample_rate=FS)
    assert sim._kernel_vector(10).shape == (N_PARAMS,)
    p = GearParams(**BASE, **ALL)
    whole = run(p, seed=3, settle=0.0, span=0.01)
    cut = run(p, seed=3, settle=0.0, span=0.01, pieces=7)
    assert whole.shape == cut.shape and np.array_equal(whole, cut)
    other = run(p, seed=4, settle=0.0, span=0.01)
    assert not np.array_equal(whole, other)


def test_a_defect_changes_the_run_and_zero_severity_is_healthy():
    healthy = run(GearParams(**BASE), settle=0.0, span=0.005)
    sized = run(GearParams(**BASE, pinion_bearing_outer_size=1e-3), settle=0.0, span=0.005)
    assert np.array_equal(healthy, sized)           # a size without severity does nothing
    faulty = run(GearParams(**BASE, pinion_bearing_outer_severity=100.0), settle=0.0,
                 span=0.005)
    assert not np.array_equal(healthy, faulty)


def test_unbalance_1x_line_equals_the_linear_response():
    """LTI setting (no clearances, no mesh excitation): the pinion's 1x acceleration line is
    the solution of (-w^2 M + i w C + K) Q = F for the rotating force m_u e Omega^2."""
    lin = dict(bearing_half_clearance=[0.0] * 6, half_backlash=0.0, epsilon=0.0,
               lambda_e=0.0, omega_h=0.7)
    for shaft, z, rows in (('pinion', 8, (0, 2)), ('gear', 41, (4, 5))):
        p = GearParams(**lin, **{f'{shaft}_unbalance': 1e-5})
        d = derive(p)
        mass = p.pinion_mass if shaft == 'pinion' else p.gear_mass
        w = p.omega_h / z                                   # shaft speed in tau
        u = 1e-5 * (w * d.omega_n) ** 2 / (mass * d.b_c * d.omega_n ** 2)
        m, c, kb, mesh_col = matrices(p)
        f = np.zeros(7, dtype=complex)
        f[rows[0]] = u                      # u cos(theta) = Re(u e^{i theta})
        f[rows[1]] = -1j * u                # u sin(theta) = Re(-i u e^{i theta})
        q = np.linalg.solve(-w ** 2 * m + 1j * w * c + kb + mesh_col, f)
        expect = np.abs(w ** 2 * q[list(rows)]) * d.b_c * d.omega_n ** 2   # [m/s^2]
        f_shaft = shaft_hz(p, z)
        sim = Simulator(p, sample_rate=FS)
        sim.advance(0.05)
        n_rev = 40 if shaft == 'pinion' else 8
        chunk = sim.advance(n_rev / f_shaft)
        t = chunk.samples.t
        basis = np.column_stack([np.cos(2 * np.pi * f_shaft * t),
                                 np.sin(2 * np.pi * f_shaft * t), np.ones_like(t)])
        for k, row in enumerate(rows):
            coef, *_ = np.linalg.lstsq(basis, chunk.samples.acc[:, row], rcond=None)
            got = math.hypot(coef[0], coef[1])
            assert got == pytest.approx(expect[k], rel=0.01), (shaft, row)


def test_outer_race_defect_shows_bpfo_in_the_squared_envelope_in_four_of_five_seeds():
    p0 = GearParams(**BASE)
    p1 = GearParams(**BASE, pinion_bearing_outer_severity=100.0)
    bpfo = p1.bearing('pinion').frequencies(shaft_hz(p1, 8))['bpfo']
    band = band_between_mesh_harmonics(p1)
    fr, healthy = squared_envelope(run(p0)[:, 0], band)
    good = 0
    for seed in range(5):
        fr, spec = squared_envelope(run(p1, seed=seed)[:, 0], band)
        m = (fr >= 0.5 * bpfo) & (fr <= 5.0 * bpfo)
        peak = fr[m][np.argmax(spec[m])]
        over = 20.0 * np.log10(line(fr, spec, bpfo) / line(fr, healthy, bpfo))
        good += abs(peak / bpfo - 1.0) <= 0.02 and over >= 10.0
    assert good >= 4


def _power(fr: np.ndarray, spec: np.ndarray, f: float) -> float:
    """Power of the envelope spectrum within f (1 +- 0.5 %): a slipping line's whole width."""
    return float((spec[np.abs(fr - f) <= 0.005 * f] ** 2).sum())


QUIET = dict(epsilon=0.0, lambda_e=0.0)
WIDE = (4000.0, 20000.0)


def _modulated(part: str, carrier: str, side: str) -> None:
    """In at least 4 of 5 slip seeds: the envelope's largest line within 20 % of the carrier
    lies within +- 2 % of it; the carrier and both sidebands stand 10 dB over the run without
    the defect and 3 dB over the spectrum half-way to their neighbours (line power within
    +- 0.5 %: the slip smears the higher harmonics in the band into a continuum about 5-8 dB
    below the lines).

    The gear runs without mesh excitation here so that a band several carriers wide has no
    mesh tones in it: a band barely wider than the carrier (the only kind that fits between
    mesh harmonics) cuts the sidebands of the carrier's harmonics off on one side, and the
    envelope's sidebands then come out lopsided (true of any AM signal, not of this model).
    The run without the defect then rests in its static equilibrium, so the 10 dB says only
    that every line comes from the defect; the outer-race test above is the one with the
    mesh excitation on.
    """
    p0 = GearParams(**BASE, **QUIET)
    p = GearParams(**BASE, **QUIET, **{f'pinion_bearing_{part}_severity': 100.0})
    f = p.bearing('pinion').frequencies(shaft_hz(p, 8))
    f['shaft'] = shaft_hz(p, 8)
    c = 2.0 * f['bsf'] if carrier == '2bsf' else f[carrier]
    s = f[side]
    fr, healthy = squared_envelope(run(p0, span=0.3)[:, 0], WIDE)
    verdicts = []
    for seed in range(5):
        fr, spec = squared_envelope(run(p, seed=seed, span=0.3)[:, 0], WIDE)
        m = (fr >= 0.8 * c) & (fr <= 1.2 * c)
        ok = abs(fr[m][np.argmax(spec[m])] / c - 1.0) <= 0.02
        for k in (-1, 0, 1):
            line_power = _power(fr, spec, c + k * s)
            valley = max(_power(fr, spec, c + (k - 0.5) * s),
                         _power(fr, spec, c + (k + 0.5) * s))
            ok = ok and 10.0 * np.log10(line_power / valley) >= 3.0
            ok = ok and line_power >= 10.0 * _power(fr, healthy, c + k * s)
        verdicts.append(bool(ok))
    assert sum(verdicts) >= 4, verdicts


def test_inner_race_defect_gives_bpfi_with_shaft_rate_sidebands():
    _modulated('inner', 'bpfi', 'shaft')


def test_rolling_element_defect_gives_twice_bsf_with_cage_rate_sidebands():
    _modulated('element', '2bsf', 'ftf')
