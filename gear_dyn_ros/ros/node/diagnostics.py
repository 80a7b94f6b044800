"""What the node reports on /diagnostics once per wall second, and how it judges it.

Two statuses, so a diagnostic aggregator can group them: ``gear_dyn: timing`` (requested vs
achieved real-time factor, what was published) and ``gear_dyn: dynamics`` (regime, impact
rates, excitation and load, numerical health).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Dict, List, Sequence, Tuple, TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.time import Time

from ... import contract
from ...dynamics.classify import impact_regime, REGIMES  # noqa: F401 (REGIMES re-exported)
from ...model import KIND_NAMES, pinion_torque
from ..encoders import messages, objects
from .window import Window  # noqa: F401 (re-exported: the report's input)

if TYPE_CHECKING:       # the parts it reads
    from ...model import Simulator
    from ..settings import NodeSettings
    from .emission import Emission
    from .pacing import Pacer
    from .publishing import ChunkPublisher

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR

# Achieved factor below this fraction of the requested one (over a window) = falling behind.
BEHIND_FRACTION = 0.95


def regime(kind_counts: Dict[int, int]) -> str:
    """Impact regime (``classify.impact_regime``) from the mesh event counts by kind code."""
    return impact_regime({KIND_NAMES[k]: c for k, c in kind_counts.items()})


def _kv(key: str, value) -> KeyValue:
    if isinstance(value, float):
        value = f'{value:.6g}'
    return KeyValue(key=key, value=str(value))


def build(stamp, window: Window, wall_seconds: float, requested_rtf: float, paused: bool,
          holding: bool, totals: Dict[str, int], gear: Dict[str, float], b_c: float,
          hardware_id: str, stalled: bool = False) -> DiagnosticArray:
    """The /diagnostics message for one window (``stamp``: builtin_interfaces/Time)."""
    achieved = window.sim_seconds / wall_seconds if wall_seconds > 0 else 0.0
    timing = DiagnosticStatus(name=f'{hardware_id}: timing', hardware_id=hardware_id)
    running = not paused and not holding and not stalled
    behind = running and requested_rtf > 0 and (
        achieved < BEHIND_FRACTION * requested_rtf or window.lag_resets > 0)
    if paused:
        timing.level, timing.message = OK, 'paused'
    elif stalled:
        timing.level, timing.message = ERROR, 'stalled: waiting for a parameter change'
    elif holding:
        timing.level, timing.message = OK, 'holding at stop_time'
    elif behind:
        timing.level = WARN
        timing.message = (f'falling behind: achieved real-time factor {achieved:.3g} of '
                          f'{requested_rtf:g} requested')
    else:
        timing.level = OK
        timing.message = ('as fast as possible' if requested_rtf == 0 else
                          f'real time x{requested_rtf:g}')
    values: List[KeyValue] = [
        _kv('real_time_factor_requested', float(requested_rtf)),
        _kv('real_time_factor_achieved', achieved),
        _kv('window_wall_s', wall_seconds),
        _kv('window_sim_s', window.sim_seconds),
        _kv('samples_in_window', window.samples),
        _kv('blocks_in_window', window.blocks),
        _kv('late_ticks_in_window', window.behind),
        _kv('lag_resets_in_window', window.lag_resets),
    ]
    values += [_kv(k, v) for k, v in totals.items()]
    timing.values = values

    dyn = DiagnosticStatus(name=f'{hardware_id}: dynamics', hardware_id=hardware_id)
    reg = regime(window.mesh_kinds)
    per_s = window.sim_seconds if window.sim_seconds > 0 else float('nan')
    if window.stalls or stalled:
        # Stays ERROR (not just for the window of the divergence) until a parameter changes.
        dyn.level, dyn.message = ERROR, ('stalled: the rest state itself diverges at these '
                                         'parameters; change a parameter to go on')
    elif window.divergences or not window.finite:
        dyn.level = ERROR
        dyn.message = (f'numerical divergence ({window.divergences} in window): state reset '
                       'to static equilibrium')
    else:
        dyn.level, dyn.message = OK, reg if running else f'{reg} (not running)'
    dvals = [_kv('regime', reg)]
    for code, name in KIND_NAMES.items():
        rate = window.kinds.get(code, 0) / per_s if window.sim_seconds > 0 else 0.0
        dvals.append(_kv(f'{name}_per_s', float(rate)))
    dvals += [
        _kv('events_in_window', window.events),
        _kv('divergences_in_window', window.divergences),
        _kv('state_finite', bool(window.finite)),
        _kv('max_abs_delta_over_b_c', window.max_abs_delta / b_c),
    ]
    dvals += [_kv(k, v) for k, v in gear.items()]
    dyn.values = dvals
    msg = DiagnosticArray(status=[timing, dyn])
    msg.header.stamp = stamp
    return msg


def extra_status(name: str, hardware_id: str, level: int, message: str,
                 values: Dict[str, str]) -> DiagnosticStatus:
    """A status contributed by another part of the node (e.g. the recorder): level 0/1/2."""
    return DiagnosticStatus(name=f'{hardware_id}: {name}', hardware_id=hardware_id,
                            level=(OK, WARN, ERROR)[min(max(int(level), 0), 2)],
                            message=message, values=[_kv(k, v) for k, v in values.items()])


# The timing totals in the order /diagnostics lists them (publishing's, then pacing's).
TOTALS = ('samples_published', 'blocks_published', 'events_published', 'poincare_published',
          'daq_samples_published', 'live_samples_published', 'divergences', 'lag_resets',
          'daq_restarts')


class Reporter:
    """Builds the node's /diagnostics message once per wall second from the parts' counts.

    Reads what the other parts publish about themselves (their ``totals``, the pacing's run
    state and window); ``extras`` are (name, ``status()``) pairs of the parts that report a
    status of their own (recording, Foxglove, the scenario's ground truth).
    """

    def __init__(self, node: Any, steady_clock: Any, emission: 'Emission', sim: 'Simulator',
                 settings: Callable[[], 'NodeSettings'], publishing: 'ChunkPublisher',
                 pacing: 'Pacer', extras: Sequence[Tuple[str, Callable[[], tuple]]]) -> None:
        self._out = emission
        self._sim = sim
        self._settings = settings
        self._publishing = publishing
        self._pacing = pacing
        self._extras = tuple(extras)
        self._timer = node.create_timer(1.0, self.publish, clock=steady_clock)

    def publish(self) -> None:
        now = time.monotonic()
        window = self._pacing.next_window(now)
        cfg, gear, d = self._settings(), self._sim.params, self._sim.derived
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
            'divergence_limit_b_c': cfg.divergence_limit,
        }
        counts = {**self._publishing.totals, **self._pacing.totals}
        totals: Dict[str, Any] = {key: counts[key] for key in TOTALS}
        totals.update({f'messages_{key}': n for key, n in self._out.message_totals.items()})
        totals.update({f'{name}_total': n for name, n in self._publishing.kind_totals.items()})
        totals['sample_rate_hz'] = cfg.sample_rate
        totals['live_rate_hz'] = cfg.live_rate
        totals['daq_rate_hz'] = cfg.daq_rate
        totals['fine_rate_hz'] = cfg.fine_rate
        stamp_ns = int(messages.to_ns(np.array([self._sim.t]))[0])
        msg = build(Time(nanoseconds=stamp_ns).to_msg(), window, now - window.started,
                    cfg.real_time_factor, cfg.paused, self._pacing.holding, totals, info, d.b_c,
                    contract.NODE_NAME, stalled=self._pacing.stalled)
        # Recording (disk full, unwritable path), Foxglove (port in use, bad host): ERROR here
        # and in the log; the ground truth: active faults and the scenario step (docs/nvh.md).
        for name, status in self._extras:
            msg.status.append(extra_status(name, contract.NODE_NAME, *status()))
        self._out.emit('diagnostics', objects.serialize(msg), stamp_ns)
