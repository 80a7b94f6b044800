"""The ``gear_dyn`` node: integrates the gear-pair model in real time and streams it.

Layout follows ros2/examples: a Node subclass plus ``main()``.  All work runs in the node's
single-threaded executor: a timer integrates one chunk of simulation time per
``Simulator.advance`` call and paces it against the wall clock, so parameter changes (also
executor callbacks) always land between two chunks, at a step boundary.  Every outgoing
message is serialised once (numpy CDR, see messages.py and cloud.py) and the same bytes go to
the publisher and to every registered sink (the in-process recorder, Foxglove).

One engine, two grids (docs/stream.md): the Simulator samples at daq_oversampling x daq_rate;
the lossless ``~/samples`` block is every stride-th fine sample (bit for bit a direct
``Simulator(sample_rate)`` run), the ``~/daq`` channels are the fine grid through the
anti-alias DAQ chain, and the live streams are the block through the same kind of filter.
Every batched topic sends one PointCloud2 per chunk, empty ones included.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields
import math
import signal
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_parameter_events
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time

from ..encoders import cloud, frames, messages
from . import diagnostics, startup
from .. import parameters
from .status_line import event_rates, format_status, Status
from ... import contract
from ...model import Chunk, GearParams, KIND_NAMES, PARAM_NAMES, pinion_torque
from ...model import Samples, Simulator, STRUCTURAL
from ...model.shafts import TACHO_KINDS
from ...model import spec as model_spec
from ...model.derived import f_m_from_torque
from ...model.params_file import default_params_file
from ...sensors.daq import ChannelSpec, channel_inputs, Daq, DaqConfig
from ...sensors.live import LIVE_CHANNELS, LiveStreams
from ..foxglove.bridge import FoxgloveBridge
from ..foxglove.spectrum import SpectrumStream
from .recording_control import RecordingControl
from .scenario_driver import ScenarioDriver
from .shaft_stream import ShaftStream
from ..settings import FoxgloveParameters, MAX_BLOCK_POINTS, NodeSettings, RecordingSettings
from ..settings import TORQUE_RTOL
from .sinks import Sink
from ..typed_reading import message_class, qos_profile  # noqa: F401 (message_class re-exported)

# Wall-time budget of one timer callback, so services and diagnostics stay responsive.
TICK_BUDGET_S = 0.03
FAST_TICK_BUDGET_S = 0.03
# Most RK4 steps in one Simulator.advance call (~10 ms on a current core): a heavy parameter
# set (many steps per period, high omega_h) is worked off in pieces between which the executor
# answers services, and no allocation grows with the parameter values.
MAX_STEPS_PER_PIECE = 60_000
# ... and at most this much wall time by the measured cost of a step (a loaded machine runs
# fewer steps per piece), so that a tick never stretches past about TICK_BUDGET_S.
PIECE_WALL_S = 0.015
# Behind the wall clock by more than this (wall seconds) = give up catching up: re-anchor
# the pacing (no sample is dropped; simulation time just runs slower) and warn.
MAX_LAG_WALL_S = 0.5
WARN_THROTTLE_S = 5.0
# A set that diverges right after every reset gives many resets per chunk; bound the work.
MAX_RESETS_PER_CHUNK = 1000

RCLError = _rclpy.RCLError
# Every parameter of the node, by specification (model/spec.py): declared in this order.
SETTINGS = (GearParams, NodeSettings, RecordingSettings, FoxgloveParameters)
NODE_SPECS = model_spec.specs(NodeSettings)


@dataclass(frozen=True)
class _Plan:
    """A validated change of the model and node settings, ready to apply."""

    gear: GearParams
    cfg: NodeSettings
    gear_names: Tuple[str, ...]
    node_names: Tuple[str, ...]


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


def daq_fields(config: DaqConfig) -> Tuple[Tuple[str, str], ...]:
    """(name, unit) of the ~/daq cloud's channel fields: one synchronous record per sample."""
    return tuple((c.name, c.unit) for c in config.channels)


CLOUD_KEYS = ('samples', 'poincare', 'events', 'daq')
_LIVE = {name: i for i, (name, _) in enumerate(LIVE_CHANNELS)}


def every(samples: Samples, sel: slice) -> Samples:
    """Every field of ``samples`` sliced the same way (the block out of the fine grid)."""
    return type(samples)(**{f.name: getattr(samples, f.name)[sel] for f in fields(samples)})


def _warm_up(cfg: Optional[NodeSettings] = None) -> None:
    """Load (or compile, first run after a build) the numba kernels (model, DAQ and live
    filters) before pacing starts and before the services answer."""
    cfg = cfg or NodeSettings()
    chunk = Simulator(GearParams(), sample_rate=cfg.fine_rate).advance(2e-4)
    Daq(daq_config(cfg)).push(float(chunk.samples.t[0]),
                              channel_inputs(chunk.samples, daq_config(cfg).channels))
    if cfg.live_rate > 0:
        stride = cfg.block_stride
        LiveStreams(cfg.sample_rate, cfg.live_rate).push(every(chunk.samples,
                                                               slice(0, None, stride)))


class SimNode(Node):
    """Real-time gear-pair simulation streaming standard ROS 2 messages."""

    names = frozenset(PARAM_NAMES + parameters.NODE_PARAM_NAMES)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(contract.NODE_NAME, **kwargs)
        self._sinks: Tuple[Sink, ...] = ()
        parameters.declare(self, SETTINGS)
        self._types = parameters.expected_types((GearParams, NodeSettings))
        # -p scenario:=...: its values at t = 0 become the start parameters (bad file: exit 2)
        self._scenario = ScenarioDriver(self)
        gear, self._cfg = self._initial_load(parameters.read(self, GearParams),
                                             parameters.read(self, NodeSettings))
        _warm_up(self._cfg)
        self._sim = Simulator(gear, sample_rate=self._cfg.fine_rate, events=True,
                              divergence_limit=parameters.effective_limit(
                                  gear, self._cfg.divergence_limit))

        self._pubs: Dict[str, Any] = {}
        self._meta: Dict[str, tuple] = {}
        for key, (topic, type_name, spec) in contract.TOPICS.items():
            pub = self.create_publisher(
                message_class(type_name), topic, qos_profile(spec),
                qos_overriding_options=QoSOverridingOptions.with_default_policies())
            self._pubs[key] = pub
            self._meta[key] = (pub.topic_name, type_name, pub.qos_profile)
        # ~/spectrum: Hann FFT of the housing accelerations at 4 Hz of simulation time
        self._spectrum = SpectrumStream(self)
        self._pubs['spectrum'] = self._spectrum.publisher
        self._meta['spectrum'] = self._spectrum.meta

        pair, pinion, gear_frame = frames.frame_names(self._cfg.frame_prefix)
        self._enc_clock = messages.ClockEncoder()
        self._enc_state = messages.JointStateEncoder(pair, contract.JOINT_NAMES[0])
        self._enc_force = messages.WrenchEncoder(pair)
        self._enc_pinion = messages.ImuEncoder(pinion)
        self._enc_gear = messages.ImuEncoder(gear_frame)
        self._clouds = {
            'samples': cloud.CloudEncoder(pair, cloud.BLOCK_LAYOUT),
            'poincare': cloud.CloudEncoder(pair, cloud.POINCARE_LAYOUT),
            'events': cloud.CloudEncoder(pair, cloud.EVENT_LAYOUT),
        }
        self._clouds['daq'] = cloud.CloudEncoder(
            pair, cloud.daq_layout(daq_fields(daq_config(self._cfg))))
        # /tf_static: to DDS when tf2_msgs imports, always to every sink (also later ones)
        self._tf_data = frames.encode_tf_message(
            frames.static_transforms(gear, self._cfg.frame_prefix), stamp_ns=0)
        self._tf_qos = qos_profile(contract.TF_STATIC_QOS)
        self._tf_pub = None
        if frames.tf2_msgs_available():
            self._tf_pub = self.create_publisher(message_class(contract.TF_MESSAGE_TYPE),
                                                 contract.TF_STATIC, self._tf_qos)
            self._tf_pub.publish(self._tf_data)

        self._shafts = ShaftStream(self._sim, pair)     # ~/joint_states and tacho pulses
        self._daq_pristine = Daq(daq_config(self._cfg))
        self._daq = copy.deepcopy(self._daq_pristine)
        self._live: Optional[LiveStreams] = None
        self._live_pristine: Optional[Tuple[Tuple[float, float], LiveStreams]] = None
        self._new_live()
        self._fine_index = 0            # fine samples emitted (the fine grid never restarts)
        self._last_t = math.nan         # last emitted sample, for event delta interpolation
        self._last_delta = math.nan
        self._next_clock = 0            # index k of the next /clock tick k / clock_rate
        self._holding = False           # reached stop_time
        self._wall_per_step = 1e-7      # [s], measured while running
        self._stalled = False           # the rest state itself diverges: wait for a change
        self._from_rest = True          # no step made since the start or the last reset
        self._totals = {'samples_published': 0, 'blocks_published': 0, 'events_published': 0,
                        'poincare_published': 0, 'daq_samples_published': 0,
                        'live_samples_published': 0, 'divergences': 0, 'lag_resets': 0,
                        'daq_restarts': 0}
        self._messages = {key: 0 for key in self._pubs}     # messages sent per topic key
        self._kind_totals = {name: 0 for name in KIND_NAMES.values()}
        self._window = diagnostics.Window()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_wall = time.monotonic()
        self._wall0 = time.monotonic()
        self._sim0 = 0.0
        self._status_then = (time.monotonic(), 0.0, dict(self._kind_totals))
        self._status_regime = ''
        self._status_timer = None

        self.add_pre_set_parameters_callback(self._complete_load)
        self._router = parameters.ParameterRouter(self)
        self._router.add(self)
        self._router.add(self._scenario)
        self._router.on_committed(self._record_parameter_event)
        self._timer = self.create_timer(self._tick_period(), self._tick, clock=self._steady)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics,
                                             clock=self._steady)
        self._set_status_timer()
        self.get_logger().info(
            f'streaming at {self._cfg.sample_rate:g} Hz (lossless ~/samples), DAQ '
            f'{self._cfg.daq_rate:g} Hz (fine grid {self._cfg.fine_rate:g} Hz), live '
            f'{self._cfg.live_rate:g} Hz, real_time_factor {self._cfg.real_time_factor:g}; '
            f'omega_h {gear.omega_h:g}, f_m {gear.f_m:g} (pinion torque '
            f'{pinion_torque(gear):.4g} N m)')
        # record_* parameters and ~/start_recording, ~/stop_recording; closed by destroy_node()
        self.recording = RecordingControl(self, self._router, snapshot=self.parameter_snapshot,
                                          metadata=self._scenario.records)
        # foxglove_* parameters and the optional Foxglove server (a sink); closed by destroy_node()
        self.foxglove = FoxgloveBridge(self, self._router)

    # -- public API for in-process consumers (the recorder) ---------------------------------
    def add_sink(self, sink: Sink) -> None:
        """``sink.write_many(topic, type_name, qos, datas, stamps_ns)`` gets every message.

        It gets /tf_static first, as rosbag2 records a latched topic when it starts.
        """
        self._sinks = self._sinks + (sink,)
        if getattr(sink, 'wants', None) is None or sink.wants(contract.TF_STATIC):
            try:
                sink.write_many(contract.TF_STATIC, contract.TF_MESSAGE_TYPE, self._tf_qos,
                                (self._tf_data,), (0,))
            except Exception as exc:  # noqa: BLE001 - a broken sink must not stop streaming
                self.get_logger().error(f'sink {sink!r} failed on /tf_static: {exc!r}; '
                                        'removed')
                self.remove_sink(sink)
                _close_quietly(sink)

    def remove_sink(self, sink: Sink) -> None:
        self._sinks = tuple(s for s in self._sinks if s is not sink)

    def publisher_qos(self, key: str) -> QoSProfile:
        return self._meta[key][2]

    def topic_name(self, key: str) -> str:
        """Absolute name of an contract.TOPICS key, as published."""
        return self._meta[key][0]

    @property
    def message_totals(self) -> Dict[str, int]:
        """Messages sent so far per topic key (what /diagnostics reports as messages_<key>)."""
        return dict(self._messages)

    @property
    def tf_static_data(self) -> bytes:
        """The /tf_static TFMessage CDR the sinks get."""
        return self._tf_data

    def parameter_snapshot(self) -> Dict[str, Any]:
        return parameters.snapshot(self)

    @property
    def simulator(self) -> Simulator:
        return self._sim

    # -- emission ----------------------------------------------------------------------------
    def _emit(self, key: str, data: bytes, stamp_ns: int) -> None:
        """The one exit of every message: publish the bytes, then the same bytes to sinks."""
        self._pubs[key].publish(data)
        self._messages[key] += 1
        if self._sinks:
            self._to_sinks(key, (data,), (stamp_ns,))

    def _wanted(self, key: str) -> bool:
        """Anyone to send ``key`` to?  (Skips encoding what nobody takes.)"""
        if self._pubs[key].get_subscription_count() > 0:
            return True
        topic = self._meta[key][0]      # a sink may say it does not want a topic right now
        return any(getattr(s, 'wants', None) is None or s.wants(topic) for s in self._sinks)

    def _emit_many(self, key: str, datas: Sequence[bytes], stamps_ns: np.ndarray) -> None:
        pub = self._pubs[key]
        publish = pub.publish
        for data in datas:
            publish(data)
        self._messages[key] += len(datas)
        if self._sinks:
            self._to_sinks(key, datas, stamps_ns.tolist())

    def _to_sinks(self, key: str, datas: Sequence[bytes], stamps: Sequence[int]) -> None:
        self._write_sinks(*self._meta[key], datas, stamps)

    def _write_sinks(self, topic: str, type_name: str, qos: QoSProfile,
                     datas: Sequence[bytes], stamps: Sequence[int]) -> None:
        for sink in self._sinks:
            try:
                sink.write_many(topic, type_name, qos, datas, stamps)
            except Exception as exc:  # noqa: BLE001 - a broken sink must not stop streaming
                self.get_logger().error(f'sink {sink!r} failed on {topic}: {exc!r}; removed')
                self.remove_sink(sink)
                _close_quietly(sink)

    def _emit_clock_ticks(self, t_end: float) -> None:
        rate = self._cfg.clock_rate
        k_end = math.floor(t_end * rate + 1e-9)
        if k_end < self._next_clock:
            return
        ks = np.arange(self._next_clock, k_end + 1, dtype=np.int64)
        stamps = np.rint(ks * (1e9 / rate)).astype(np.int64)
        self._emit_many('clock', self._enc_clock.encode(stamps), stamps)
        self._next_clock = k_end + 1

    def _publish_chunk(self, chunk: Chunk) -> None:
        """Clock ticks up to the chunk end first, then one cloud per batched topic (always,
        empty ones included, all stamped with the chunk's start), then the live streams."""
        self._emit_clock_ticks(chunk.t_end)
        stamp = int(messages.to_ns(np.array([chunk.t_start]))[0])
        fine = chunk.samples
        stride = self._cfg.block_stride
        s = every(fine, slice((-self._fine_index) % stride, None, stride))
        self._fine_index += len(fine)
        n = len(s)
        self._emit('samples', self._clouds['samples'].encode(stamp, cloud.block_columns(s)),
                   stamp)
        self._totals['samples_published'] += n
        self._totals['blocks_published'] += 1
        self._publish_daq(chunk, stamp)
        d = self._sim.derived
        p = chunk.poincare
        self._emit('poincare', self._clouds['poincare'].encode(
            stamp, cloud.poincare_columns(p, d.b_c, d.omega_n)), stamp)
        self._totals['poincare_published'] += len(p)
        self._publish_events(chunk, stamp)
        if len(fine):
            self._last_t = float(fine.t[-1])
            self._last_delta = float(fine.delta[-1])
        if n:
            self._publish_live(s)
            if self._wanted('spectrum'):
                spec = self._spectrum.feed(float(s.t[-1]), s.acc, self._cfg.sample_rate)
                if spec is not None:
                    self._emit('spectrum', spec[1], spec[0])

    def _publish_daq(self, chunk: Chunk, stamp: int) -> None:
        """The fine grid through the DAQ chain; a diverged chunk restarts the DAQ (its huge
        values would ring through the filter for milliseconds)."""
        fine = chunk.samples
        if chunk.diverged:
            self._restart_filters()
            fine = fine.__class__(**{f.name: getattr(fine, f.name)[:0] for f in fields(fine)})
        out = None
        if len(fine):
            try:
                out = self._daq.push(float(fine.t[0]), channel_inputs(fine,
                                                                      self._daq.config.channels))
            except ValueError as exc:
                self.get_logger().error(f'DAQ restarted: {exc}',
                                        throttle_duration_sec=WARN_THROTTLE_S)
                self._restart_filters()
        if out is None:
            t = np.empty(0)
            values = np.empty((0, self._daq.n_channels))
        else:
            t, values = out.t, out.values
        cols = {'t': t}
        for j, name in enumerate(self._daq.channel_names):
            cols[name] = values[:, j]
        self._emit('daq', self._clouds['daq'].encode(stamp, cols), stamp)
        self._totals['daq_samples_published'] += len(t)

    def _restart_filters(self) -> None:
        """Fresh DAQ and live filters (copies of pristine ones: designing costs ~0.1 s, and a
        diverging set restarts them every chunk)."""
        self._daq = copy.deepcopy(self._daq_pristine)
        self._new_live()
        self._totals['daq_restarts'] += 1

    def _new_live(self) -> None:
        cfg = self._cfg
        if cfg.live_rate <= 0:
            self._live = None
            return
        key = (cfg.sample_rate, cfg.live_rate)
        if self._live_pristine is None or self._live_pristine[0] != key:
            self._live_pristine = (key, LiveStreams(cfg.sample_rate, cfg.live_rate))
        self._live = copy.deepcopy(self._live_pristine[1])

    def _publish_live(self, s: Samples) -> None:
        live = self._live
        if live is None:
            return
        b = live.push(s)
        if not len(b):
            return
        st = messages.to_ns(b.t)
        v = b.values
        self._emit_many('mesh_state', self._enc_state.encode(
            st, v[:, _LIVE['delta']], v[:, _LIVE['delta_dot']], v[:, _LIVE['mesh_force']]), st)
        i = _LIVE['gear_force_x']
        self._emit_many('mesh_force', self._enc_force.encode(st, v[:, i:i + 3]), st)
        i = _LIVE['pinion_accel_x']
        self._emit_many('pinion_accel', self._enc_pinion.encode(st, v[:, i:i + 3]), st)
        i = _LIVE['gear_accel_x']
        self._emit_many('gear_accel', self._enc_gear.encode(st, v[:, i:i + 3]), st)
        self._totals['live_samples_published'] += len(st)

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
        self._emit('events', self._clouds['events'].encode(stamp, {
            't': t, 'velocity': velocity, 'position': position, 'delta': delta,
            'kind': kind, 'channel': channel}), stamp)
        self._totals['events_published'] += len(t)
        if len(t):
            codes, counts = np.unique(kind, return_counts=True)
            for code, c in zip(codes.tolist(), counts.tolist()):
                self._kind_totals[KIND_NAMES[code]] += c

    # -- the work loop ------------------------------------------------------------------------
    def _tick_period(self) -> float:
        rtf = self._cfg.real_time_factor
        if rtf <= 0:
            return 0.001
        return min(max(self._cfg.chunk_duration / rtf, 0.001), 0.1)

    def _rebase(self) -> None:
        """Anchor the pacing at now: sim time t maps to wall time now + (t - t_now) / rtf."""
        self._wall0 = time.monotonic()
        self._sim0 = self._sim.t

    def _chunk_length(self) -> Optional[float]:
        """Simulation time of the next piece: a chunk, cut to a bounded amount of work."""
        cfg = self._cfg
        gear = self._sim.params
        per_step = self._sim.derived.mesh_period / gear.steps_per_period     # [s]
        steps = min(MAX_STEPS_PER_PIECE, max(1000, PIECE_WALL_S / self._wall_per_step))
        length = min(cfg.chunk_duration, steps * per_step, MAX_BLOCK_POINTS / cfg.fine_rate)
        stop = cfg.stop_time
        if stop > 0:
            left = stop - self._sim.t
            if left <= 1e-12:
                return None
            length = min(length, left)
        return length

    def _tick(self) -> None:
        if self._cfg.paused or self._stalled:
            self._rebase()
            return
        rtf = self._cfg.real_time_factor
        start = time.monotonic()
        deadline = start + (TICK_BUDGET_S if rtf > 0 else FAST_TICK_BUDGET_S)
        due = math.inf
        while True:
            self._scenario.apply_due()          # scripted changes due now, via the router
            length = self._chunk_length()
            if length is None:
                if not self._holding:
                    self._holding = True
                    self.get_logger().info(f'holding at stop_time {self._cfg.stop_time:g} s')
                self._rebase()
                return
            self._holding = False
            if rtf > 0:
                due = self._sim0 + (time.monotonic() - self._wall0) * rtf
                if self._sim.t >= due:
                    break
            t0 = time.monotonic()
            steps = self._advance(length, deadline)
            t1 = time.monotonic()
            if steps > 0:       # wall time of one step, smoothed over the last pieces
                self._wall_per_step += 0.3 * ((t1 - t0) / steps - self._wall_per_step)
            if (self._stalled or not self.context.ok()
                    or t1 + (t1 - t0) >= deadline):  # the next piece would overrun the tick
                break
        if rtf > 0 and math.isfinite(due):
            lag = (due - self._sim.t) / rtf
            if lag > self._cfg.chunk_duration / rtf:
                self._window.behind += 1
            if lag > MAX_LAG_WALL_S:
                self._totals['lag_resets'] += 1
                self._window.lag_resets += 1
                self._rebase()
                achieved = self._achieved_factor()
                self.get_logger().warn(
                    f'cannot keep up: achieved real-time factor {achieved:.3g} of '
                    f'{rtf:g} requested; simulation time runs slower (no samples dropped)',
                    throttle_duration_sec=WARN_THROTTLE_S)

    def _achieved_factor(self) -> float:
        wall = time.monotonic() - self._diag_wall
        return self._window.sim_seconds / wall if wall > 0 else 0.0

    def _advance(self, length: float, deadline: float = math.inf) -> int:
        """One piece, published as one chunk: normally one ``Simulator.advance``; a scenario
        cuts it at its boundaries and sets its changes in between (ros/scenario_driver.py),
        so a 1 ms ramp does not multiply the clouds per second."""
        target = self._sim.t + length
        want = self._wanted('joint_states')
        parts, joints, stamps = [], [], []
        while True:
            part = self._integrate(self._scenario.limit(target - self._sim.t), deadline)
            part, datas, st = self._shafts.process(part, self._sim, self._cfg.live_rate, want)
            parts.append(part)
            joints += datas
            stamps.append(st)
            if (target - self._sim.t <= 1e-12 or self._stalled or part.steps == 0
                    or time.monotonic() >= deadline):
                break
            self._scenario.apply_due()
        chunk = merge_chunks(parts)
        self._window.add(chunk)
        self._publish_chunk(chunk)
        if joints:
            self._emit_many('joint_states', joints, np.concatenate(stamps))
        return chunk.steps

    def _integrate(self, length: float, deadline: float) -> Chunk:
        """``Simulator.advance``; a divergence resets and goes on.

        A set that diverges again right after every reset ends the piece at ``deadline`` (or
        after MAX_RESETS_PER_CHUNK resets); the next tick goes on from there.
        """
        chunk = self._sim.advance(length)
        self._from_rest &= chunk.steps == 0
        if chunk.diverged:
            parts = [chunk]
            target = chunk.t_start + length
            while chunk.diverged and not self._on_divergence(chunk):
                left = target - self._sim.t
                if (left <= 1e-12 or len(parts) >= MAX_RESETS_PER_CHUNK
                        or time.monotonic() >= deadline):
                    break
                chunk = self._sim.advance(left)
                self._from_rest &= chunk.steps == 0
                parts.append(chunk)
            chunk = merge_chunks(parts)
        return chunk

    def _on_divergence(self, chunk: Chunk) -> bool:
        """Report, reset to static equilibrium; True if no progress is possible at all."""
        self._totals['divergences'] += 1
        self._window.divergences += 1
        # A piece may end just before the diverging step, so that the next one diverges at
        # once: only a divergence in the first step after a (re)start from rest is a stall.
        stalled = chunk.steps == 0 and self._from_rest
        if stalled:
            # Diverges in the first step from the rest state: wait for a parameter change.
            self._stalled = True
            self._window.stalls += 1
        self.get_logger().error(
            f'numerical divergence at t = {self._sim.t:.6f} s (|state| beyond '
            f'{self._cfg.divergence_limit:g} b_c or not finite); state reset to static '
            f'equilibrium; parameters: {self._sim.params.to_dict()}',
            throttle_duration_sec=WARN_THROTTLE_S)
        self._sim.reset()
        self._from_rest = True
        return stalled

    # -- parameters (one validation path: ParameterRouter) --------------------------------
    def prepare(self, changes: Dict[str, Parameter]) -> _Plan:
        """Validate model and node-setting changes on copies (ValueError with the reason)."""
        parameters.check_types(changes.values(), self._types)
        values = {name: parameters.plain(p.value) for name, p in changes.items()}
        gear_kw = {k: v for k, v in values.items() if k in PARAM_NAMES}
        node_kw = {k: v for k, v in values.items() if k not in PARAM_NAMES}
        gear = self._sim.params
        for name in sorted(gear_kw):
            if name in STRUCTURAL and gear_kw[name] != getattr(gear, name):
                raise ValueError(f'{name} is structural: read-only while the node runs')
        for name in sorted(node_kw):
            if (NODE_SPECS[name].read_only
                    and node_kw[name] != getattr(self._cfg, name)):
                raise ValueError(f'{name} is read-only while the node runs')
        new_gear = gear.with_changes(**gear_kw)
        new_cfg = self._cfg.with_changes(**node_kw)
        if gear_kw or 'pinion_torque' in node_kw:
            # _complete_load put both in every request that changes the load; check them
            check_load(new_gear, new_cfg.pinion_torque)
        return _Plan(new_gear, new_cfg, tuple(gear_kw), tuple(node_kw))

    def _initial_load(self, gear: GearParams, cfg: NodeSettings
                      ) -> Tuple[GearParams, NodeSettings]:
        """f_m and pinion_torque at start-up: one given explicitly sets the other; both given
        and inconsistent is an error (ValueError, exit 2)."""
        given = getattr(self, '_parameter_overrides', {})
        torque_given = 'pinion_torque' in given
        f_m_given = 'f_m' in given and gear.f_m != GearParams().f_m
        if torque_given and not f_m_given:
            gear = gear.with_changes(f_m=f_m_from_torque(gear, cfg.pinion_torque))
        elif torque_given:
            check_load(gear, cfg.pinion_torque)
        torque = pinion_torque(gear)
        if cfg.pinion_torque != torque:
            cfg = cfg.with_changes(pinion_torque=torque)
        self.set_parameters([Parameter('f_m', value=gear.f_m),
                             Parameter('pinion_torque', value=torque)])
        return gear, cfg

    def _complete_load(self, params: List[Parameter]) -> List[Parameter]:
        """Pre-set callback: a request that changes the load (f_m, pinion_torque or a model
        parameter the torque depends on) carries both, consistent, so both read back."""
        names = {p.name for p in params}
        has_torque, has_f_m = 'pinion_torque' in names, 'f_m' in names
        if has_torque and has_f_m:
            return params               # prepare checks that they agree
        try:
            gear_kw = {p.name: parameters.plain(p.value) for p in params
                       if p.name in PARAM_NAMES}
            if has_torque:
                torque = parameters.plain(next(p for p in params
                                               if p.name == 'pinion_torque').value)
                gear = self._sim.params.with_changes(**gear_kw)
                return list(params) + [Parameter('f_m', value=f_m_from_torque(gear, torque))]
            if gear_kw:
                torque = pinion_torque(self._sim.params.with_changes(**gear_kw))
                if torque != self._cfg.pinion_torque:
                    return list(params) + [Parameter('pinion_torque', value=torque)]
        except (ValueError, TypeError, StopIteration):
            pass                        # prepare gives the reason
        return params

    def commit(self, plan: _Plan) -> None:
        """Apply a prepared change at the next step boundary (no second validation)."""
        old = self._cfg
        if plan.gear_names:
            self._sim.apply_params(plan.gear)
            self._sim.divergence_limit = parameters.effective_limit(plan.gear,
                                                                    self._cfg.divergence_limit)
        self._cfg = cfg = plan.cfg
        if cfg.sample_rate != old.sample_rate or cfg.live_rate != old.live_rate:
            self._new_live()            # the block grid (or the live rate) changed
        if cfg.status_period != old.status_period:
            self._set_status_timer()
        if cfg.clock_rate != old.clock_rate:
            self._next_clock = math.floor(self._sim.t * cfg.clock_rate + 1e-9) + 1
        if (cfg.real_time_factor != old.real_time_factor
                or cfg.chunk_duration != old.chunk_duration):
            self._timer.timer_period_ns = int(self._tick_period() * 1e9)
            self._timer.reset()
        self._stalled = False
        if self._scenario.applying:     # scripted: no re-anchoring, no INFO line per update
            return
        self._rebase()
        self.get_logger().info('parameters set: ' + ', '.join(
            f'{name}={getattr(plan.gear if name in PARAM_NAMES else cfg, name)}'
            for name in plan.gear_names + plan.node_names))

    def _record_parameter_event(self, params: List[Parameter]) -> None:
        """The accepted change as a ParameterEvent to the sinks (stamped in simulation time)."""
        if not self._sinks:
            return
        stamp_ns = int(messages.to_ns(np.array([self._sim.t]))[0])
        changed = [(p.name, p.type_.value, _event_value(p)) for p in params]
        data = messages.encode_parameter_event(stamp_ns, self.get_fully_qualified_name(),
                                               changed=changed)
        self._write_sinks(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                          qos_profile_parameter_events, (data,), (stamp_ns,))

    def destroy_node(self) -> None:
        """Finish the recording and close every sink before the node goes away."""
        for part in ('foxglove', 'recording'):      # absent if __init__ failed early
            if getattr(self, part, None) is not None:
                getattr(self, part).close()
        for sink in self._sinks:
            self.remove_sink(sink)
            _close_quietly(sink)
        super().destroy_node()

    # -- diagnostics --------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        gear = self._sim.params
        d = self._sim.derived
        info = {
            'sim_time_s': self._sim.t,
            'omega_h': gear.omega_h,
            'mesh_frequency_hz': d.mesh_frequency_hz,
            'f_m': gear.f_m,
            'static_mesh_load_n': gear.f_m * d.force_unit_mesh,
            'pinion_torque_nm': pinion_torque(gear),
            'lambda_e': gear.lambda_e,
            'epsilon': gear.epsilon,
            'zeta': gear.zeta,
            'divergence_limit_b_c': self._cfg.divergence_limit,
        }
        totals: Dict[str, Any] = dict(self._totals)
        totals.update({f'messages_{key}': n for key, n in self._messages.items()})
        totals.update({f'{name}_total': n for name, n in self._kind_totals.items()})
        totals['sample_rate_hz'] = self._cfg.sample_rate
        totals['live_rate_hz'] = self._cfg.live_rate
        totals['daq_rate_hz'] = self._cfg.daq_rate
        totals['fine_rate_hz'] = self._cfg.fine_rate
        stamp_ns = int(messages.to_ns(np.array([self._sim.t]))[0])
        msg = diagnostics.build(
            Time(nanoseconds=stamp_ns).to_msg(), self._window, now - self._diag_wall,
            self._cfg.real_time_factor, self._cfg.paused, self._holding, totals, info, d.b_c,
            contract.NODE_NAME, stalled=self._stalled)
        # Disk full, unwritable path: ERROR here and in the log.
        msg.status.append(diagnostics.extra_status('recording', contract.NODE_NAME,
                                                   *self.recording.status()))
        # Port in use, bad host: ERROR here and in the log.
        msg.status.append(diagnostics.extra_status('foxglove', contract.NODE_NAME,
                                                   *self.foxglove.status()))
        # Active faults and the scenario step (docs/nvh.md).
        msg.status.append(diagnostics.extra_status('ground truth', contract.NODE_NAME,
                                                   *self._scenario.status()))
        self._emit('diagnostics', serialize_message(msg), stamp_ns)
        self._status_regime = diagnostics.regime(self._window.mesh_kinds)
        self._window = diagnostics.Window()
        self._diag_wall = now

    # -- console status line (INFO: --ros-args --log-level warn silences it) ----------------
    def _set_status_timer(self) -> None:
        if self._status_timer is not None:
            self.destroy_timer(self._status_timer)
            self._status_timer = None
        if self._cfg.status_period > 0:
            self._status_timer = self.create_timer(self._cfg.status_period, self._log_status,
                                                   clock=self._steady)

    def status(self) -> Status:
        """What the console status line shows, since the previous line."""
        wall_then, sim_then, kinds_then = self._status_then
        now, sim_t = time.monotonic(), self._sim.t
        sim_s = sim_t - sim_then
        counts = [pub.get_subscription_count() for pub in self._pubs.values()]
        rec = self.recording.recorder if getattr(self, 'recording', None) else None
        state = ('stalled' if self._stalled else 'paused' if self._cfg.paused
                 else 'holding' if self._holding else '')
        out = Status(sim_time_s=sim_t, achieved_rtf=sim_s / max(now - wall_then, 1e-9),
                     target_rtf=self._cfg.real_time_factor, regime=self._status_regime,
                     event_rates=event_rates(self._kind_totals, kinds_then, sim_s),
                     subscribers=sum(counts), topics=sum(1 for c in counts if c),
                     recording_path=rec.path if rec is not None else None,
                     recording_bytes=rec.bytes_written if rec is not None else 0,
                     state=state)
        self._status_then = (now, sim_t, dict(self._kind_totals))
        return out

    def _log_status(self) -> None:
        self.get_logger().info(format_status(self.status()))


def check_load(gear: GearParams, torque: float) -> None:
    """ValueError unless ``torque`` [N m] is the pinion torque that ``gear.f_m`` stands for."""
    want = pinion_torque(gear)
    if not math.isclose(torque, want, rel_tol=TORQUE_RTOL, abs_tol=1e-12):
        raise ValueError(f'pinion_torque {torque:g} N m and f_m {gear.f_m:g} disagree (f_m '
                         f'{gear.f_m:g} is {want:.9g} N m); set one of them, or both '
                         f'consistently')


def _event_value(p: Parameter) -> Any:
    """A parameter's value as the ParameterEvent encoder takes it (bytes as ints)."""
    if p.type_ == Parameter.Type.BYTE_ARRAY:
        return [b[0] if isinstance(b, bytes) else int(b) for b in p.value]
    if p.type_ == Parameter.Type.NOT_SET:
        return None
    return p.value


def _close_quietly(sink: Sink) -> None:
    try:
        sink.close()
    except Exception:  # noqa: BLE001 - a broken sink is already being dropped
        pass


def _cat(items: list):
    """Concatenate Samples or Events dataclasses field by field."""
    first = items[0]
    if len(items) == 1:
        return first
    return type(first)(**{f.name: np.concatenate([getattr(x, f.name) for x in items])
                          for f in fields(first)})


def merge_chunks(parts: List[Chunk]) -> Chunk:
    """The pieces of one chunk split by divergence resets or scenario boundaries, as one
    chunk (one block)."""
    if len(parts) == 1:
        return parts[0]
    return Chunk(samples=_cat([c.samples for c in parts]),
                 poincare=_cat([c.poincare for c in parts]),
                 events=_cat([c.events for c in parts]),
                 t_start=parts[0].t_start, t_end=parts[-1].t_end,
                 steps=sum(c.steps for c in parts), diverged=any(c.diverged for c in parts))


def with_default_params_file(argv: List[str]) -> List[str]:
    """Put the installed config/gear_params.yaml first, so later files and -p override it."""
    path = default_params_file()
    try:
        open(path, 'rb').close()
    except OSError:
        return list(argv)
    return [argv[0], '--ros-args', '--params-file', path, '--'] + list(argv[1:])


def _node_name(argv: Sequence[str]) -> str:
    """The node name after a ``-r __node:=NAME`` remap, if any."""
    args = startup.ros_arguments(argv)
    for flag, value in zip(args, args[1:]):
        if flag in ('-r', '--remap') and value.startswith('__node:='):
            return value.split(':=', 1)[1]
    return contract.NODE_NAME


class _StopRequest:
    """SIGINT/SIGTERM set a flag; the spin loop ends and the node shuts down in order.

    Why not rclpy's own handlers: they invalidate the context at once, so closing the
    recording afterwards could no longer log to /rosout, and an exception raised inside a
    callback could interrupt a half-written chunk.  Until the spin loop starts (``starting``)
    there is no chunk to protect: a signal then ends start-up at once (KeyboardInterrupt),
    whatever it is reading or compiling.
    """

    def __init__(self) -> None:
        self.requested = False
        self.starting = True
        signal.signal(signal.SIGINT, self._handle)
        signal.signal(signal.SIGTERM, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        self.requested = True
        if self.starting:
            raise KeyboardInterrupt


def main(args: Optional[List[str]] = None) -> None:
    stop = _StopRequest()               # first: a signal during start-up ends it at once
    try:
        argv = with_default_params_file(sys.argv if args is None else args)
        checked = startup.check(argv, _node_name(argv), SETTINGS, ('use_sim_time',))
    except KeyboardInterrupt:
        return
    if checked.errors:
        stop.starting = False           # from here on a signal cannot change the outcome
        for reason in checked.errors:
            print(f'gear_dyn: bad parameters: {reason}', file=sys.stderr)
        sys.exit(2)
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except KeyboardInterrupt:
        return
    except RCLError as exc:             # what rcl refuses beyond the start-up check
        stop.starting = False
        print(f'gear_dyn: bad parameters: {exc}'.replace('\n', ' '), file=sys.stderr)
        sys.exit(2)
    node = None
    try:
        node = SimNode()
        for warning in checked.warnings:
            node.get_logger().warn(warning)
        if checked.unknown:
            node.get_logger().warn('unknown parameter(s) ignored: ' + ', '.join(
                f'{name} (from {checked.sources[name]})' for name in sorted(checked.unknown)))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        stop.starting = False
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok() and not stop.requested:
            raise
    except (ValueError, ParameterException) as exc:
        stop.starting = False
        print(f'gear_dyn: bad parameters: {exc}', file=sys.stderr)
        sys.exit(2)
    finally:
        stop.starting = False
        if node is not None:
            node.destroy_node()      # finishes the recording while /rosout still works
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
