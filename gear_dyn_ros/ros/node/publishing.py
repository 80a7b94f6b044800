"""A chunk of simulation -> its messages: /clock ticks, the clouds, the live streams, spectrum.

One engine, two grids (docs/explanation/stream.md): the Simulator samples at daq_oversampling x
daq_rate; the lossless ``~/samples`` block is every stride-th fine sample (bit for bit a direct
``Simulator(sample_rate)`` run), the ``~/daq`` channels are the fine grid through the
anti-alias DAQ chain, and the live streams are the block through the same kind of filter.
Every batched topic sends one PointCloud2 per chunk, empty ones included.

This part owns the encoders, the DAQ and live filters (and their pristine copies), the grid
positions (fine index, next /clock tick, the last sample for event interpolation) and the
counts of what it published; it sends through :class:`~.emission.Emission`.
"""

from __future__ import annotations

import copy
from dataclasses import fields
import math
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ... import contract
from ...model import Chunk, GearParams, KIND_NAMES, Samples, Simulator
from ...model.shafts import TACHO_KINDS
from ...sensors.daq import ChannelSpec, channel_inputs, Daq, DaqConfig
from ...sensors.housing import HousingModes, HousingPath, support_coefficients
from ...sensors.levels import level_names, VibrationLevels
from ...sensors.live import LIVE_CHANNELS, LiveStreams
from ..encoders import cloud, frames, messages
from ..foxglove.spectrum import SpectrumStream
from ..settings import NodeSettings
from .emission import Emission
from .shaft_stream import ShaftStream

WARN_THROTTLE_S = 5.0
CLOUD_KEYS = ('samples', 'poincare', 'events', 'daq')
_LIVE = {name: i for i, (name, _) in enumerate(LIVE_CHANNELS)}


def daq_config(cfg: NodeSettings) -> DaqConfig:
    """The virtual DAQ of the node settings: six housing accelerometers and the mesh force."""
    acc = tuple(ChannelSpec(f'{body}_accel_{ax}', 'm/s^2', cfg.accel_sensitivity,
                            noise_density=cfg.accel_noise_density,
                            bandwidth_hz=cfg.accel_bandwidth_hz, damping=cfg.accel_damping,
                            full_scale_v=cfg.accel_full_scale_v, integrated_input=True)
                for body in ('pinion', 'gear') for ax in ('x', 'y', 'z'))
    force = ChannelSpec('mesh_force', 'N', cfg.force_sensitivity,
                        noise_density=cfg.force_noise_density,
                        bandwidth_hz=cfg.force_bandwidth_hz)
    return DaqConfig(rate=cfg.daq_rate, oversampling=cfg.daq_oversampling,
                     attenuation_db=cfg.daq_attenuation_db, noise_seed=cfg.noise_seed,
                     channels=acc + (force,))


def housing_path(cfg: NodeSettings) -> Optional[HousingPath]:
    """The housing transfer path of the node settings, None when ``housing_transfer`` is off.

    Modes at or above half the fine grid rate are left out: that grid cannot carry them, and a
    DAQ at such a low rate would not see them either (docs/explanation/housing.md).  With none
    left, one silent mode (gain 0): the housing below all its modes barely moves.
    """
    if not cfg.housing_transfer:
        return None
    keep = [(f, z, g) for f, z, g in zip(cfg.housing_mode_frequencies, cfg.housing_mode_damping,
                                         cfg.housing_mode_gains) if f < 0.5 * cfg.fine_rate]
    if not keep:
        keep = [(0.25 * cfg.fine_rate, 0.5, 0.0)]
    f, z, g = zip(*keep)
    return HousingPath(HousingModes(tuple(f), tuple(z), tuple(g)), cfg.fine_rate)


def daq_inputs(samples: Samples, config: DaqConfig, path: Optional[HousingPath],
               sim: Simulator) -> np.ndarray:
    """The DAQ's fine-grid inputs: through the housing path when there is one."""
    if path is None:
        return channel_inputs(samples, config.channels)
    hv = path.push(samples.disp, samples.vel, *support_coefficients(sim.params, sim.derived))
    return channel_inputs(samples, config.channels, hv)


def daq_fields(config: DaqConfig) -> Tuple[Tuple[str, str], ...]:
    """(name, unit) of the ~/daq cloud's channel fields: one synchronous record per sample."""
    return tuple((c.name, c.unit) for c in config.channels)


def every(samples: Samples, sel: slice) -> Samples:
    """Every field of ``samples`` sliced the same way (the block out of the fine grid)."""
    return type(samples)(**{f.name: getattr(samples, f.name)[sel] for f in fields(samples)})


def warm_up(cfg: Optional[NodeSettings] = None) -> None:
    """Load (or compile, first run after a build) the numba kernels (model, DAQ and live
    filters) before pacing starts and before the services answer."""
    cfg = cfg or NodeSettings()
    sim = Simulator(GearParams(), sample_rate=cfg.fine_rate)
    chunk = sim.advance(2e-4)
    Daq(daq_config(cfg)).push(float(chunk.samples.t[0]),
                              daq_inputs(chunk.samples, daq_config(cfg), housing_path(cfg), sim))
    if cfg.live_rate > 0:
        stride = cfg.block_stride
        LiveStreams(cfg.sample_rate, cfg.live_rate).push(every(chunk.samples,
                                                               slice(0, None, stride)))


class ChunkPublisher:
    """Turns each chunk the pacing integrated into messages, in the streams' fixed order."""

    def __init__(self, emission: Emission, sim: Simulator,
                 settings: Callable[[], NodeSettings], spectrum: SpectrumStream,
                 logger) -> None:
        self._out = emission
        self._sim = sim
        self._settings = settings
        self._spectrum = spectrum
        self._log = logger
        cfg = settings()
        pair, pinion, gear_frame = frames.frame_names(cfg.frame_prefix)
        self._enc_clock = messages.ClockEncoder()
        self._enc_state = messages.JointStateEncoder(pair, contract.JOINT_NAMES[0])
        self._enc_force = messages.WrenchEncoder(pair)
        self._enc_pinion = messages.ImuEncoder(pinion)
        self._enc_gear = messages.ImuEncoder(gear_frame)
        self._clouds = {
            'samples': cloud.CloudEncoder(pair, cloud.BLOCK_LAYOUT),
            'poincare': cloud.CloudEncoder(pair, cloud.POINCARE_LAYOUT),
            'events': cloud.CloudEncoder(pair, cloud.EVENT_LAYOUT),
            'daq': cloud.CloudEncoder(pair, cloud.daq_layout(daq_fields(daq_config(cfg)))),
        }
        self.shafts = ShaftStream(sim, pair)     # ~/joint_states and tacho pulses
        self._daq_pristine = Daq(daq_config(cfg))
        self._daq = copy.deepcopy(self._daq_pristine)
        self._housing_pristine = housing_path(cfg)
        self._housing = copy.deepcopy(self._housing_pristine)
        daq_cfg = self._daq.config
        self._accel = [j for j, c in enumerate(daq_cfg.channels) if c.integrated_input]
        self._levels_pristine: Optional[VibrationLevels] = None
        if cfg.levels_window > 0 and self._accel:
            self._levels_pristine = VibrationLevels(daq_cfg.rate, cfg.levels_window,
                                                    len(self._accel))
        self._levels = copy.deepcopy(self._levels_pristine)
        self._enc_levels = messages.NamedValuesEncoder(
            pair, level_names([daq_cfg.channels[j].name for j in self._accel]))
        self._live: Optional[LiveStreams] = None
        self._live_pristine: Optional[Tuple[Tuple[float, float], LiveStreams]] = None
        self.new_live()
        self._fine_index = 0            # fine samples emitted (the fine grid never restarts)
        self._last_t = math.nan         # last emitted sample, for event delta interpolation
        self._last_delta = math.nan
        self._next_clock = 0            # index k of the next /clock tick k / clock_rate
        self.totals = {'samples_published': 0, 'blocks_published': 0, 'events_published': 0,
                       'poincare_published': 0, 'daq_samples_published': 0,
                       'live_samples_published': 0, 'daq_restarts': 0}
        self.kind_totals: Dict[str, int] = {name: 0 for name in KIND_NAMES.values()}

    # -- settings that move a grid ----------------------------------------------------------
    def resync_clock(self) -> None:
        """A new clock_rate: the next tick is the first one after the current time."""
        self._next_clock = math.floor(self._sim.t * self._settings().clock_rate + 1e-9) + 1

    def new_live(self) -> None:
        """Fresh live filters for the current block grid and live rate (none at rate 0)."""
        cfg = self._settings()
        if cfg.live_rate <= 0:
            self._live = None
            return
        key = (cfg.sample_rate, cfg.live_rate)
        if self._live_pristine is None or self._live_pristine[0] != key:
            self._live_pristine = (key, LiveStreams(cfg.sample_rate, cfg.live_rate))
        self._live = copy.deepcopy(self._live_pristine[1])

    def restart_filters(self) -> None:
        """Fresh DAQ and live filters (copies of pristine ones: designing costs ~0.1 s, and a
        diverging set restarts them every chunk)."""
        self._daq = copy.deepcopy(self._daq_pristine)
        self._housing = copy.deepcopy(self._housing_pristine)
        self._levels = copy.deepcopy(self._levels_pristine)
        self.new_live()
        self.totals['daq_restarts'] += 1

    # -- per piece and per chunk -------------------------------------------------------------
    def wants_joints(self) -> bool:
        return self._out.wanted('joint_states')

    def shaft_piece(self, part: Chunk, want: bool) -> Tuple[Chunk, List[bytes], np.ndarray]:
        """After each piece (sim at its end): the piece with its tacho pulses among the
        events, and the ~/joint_states messages with their stamps."""
        return self.shafts.process(part, self._sim, self._settings().live_rate, want)

    def publish_joints(self, datas: Sequence[bytes], stamps_ns: np.ndarray) -> None:
        self._out.emit_many('joint_states', datas, stamps_ns)

    def publish_chunk(self, chunk: Chunk) -> None:
        """Clock ticks up to the chunk end first, then one cloud per batched topic (always,
        empty ones included, all stamped with the chunk's start), then the live streams."""
        cfg = self._settings()
        self._emit_clock_ticks(chunk.t_end, cfg.clock_rate)
        stamp = int(messages.to_ns(np.array([chunk.t_start]))[0])
        fine = chunk.samples
        stride = cfg.block_stride
        s = every(fine, slice((-self._fine_index) % stride, None, stride))
        self._fine_index += len(fine)
        n = len(s)
        self._out.emit('samples', self._clouds['samples'].encode(stamp, cloud.block_columns(s)),
                       stamp)
        self.totals['samples_published'] += n
        self.totals['blocks_published'] += 1
        self._publish_daq(chunk, stamp)
        d = self._sim.derived
        p = chunk.poincare
        self._out.emit('poincare', self._clouds['poincare'].encode(
            stamp, cloud.poincare_columns(p, d.b_c, d.omega_n)), stamp)
        self.totals['poincare_published'] += len(p)
        self._publish_events(chunk, stamp)
        if len(fine):
            self._last_t = float(fine.t[-1])
            self._last_delta = float(fine.delta[-1])
        if n:
            self._publish_live(s)
            if self._out.wanted('spectrum'):
                spec = self._spectrum.feed(float(s.t[-1]), s.acc, cfg.sample_rate)
                if spec is not None:
                    self._out.emit('spectrum', spec[1], spec[0])

    def _emit_clock_ticks(self, t_end: float, rate: float) -> None:
        k_end = math.floor(t_end * rate + 1e-9)
        if k_end < self._next_clock:
            return
        ks = np.arange(self._next_clock, k_end + 1, dtype=np.int64)
        stamps = np.rint(ks * (1e9 / rate)).astype(np.int64)
        self._out.emit_many('clock', self._enc_clock.encode(stamps), stamps)
        self._next_clock = k_end + 1

    def _publish_daq(self, chunk: Chunk, stamp: int) -> None:
        """The fine grid through the DAQ chain; a diverged chunk restarts the DAQ (its huge
        values would ring through the filter for milliseconds)."""
        fine = chunk.samples
        if chunk.diverged:
            self.restart_filters()
            fine = every(fine, slice(0, 0))
        out = None
        if len(fine):
            try:
                out = self._daq.push(float(fine.t[0]), daq_inputs(
                    fine, self._daq.config, self._housing, self._sim))
            except ValueError as exc:
                self._log.error(f'DAQ restarted: {exc}', throttle_duration_sec=WARN_THROTTLE_S)
                self.restart_filters()
        if out is None:
            t = np.empty(0)
            values = np.empty((0, self._daq.n_channels))
        else:
            t, values = out.t, out.values
        cols = {'t': t}
        for j, name in enumerate(self._daq.channel_names):
            cols[name] = values[:, j]
        self._out.emit('daq', self._clouds['daq'].encode(stamp, cols), stamp)
        self.totals['daq_samples_published'] += len(t)
        if out is not None and len(t) and self._levels is not None \
                and self._out.wanted('vibration_levels'):
            self._publish_levels(out.index0, values)

    def _publish_levels(self, index0: int, values: np.ndarray) -> None:
        """Completed windows of the accelerometer channels -> ~/vibration_levels."""
        ends, levels = self._levels.push(index0, values[:, self._accel])
        if len(ends):
            st = messages.to_ns(self._daq.time_of(ends))
            rows = levels.reshape(len(ends), -1)
            self._out.emit_many('vibration_levels', self._enc_levels.encode(st, rows), st)

    def _publish_live(self, s: Samples) -> None:
        live = self._live
        if live is None:
            return
        b = live.push(s)
        if not len(b):
            return
        st = messages.to_ns(b.t)
        v = b.values
        emit = self._out.emit_many
        emit('mesh_state', self._enc_state.encode(
            st, v[:, _LIVE['delta']], v[:, _LIVE['delta_dot']], v[:, _LIVE['mesh_force']]), st)
        i = _LIVE['gear_force_x']
        emit('mesh_force', self._enc_force.encode(st, v[:, i:i + 3]), st)
        i = _LIVE['pinion_accel_x']
        emit('pinion_accel', self._enc_pinion.encode(st, v[:, i:i + 3]), st)
        i = _LIVE['gear_accel_x']
        emit('gear_accel', self._enc_gear.encode(st, v[:, i:i + 3]), st)
        self.totals['live_samples_published'] += len(st)

    def _publish_events(self, chunk: Chunk, stamp: int) -> None:
        ev = chunk.events
        order = np.argsort(ev.t, kind='stable')
        t, kind, channel = ev.t[order], ev.kind[order], ev.channel[order]
        velocity, position = ev.velocity[order], ev.position[order]
        # Mesh events cross +-b exactly; for bearing events interpolate delta linearly in the
        # fine samples (including the previous chunk's last one).
        delta = position.copy()
        bearing = (channel != 0) | np.isin(kind, TACHO_KINDS)
        if bearing.any():
            st, sd = chunk.samples.t, chunk.samples.delta
            if math.isfinite(self._last_t):
                st = np.concatenate(([self._last_t], st))
                sd = np.concatenate(([self._last_delta], sd))
            if len(st):
                delta[bearing] = np.interp(t[bearing], st, sd)
        self._out.emit('events', self._clouds['events'].encode(stamp, {
            't': t, 'velocity': velocity, 'position': position, 'delta': delta,
            'kind': kind, 'channel': channel}), stamp)
        self.totals['events_published'] += len(t)
        if len(t):
            codes, counts = np.unique(kind, return_counts=True)
            for code, c in zip(codes.tolist(), counts.tolist()):
                self.kind_totals[KIND_NAMES[code]] += c
