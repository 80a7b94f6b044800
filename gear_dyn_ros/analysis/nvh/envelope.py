"""Envelope analysis of the housing accelerations: the standard rolling-bearing diagnosis.

A localized bearing defect strikes once per pass; each strike rings the housing resonances,
so the defect rate shows up not in the spectrum of the acceleration but in the spectrum of
its envelope in a resonance band.  Steps (Randall & Antoni, "Rolling element bearing
diagnostics - a tutorial", MSSP 25 (2011), section 3):

0. the gear mesh's discrete lines removed (every mesh harmonic's spectrum within MESH_NOTCH of
   it set to zero, at the mesh rate measured from the shaft angles): the gear's own periodic
   impacts are more impulsive than a bearing's and would win the kurtogram and fill the
   envelope with mesh-rate content.  At a steady speed this is the discrete/random separation
   of the tutorial's section 3.1 (what a synchronous average subtracts); during a run-up the
   lines smear beyond the notches and are only partly removed;
1. the band: the fast kurtogram's most impulsive band (kurtogram.py), or a user-set one;
2. the squared envelope of the band (|analytic signal|^2 by an FFT mask over the whole record)
   and its spectrum, the squared-envelope spectrum (SES);
3. per bearing, the kinematic frequencies FTF, BPFO, BPFI and BSF from its geometry
   (model/bearing_geometry.py: the one formula) at the measured shaft rate; the SES is searched
   at each defect's harmonics within TOLERANCE, each line's level compared with the local
   background (the SES median around it), and for the inner race the +-f_shaft sidebands and
   for a rolling element (at 2 BSF) the +-FTF sidebands are measured too.

A defect counts as found when its first harmonic stands DETECT_DB over the background and at
least one more harmonic stands HARMONIC_DB over it; the bearing's diagnosis is the found
defect with the largest mean line level.  docs/explanation/envelope-analysis.md has the
choices.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from ...model.bearing_geometry import BearingGeometry, DEFAULT_BEARING
from .kurtogram import fast_kurtogram

TOLERANCE = 0.02            # relative search window around an expected line (slip ~1-2 %)
BACKGROUND = 0.15           # relative half width of the background window around a line
MESH_NOTCH = 0.01           # relative half width of the bins removed around each mesh harmonic
DETECT_DB = 10.0
HARMONIC_DB = 6.0
HARMONICS = 5
KURTOGRAM_F_MIN = 1000.0    # [Hz] bands below are not candidates (shaft and low mesh orders)
BAND_FACTOR = 3.0           # kurtogram bands at least this x the highest defect frequency wide
# Kurtogram bands end below FLAT_BAND x the sample rate (the DAQ's flat band; above it the
# anti-alias filter leaves only the noise floor, whose kurtosis estimate is spurious).
FLAT_BAND = 0.45
PARTS = {'outer': 'bpfo', 'inner': 'bpfi', 'element': '2bsf', 'cage': 'ftf'}
GEOMETRY_KEYS = ('elements', 'element_diameter', 'pitch_diameter', 'contact_angle')


@dataclass
class Ses:
    """Squared-envelope spectrum of one channel in one band."""

    f: np.ndarray           # [Hz]
    level: np.ndarray       # |SES| [(m/s^2)^2]
    band: Tuple[float, float]
    band_source: str
    kurtosis: float

    def line(self, f0: float, tol: float = TOLERANCE) -> Tuple[float, float, float]:
        """(frequency, level, dB over the background) of the largest bin within f0 (1 +- tol)."""
        sel = np.flatnonzero(np.abs(self.f - f0) <= tol * f0)
        if sel.size == 0:
            return math.nan, math.nan, math.nan
        i = sel[np.argmax(self.level[sel])]
        ring = (np.abs(self.f - f0) <= BACKGROUND * f0) & (np.abs(self.f - f0) > tol * f0)
        bg = float(np.median(self.level[ring])) if np.any(ring) else math.nan
        snr = 10.0 * math.log10(self.level[i] / bg) if bg > 0 else math.nan
        return float(self.f[i]), float(self.level[i]), snr


def squared_envelope_spectrum(x: np.ndarray, fs: float, band: Tuple[float, float]
                              ) -> Tuple[np.ndarray, np.ndarray]:
    """(f, |SES|) of x in ``band`` [Hz]: the band's analytic signal by an FFT mask, its
    squared magnitude (mean removed), and that signal's one-sided amplitude spectrum."""
    x = np.asarray(x, dtype=float)
    n = x.size
    spec = np.fft.fft(x - x.mean())
    f = np.fft.fftfreq(n, 1.0 / fs)
    mask = (f >= band[0]) & (f <= band[1])
    z = np.fft.ifft(np.where(mask, 2.0 * spec, 0.0))
    e2 = np.abs(z) ** 2
    e2 -= e2.mean()
    ses = np.abs(np.fft.rfft(e2)) * (2.0 / n)
    return np.fft.rfftfreq(n, 1.0 / fs), ses


def without_mesh_lines(x: np.ndarray, fs: float, mesh_hz: float,
                       width: float = MESH_NOTCH) -> np.ndarray:
    """x with the spectrum within ``width`` x mesh_hz of every mesh harmonic set to zero (and
    its mean removed): the gear's periodic part at a steady speed, taken out by an FFT over
    the whole record."""
    x = np.asarray(x, dtype=float)
    spec = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(x.size, 1.0 / fs)
    if mesh_hz > 0.0 and math.isfinite(mesh_hz):
        k = np.rint(f / mesh_hz)
        spec[(k >= 1.0) & (np.abs(f - k * mesh_hz) <= width * mesh_hz)] = 0.0
    return np.fft.irfft(spec, x.size)


def ses_of(x: np.ndarray, fs: float, band: Optional[Tuple[float, float]] = None,
           min_bandwidth: float = 0.0) -> Ses:
    """The SES in the user's band, or in the fast kurtogram's best band (at least
    ``min_bandwidth`` wide)."""
    if band is not None:
        source, kurt = 'user', math.nan
    else:
        kg = fast_kurtogram(x, fs, f_min=KURTOGRAM_F_MIN,
                            min_bandwidth=min(min_bandwidth, 0.25 * fs),
                            f_max=FLAT_BAND * fs)
        band, kurt = kg.best_band, kg.best_kurtosis
        source = (f'fast kurtogram level {kg.best_level:g}' if math.isfinite(kg.best_level)
                  else 'no kurtogram band wide enough: the whole flat band')
    f, level = squared_envelope_spectrum(x, fs, band)
    return Ses(f=f, level=level, band=(float(band[0]), float(band[1])), band_source=source,
               kurtosis=kurt)


def geometry_of(values: Mapping[str, Any], shaft: str) -> BearingGeometry:
    """The bearing of ``shaft`` from recorded parameters ``<shaft>_bearing_*``, else the
    default bearing (recordings from before the bearing parameters)."""
    key = f'{shaft}_bearing_'
    if not all(key + k in values for k in GEOMETRY_KEYS):
        return DEFAULT_BEARING
    return BearingGeometry(n_elements=int(values[key + 'elements']),
                           element_diameter=float(values[key + 'element_diameter']),
                           pitch_diameter=float(values[key + 'pitch_diameter']),
                           contact_angle=float(values[key + 'contact_angle']),
                           name=f'{shaft} bearing (recorded geometry)')


def ground_truth(values: Mapping[str, Any], shaft: str) -> Dict[str, float]:
    """Defect severities recorded for the shaft's bearing (the parts with a severity > 0)."""
    out = {}
    for part in PARTS:
        v = values.get(f'{shaft}_bearing_{part}_severity')
        if v is not None and float(v) > 0.0:
            out[part] = float(v)
    return out


def defect_lines(geom: BearingGeometry, shaft_hz: float) -> Dict[str, Tuple[float, float]]:
    """part -> (defect frequency, sideband spacing) [Hz] (spacing 0: no sidebands sought)."""
    fr = geom.frequencies(shaft_hz)
    return {'outer': (fr['bpfo'], 0.0), 'inner': (fr['bpfi'], shaft_hz),
            'element': (2.0 * fr['bsf'], fr['ftf']), 'cage': (fr['ftf'], 0.0)}


def _defect(ses: Ses, f0: float, spacing: float) -> Dict[str, Any]:
    f_top = ses.f[-1] / (1.0 + TOLERANCE)
    harmonics = []
    for h in range(1, HARMONICS + 1):
        if h * f0 > f_top:
            break
        found, level, snr = ses.line(h * f0)
        harmonics.append({'order': h, 'expected_hz': h * f0, 'found_hz': found,
                          'level': level, 'snr_db': snr})
    sidebands = []
    if spacing > 0 and harmonics:
        for side in (-1, 1):
            fs_ = f0 + side * spacing
            if 0 < fs_ < f_top:
                found, level, snr = ses.line(fs_, tol=min(TOLERANCE, 0.25 * spacing / fs_))
                sidebands.append({'offset_hz': side * spacing, 'expected_hz': fs_,
                                  'found_hz': found, 'snr_db': snr})
    snrs = [x['snr_db'] for x in harmonics if math.isfinite(x['snr_db'])]
    found = (bool(snrs) and harmonics[0]['snr_db'] >= DETECT_DB
             and sum(s >= HARMONIC_DB for s in snrs[1:]) >= 1)
    return {'frequency_hz': f0, 'harmonics': harmonics, 'sidebands': sidebands,
            'mean_snr_db': float(np.mean(snrs[:3])) if snrs else math.nan,
            'found': bool(found)}


def diagnose(channels: Mapping[str, np.ndarray], fs: float, shaft_hz: Mapping[str, float],
             values: Mapping[str, Any], band: Optional[Tuple[float, float]] = None,
             mesh_hz: Optional[float] = None
             ) -> Tuple[Dict[str, Any], Dict[str, Tuple[Ses, Dict[str, Tuple[float, float]]]]]:
    """Per bearing (pinion, gear): its sensor channels' SES, the defect lines, the diagnosis
    and the ground truth.  ``channels``: name -> signal, the bearing's own sensors named
    '<shaft>_accel_<axis>'; ``mesh_hz``: the mesh rate whose lines are removed first (None:
    none removed).  Returns (report, {shaft: (best SES, lines)}) for the figure."""
    report: Dict[str, Any] = {}
    figures = {}
    if mesh_hz is not None:
        channels = {k: without_mesh_lines(x, fs, mesh_hz) for k, x in channels.items()}
    for shaft, f_shaft in shaft_hz.items():
        geom = geometry_of(values, shaft)
        lines = defect_lines(geom, f_shaft)
        best: Optional[Tuple[float, str, Ses, Dict[str, Any]]] = None
        for name, x in channels.items():
            if not name.startswith(shaft + '_'):
                continue
            ses = ses_of(x, fs, band, BAND_FACTOR * max(f0 for f0, _ in lines.values()))
            parts = {p: _defect(ses, f0, sp) for p, (f0, sp) in lines.items()}
            score = max((d['mean_snr_db'] for d in parts.values() if d['found']),
                        default=-math.inf)
            if best is None or score > best[0]:
                best = (score, name, ses, parts)
        if best is None:
            continue
        _, name, ses, parts = best
        found = [p for p, d in parts.items() if d['found']]
        found.sort(key=lambda p: -parts[p]['mean_snr_db'])
        truth = ground_truth(values, shaft)
        report[shaft] = {
            'bearing': geom.name, 'shaft_hz': f_shaft, 'channel': name,
            'band_hz': list(ses.band), 'band_source': ses.band_source,
            'band_kurtosis': ses.kurtosis, 'factors': geom.factors(),
            'mesh_lines_removed_hz': mesh_hz, 'mesh_notch': MESH_NOTCH,
            'defects': parts, 'diagnosis': found[0] if found else 'healthy',
            'found': found, 'ground_truth': truth,
            'agrees': (set(found[:1]) <= set(truth)) if truth else not found,
        }
        figures[shaft] = (ses, lines)
    return report, figures


def shaft_rates(t: np.ndarray, angles: Mapping[str, np.ndarray]) -> Dict[str, float]:
    """Mean rotation frequency [Hz] of each shaft over the record (from its unwrapped angle)."""
    span = float(t[-1] - t[0])
    return {k: float((a[-1] - a[0]) / (2.0 * math.pi * span)) for k, a in angles.items()}


def parse_band(text: str) -> Tuple[float, float]:
    """'LO:HI' [Hz] -> (lo, hi); ValueError with one clear line otherwise."""
    try:
        lo, hi = (float(v) for v in text.split(':'))
    except ValueError:
        raise ValueError(f'--envelope-band: expected LO:HI in Hz, got {text!r}') from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ValueError(f'--envelope-band: needs 0 <= LO < HI, got {text!r}')
    return lo, hi


def public_lines(lines: Mapping[str, Tuple[float, float]]) -> List[Dict[str, float]]:
    return [{'part': p, 'hz': f0, 'sideband_hz': sp} for p, (f0, sp) in lines.items()]
