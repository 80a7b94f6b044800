"""The node's own settings (rates, pacing, recording), specified like the model's parameters.

Plain data with the same :func:`~gear_dyn_ros.model.spec.param` specifications, so the ROS
declarations, validation and docs come from one table (see model/spec.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, List

from .. import contract
from ..contract.records import COMPRESSIONS
from ..model import GearParams, pinion_torque, spec
from ..model.spec import param
from ..sensors import housing

DEFAULT_TORQUE = pinion_torque(GearParams())
# Relative tolerance of "consistent" between pinion_torque and f_m (a round trip is ~1e-16).
TORQUE_RTOL = 1e-9

# Largest full-rate block (points per message): ~50 MB of CDR, beyond that the rate/chunk
# combination is certainly a typo.
MAX_BLOCK_POINTS = 200_000
# Largest sample_rate / live_rate: the live anti-alias cascade has one stage per factor 2.
MAX_LIVE_RATIO = 4096
# Accelerometer noise floor: PCB Piezotronics 352C33 (100 mV/g ICP) datasheet, broadband
# resolution 0.00015 g rms over 1 Hz - 10 kHz, i.e. 1.47e-3 m/s^2 / sqrt(1e4 Hz).
ACCEL_NOISE_DENSITY = 1.5e-5
MODE_COUNTS = (1, 2, 3, 4, 5, 6)


@dataclass(frozen=True)
class NodeSettings:
    """The node's own parameters (not part of the model)."""

    sample_rate: float = param(51200.0, 'Hz', 'output rate of the lossless full-rate '
                               '~/samples blocks, in simulation time: every '
                               '(daq_rate x daq_oversampling / sample_rate)-th sample of the '
                               "simulator's fine grid", lo=3200.0, hi=204800.0,
                               note='daq_rate x daq_oversampling / sample_rate must be a power '
                                    'of two (the range is that of the default DAQ)')
    live_rate: float = param(400.0, 'Hz', 'rate of the live streams (mesh_state, mesh_force, '
                             '*_accel), decimated from sample_rate through a zero-phase '
                             'anti-alias FIR (flat to 0.45 live_rate, -100 dB above live_rate/2)'
                             '; 0 = off', lo=0.0, hi=contract.MAX_LIVE_RATE,
                             note=f'sample_rate / live_rate must be an integer in [2, '
                                  f'{MAX_LIVE_RATIO}]')
    clock_rate: float = param(100.0, 'Hz', 'rate of /clock ticks, in simulation time', lo=1.0,
                              hi=contract.MAX_CLOCK_RATE)
    chunk_duration: float = param(0.01, 's', 'simulation time integrated per step of the node '
                                  f'(one block; a longer one is sent as blocks of at most '
                                  f'{MAX_BLOCK_POINTS} samples)', lo=contract.MIN_CHUNK_DURATION,
                                  hi=1.0, note='the lower bound is the node timer\'s 1 ms: '
                                  'shorter chunks would not lower the latency, only multiply '
                                  'the messages')
    real_time_factor: float = param(1.0, '1', 'simulation seconds per wall second; 0 = as fast '
                                    'as possible', lo=0.0, hi=1.0e3)
    paused: bool = param(False, '', 'hold the simulation (no integration, nothing streamed but '
                         'diagnostics)')
    stop_time: float = param(0.0, 's', 'hold the simulation once its time reaches this value; '
                             '0 = never', lo=0.0, hi=1.0e9)
    divergence_limit: float = param(1.0e3, 'b_c', 'bound on |every state entry| in b_c units '
                                    '(velocities per 1/omega_n), beyond the static deflection, '
                                    'past which the run counts as diverged and is reset',
                                    lo=10.0, hi=1.0e12, read_only=True)

    pinion_torque: float = param(DEFAULT_TORQUE, 'N m', 'mean pinion torque T1 = f_m m_e b_c '
                                 'omega_n^2 r1: the load f_m in SI; setting either one sets '
                                 'the other', lo=-35700.0, hi=35700.0,
                                 note='a request setting both must agree to 1e-9; the range is '
                                      'f_m within +-100 at the default gear')
    daq_rate: float = param(51200.0, 'Hz', 'output rate of the ~/daq/* virtual sensor '
                            'channels (anti-aliased, flat to 0.45 daq_rate)', lo=100.0,
                            hi=1.0e6, read_only=True,
                            note='daq_rate x daq_oversampling must be a power-of-two multiple '
                                 'of sample_rate')
    daq_oversampling: int = param(4, '1', 'M: the simulator samples at M x daq_rate and the '
                                  'DAQ filters that grid down (4: accelerometers -72 dB, '
                                  'point-sampled mesh force -50 dB of folded content; 8: '
                                  '-93 / -63 dB at ~0.12 CPU s per sim s more)', lo=2, hi=64,
                                  read_only=True, note='a power of two')
    daq_attenuation_db: float = param(100.0, 'dB', 'stopband attenuation of the DAQ and live '
                                      'anti-alias filters', lo=60.0, hi=200.0, read_only=True)
    accel_sensitivity: float = param(0.1 / 9.80665, 'V/(m/s^2)', 'accelerometer sensitivity '
                                     '(100 mV/g IEPE)', lo=1.0e-9, hi=1.0e3, lo_open=True,
                                     read_only=True)
    accel_noise_density: float = param(ACCEL_NOISE_DENSITY, '(m/s^2)/sqrt(Hz)',
                                       'accelerometer noise floor (white, input-referred, '
                                       'seeded by noise_seed): the default is a 100 mV/g ICP '
                                       "sensor's broadband resolution (docs/explanation/"
                                       'housing.md); 0 = off', lo=0.0, hi=1.0e6,
                                       read_only=True)
    accel_bandwidth_hz: float = param(0.0, 'Hz', 'accelerometer mounted resonance (second-order '
                                      'low-pass); 0 = ideal', lo=0.0, hi=1.0e7, read_only=True,
                                      note='below half the fine grid rate')
    accel_damping: float = param(0.7071067811865476, '1', 'damping ratio of that resonance '
                                 '(0.707 Butterworth; 0.03-0.05 a stud-mounted sensor)',
                                 lo=1.0e-3, hi=10.0, read_only=True)
    accel_full_scale_v: float = param(0.0, 'V', 'accelerometer amplifier clipping level; 0 = '
                                      'never clips', lo=0.0, hi=1.0e3, read_only=True)
    levels_window: float = param(0.5, 's', 'window of the ~/vibration_levels (RMS '
                                 'acceleration, 10-1000 Hz RMS velocity, peak, crest factor, '
                                 'kurtosis, envelope RMS per accelerometer channel, one '
                                 'message per window of DAQ samples); 0 = off', lo=0.0,
                                 hi=60.0, read_only=True,
                                 note=f'0 or at least {contract.MIN_LEVELS_WINDOW:g} s')
    housing_transfer: bool = param(True, '', 'accelerometer channels of ~/daq measure the '
                                   'housing: the bearing reaction forces through the housing '
                                   'modes below (docs/explanation/housing.md); false = the '
                                   "bodies' accelerations on their bearings", read_only=True)
    housing_mode_frequencies: List[float] = param(
        list(housing.DEFAULT_FREQUENCIES_HZ), 'Hz', 'natural frequencies of the housing modes '
        'every accelerometer sees', lo=1.0, hi=1.0e7, read_only=True, lengths=MODE_COUNTS,
        note='as many as housing_mode_damping and housing_mode_gains; modes at or above '
             'half the fine grid rate are left out (that grid cannot carry them)')
    housing_mode_damping: List[float] = param(
        list(housing.DEFAULT_DAMPING), '1', 'damping ratios of the housing modes', lo=1.0e-4,
        hi=0.99, read_only=True, lengths=MODE_COUNTS)
    housing_mode_gains: List[float] = param(
        list(housing.DEFAULT_GAINS), '(m/s^2)/N', 'housing mode gains: housing acceleration '
        'per reaction force far above the mode (the reciprocal modal mass)', lo=-1.0e3,
        hi=1.0e3, read_only=True, lengths=MODE_COUNTS)
    force_sensitivity: float = param(1.0e-3, 'V/N', 'mesh force channel sensitivity',
                                     lo=1.0e-12, hi=1.0e3, read_only=True)
    force_noise_density: float = param(0.0, 'N/sqrt(Hz)', 'mesh force channel noise floor; 0 = '
                                       'off', lo=0.0, hi=1.0e9, read_only=True)
    force_bandwidth_hz: float = param(0.0, 'Hz', 'mesh force sensor bandwidth (second-order, '
                                      'Butterworth); 0 = ideal', lo=0.0, hi=1.0e7,
                                      read_only=True)
    noise_seed: int = param(0, '1', 'seed of the DAQ noise (numpy PCG64)', lo=0, hi=2**62,
                            read_only=True)
    frame_prefix: str = param('', '', "prefix of every frame id ('robot1/' -> "
                              "robot1/gear_pair); letters, digits, _ and /, no leading /",
                              read_only=True)
    status_period: float = param(5.0, 's', 'wall time between console status lines (INFO: '
                                 '--log-level warn silences them); 0 = off', lo=0.0, hi=3600.0)
    scenario: str = param('', '', "scenario YAML scripting parameters over simulation time "
                          "(docs/reference/nvh.md): a path, or a file name in the installed "
                          "share/gear_dyn_ros/config/scenarios ('run_up.yaml'); '' = none. "
                          "Setting it live starts that scenario at the current simulation "
                          "time; '' stops it (the values hold)")

    def with_changes(self, **changes: Any) -> 'NodeSettings':
        """A validated copy (ValueError names the offending setting)."""
        return spec.changed(self, changes, check=_check_rates)

    @property
    def fine_rate(self) -> float:
        """The simulator's grid [Hz]: daq_oversampling x daq_rate."""
        return self.daq_rate * self.daq_oversampling

    @property
    def block_stride(self) -> int:
        """Fine samples per full-rate sample (a power of two >= 1)."""
        return int(round(self.fine_rate / self.sample_rate))

    @property
    def live_decimation(self) -> int:
        """Full-rate samples per live sample (0 = live streams off)."""
        if self.live_rate <= 0.0:
            return 0
        return int(round(self.sample_rate / self.live_rate))


def _is_power_of_two(n: int) -> bool:
    return n >= 1 and n & (n - 1) == 0


def _check_rates(s: NodeSettings) -> None:
    """The rate relations the bounds cannot say (one grid, integer ratios)."""
    from .encoders.frames import check_prefix
    if not _is_power_of_two(s.daq_oversampling):
        raise ValueError(f'daq_oversampling: {s.daq_oversampling} is not a power of two')
    ratio = s.fine_rate / s.sample_rate
    m = int(round(ratio))
    if not _is_power_of_two(m) or abs(ratio - m) > 1e-9 * m:
        raise ValueError(f'sample_rate: daq_rate x daq_oversampling = {s.fine_rate:g} Hz must '
                         f'be a power-of-two multiple of sample_rate {s.sample_rate:g} Hz')
    if s.live_rate > 0:
        r = s.sample_rate / s.live_rate
        # A denormal live_rate makes r infinite: refused like any other ratio, not an error.
        k = int(round(r)) if r <= MAX_LIVE_RATIO + 1 else MAX_LIVE_RATIO + 1
        if k < 2 or k > MAX_LIVE_RATIO or abs(r - k) > 1e-9 * k:
            raise ValueError(f'live_rate: sample_rate / live_rate must be an integer in [2, '
                             f'{MAX_LIVE_RATIO}], got {s.sample_rate:g} / {s.live_rate:g}')
    for key in ('accel_bandwidth_hz', 'force_bandwidth_hz'):
        if getattr(s, key) >= s.fine_rate / 2:
            raise ValueError(f'{key}: must be below half the fine grid rate '
                             f'{s.fine_rate / 2:g} Hz')
    if 0.0 < s.levels_window < contract.MIN_LEVELS_WINDOW:
        raise ValueError(f'levels_window: 0 (off) or at least {contract.MIN_LEVELS_WINDOW:g} s, '
                         f'got {s.levels_window:g}')
    n = len(s.housing_mode_frequencies)
    if len(s.housing_mode_damping) != n or len(s.housing_mode_gains) != n:
        raise ValueError('housing_mode_damping: housing_mode_frequencies, housing_mode_damping '
                         'and housing_mode_gains need the same length')
    check_prefix(s.frame_prefix)


def record_keys(value: str) -> frozenset:
    """``record_topics`` -> the TOPICS keys (plus tf_static, parameter_events, spectrum)."""
    known = set(contract.RECORD_PRESETS['all'])
    keys = set()
    for item in (x.strip() for x in value.split(',')):
        if not item:
            continue
        if item in contract.RECORD_PRESETS:
            keys |= set(contract.RECORD_PRESETS[item])
        elif item in known:
            keys.add(item)
        else:
            raise ValueError(f'record_topics: unknown {item!r}; use presets '
                             f'{sorted(contract.RECORD_PRESETS)} or topic keys {sorted(known)}')
    if not keys:
        raise ValueError('record_topics: empty (use record_path = \'\' to record nothing)')
    return frozenset(keys)


@dataclass(frozen=True)
class RecordingSettings:
    """The recorder's parameters (specified like the model's, see model/spec.py)."""

    record_path: str = param('', '', "MCAP recording target: '' = off, a folder (existing or "
                             "ending in '/') gets a timestamped file name, else the .mcap file "
                             'itself')
    record_compression: str = param('zstd', '', 'chunk compression of the next recording',
                                    choices=COMPRESSIONS)
    record_flush_interval: float = param(1.0, 's', 'wall time after which an open chunk is '
                                         'written and synced (bounds what a crash can lose)',
                                         lo=0.01, hi=60.0)
    record_topics: str = param('all', '', "what the next recording holds, comma-separated: "
                               "presets 'all', 'compact' (DAQ channels, events, section points "
                               "and housekeeping: <= 2 MB per simulated s), 'lossless' (the "
                               "full-rate block, events, section points, housekeeping) and/or "
                               "topic keys (samples, poincare, events, daq, ...)")

    def with_changes(self, **changes: Any) -> 'RecordingSettings':
        return spec.changed(self, changes, check=lambda s: record_keys(s.record_topics))


@dataclass(frozen=True)
class FoxgloveParameters:
    """The in-process Foxglove WebSocket server (docs/howto/foxglove.md)."""

    foxglove_port: int = param(0, '', 'TCP port of the Foxglove WebSocket server; 0 = off',
                               lo=0, hi=65535, note='below 1024 needs root')
    foxglove_host: str = param('127.0.0.1', '', 'address the Foxglove server binds; anything '
                               'but loopback exposes the stream without authentication')
    foxglove_allow_parameters: bool = param(
        True, '', "Foxglove clients may get and set this node's parameters (on a non-loopback "
        'host only with foxglove_allow_remote_control)')
    foxglove_allow_services: bool = param(
        True, '', 'Foxglove clients may call ~/start_recording and ~/stop_recording (on a '
        'non-loopback host only with foxglove_allow_remote_control)')
    foxglove_allow_remote_control: bool = param(
        False, '', 'permit parameter and service access when foxglove_host is not a loopback '
        'address (the protocol has no authentication)')

    def with_changes(self, **changes: Any) -> 'FoxgloveParameters':
        return spec.changed(self, changes)
