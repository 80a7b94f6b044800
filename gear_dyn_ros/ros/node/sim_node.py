"""The ``gear_dyn`` node: integrates the gear-pair model in real time and streams it.

Layout follows ros2/examples: a Node subclass (its ``main()`` is in cli/sim.py).  The class only
composes its parts, each owning its own data and given what it reads explicitly:

* :mod:`.emission`: publishers, sinks, the one exit of every message and its counts;
* :mod:`.publishing`: a chunk -> /clock ticks, the clouds, the live streams, the spectrum;
* :mod:`.pacing`: the timer's work loop against the wall clock, divergences;
* :mod:`.model_parameters`: validate and apply model and node settings, f_m <-> torque;
* :mod:`.diagnostics` and :mod:`.status_line`: /diagnostics and the console line;
* recording (:mod:`.recording_control`), Foxglove and the scenario driver.

All work runs in the node's single-threaded executor, so parameter changes (also executor
callbacks) always land between two chunks, at a step boundary.  Every outgoing message is
serialised once (numpy CDR, encoders/) and the same bytes go to the publisher and to every
registered sink (the in-process recorder, Foxglove).
"""

from __future__ import annotations

from typing import Any, Dict

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile

from .. import parameters
from ... import contract
from ...model import GearParams, pinion_torque, Simulator
from ..encoders import frames
from ..foxglove.bridge import FoxgloveBridge
from ..foxglove.spectrum import SpectrumStream
from ..settings import FoxgloveParameters, NodeSettings, RecordingSettings
from ..typed_reading import message_class  # noqa: F401 (re-exported)
from .diagnostics import Reporter
from .emission import Emission
from .model_parameters import initial_load, ModelParameters
from .pacing import Pacer
from .publishing import ChunkPublisher, warm_up
from .recording_control import RecordingControl
from .scenario_driver import ScenarioDriver
from .sinks import Sink
from .status_line import Status, StatusReporter

# Every parameter of the node, by specification (model/spec.py): declared in this order.
SETTINGS = (GearParams, NodeSettings, RecordingSettings, FoxgloveParameters)


class SimNode(Node):
    """Real-time gear-pair simulation streaming standard ROS 2 messages."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(contract.NODE_NAME, **kwargs)
        parameters.declare(self, SETTINGS)
        # -p scenario:=...: its values at t = 0 become the start parameters (bad file: exit 2)
        self.scenario = ScenarioDriver(self)
        gear, cfg = initial_load(self, parameters.read(self, GearParams),
                                 parameters.read(self, NodeSettings))
        warm_up(cfg)
        self._sim = sim = Simulator(gear, sample_rate=cfg.fine_rate, events=True,
                                    divergence_limit=parameters.effective_limit(
                                        gear, cfg.divergence_limit),
                                    bearing_seed=cfg.noise_seed)
        self.emission = Emission(self)
        # ~/spectrum: Hann FFT of the housing accelerations at 4 Hz of simulation time
        spectrum = SpectrumStream(self)
        self.emission.add('spectrum', spectrum.publisher, spectrum.meta)
        self.emission.latch_tf_static(frames.encode_tf_message(
            frames.static_transforms(gear, cfg.frame_prefix), stamp_ns=0))
        self.model = ModelParameters(self, sim, cfg, self.scenario, self.emission,
                                     self._follow_commit)
        settings = self.model.settings
        self.publishing = ChunkPublisher(self.emission, sim, settings, spectrum,
                                         self.get_logger())
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.add_pre_set_parameters_callback(self.model.complete_load)
        self._router = parameters.ParameterRouter(self)
        self._router.add(self.model)
        self._router.add(self.scenario)
        self._router.on_committed(self.model.parameter_event)
        self.pacing = Pacer(self, sim, settings, self.scenario, self.publishing, steady)
        self.diagnostics = Reporter(self, steady, self.emission, sim, settings,
                                    self.publishing, self.pacing, (
                                        ('recording', lambda: self.recording.status()),
                                        ('foxglove', lambda: self.foxglove.status()),
                                        ('ground truth', self.scenario.status)))
        self.status_line = StatusReporter(
            self, steady, sim, settings, self.pacing, self.publishing.kind_totals,
            self.emission.subscriber_counts, self._recorder)
        self.get_logger().info(
            f'streaming at {cfg.sample_rate:g} Hz (lossless ~/samples), DAQ '
            f'{cfg.daq_rate:g} Hz (fine grid {cfg.fine_rate:g} Hz), live '
            f'{cfg.live_rate:g} Hz, real_time_factor {cfg.real_time_factor:g}; '
            f'omega_h {gear.omega_h:g}, f_m {gear.f_m:g} (pinion torque '
            f'{pinion_torque(gear):.4g} N m)')
        # record_* parameters and ~/start_recording, ~/stop_recording; closed by destroy_node()
        self.recording = RecordingControl(self, self._router, snapshot=self.parameter_snapshot,
                                          metadata=self.scenario.records)
        # foxglove_* parameters and the optional Foxglove server (a sink); closed by destroy_node()
        self.foxglove = FoxgloveBridge(self, self._router)

    def _follow_commit(self, old: NodeSettings, cfg: NodeSettings, scripted: bool) -> None:
        """After a committed change: the parts whose grids, timers or anchor depend on it."""
        if cfg.sample_rate != old.sample_rate or cfg.live_rate != old.live_rate:
            self.publishing.new_live()      # the block grid (or the live rate) changed
        if cfg.status_period != old.status_period:
            self.status_line.restart_timer()
        if cfg.clock_rate != old.clock_rate:
            self.publishing.resync_clock()
        if (cfg.real_time_factor != old.real_time_factor
                or cfg.chunk_duration != old.chunk_duration):
            self.pacing.retime()
        self.pacing.resume()
        if not scripted:                    # scripted: no re-anchoring
            self.pacing.rebase()

    def _recorder(self) -> Any:
        return self.recording.recorder if getattr(self, 'recording', None) else None

    # -- public API for in-process consumers (the recorder, Foxglove, tests) -----------------
    def add_sink(self, sink: Sink) -> None:
        """``sink.write_many(topic, type_name, qos, datas, stamps_ns)`` gets every message.

        It gets /tf_static first, as rosbag2 records a latched topic when it starts.
        """
        self.emission.add_sink(sink)

    def remove_sink(self, sink: Sink) -> None:
        self.emission.remove_sink(sink)

    def publisher_qos(self, key: str) -> QoSProfile:
        return self.emission.publisher_qos(key)

    def topic_name(self, key: str) -> str:
        """Absolute name of a contract.TOPICS key, as published."""
        return self.emission.topic_name(key)

    @property
    def message_totals(self) -> Dict[str, int]:
        """Messages sent so far per topic key (what /diagnostics reports as messages_<key>)."""
        return self.emission.message_totals

    @property
    def tf_static_data(self) -> bytes:
        """The /tf_static TFMessage CDR the sinks get."""
        return self.emission.tf_static_data

    def parameter_snapshot(self) -> Dict[str, Any]:
        return parameters.snapshot(self)

    @property
    def simulator(self) -> Simulator:
        return self._sim

    @property
    def settings(self) -> NodeSettings:
        """The node settings in effect (read-only; change them as parameters)."""
        return self.model.settings()

    def status(self) -> Status:
        """What the console status line shows, since the previous line."""
        return self.status_line.status()

    def destroy_node(self) -> None:
        """Finish the recording and close every sink before the node goes away."""
        for part in ('foxglove', 'recording', 'emission'):  # absent if __init__ failed early
            if getattr(self, part, None) is not None:
                getattr(self, part).close()
        super().destroy_node()
