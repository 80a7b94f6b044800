"""The one-line console status the node logs every few seconds of wall time (at INFO, so
``--ros-args --log-level warn`` silences it).

No rclpy here: :func:`format_status` is pure formatting of a :class:`Status`, and
:class:`StatusReporter` fills one from the parts' counts, taking the node only for its timer and
logger.  Event rates are per simulated second (the physics, independent of the achieved
real-time factor); the real-time factor is simulated seconds per wall second.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
import time
from typing import Any, Callable, Dict, List, Mapping, Optional

from ...dynamics.classify import impact_regime

# model.KIND_NAMES -> short labels for the console
SHORT_KINDS = {
    'drive_impact': 'drive', 'back_impact': 'back', 'drive_contact_loss': 'loss',
    'back_release': 'back_rel', 'bearing_contact': 'bearing', 'bearing_release': 'bearing_rel',
    'pinion_tacho': 'tacho1', 'gear_tacho': 'tacho2',
}


@dataclass(frozen=True)
class Status:
    sim_time_s: float
    achieved_rtf: float                 # simulated s per wall s over the last window
    target_rtf: float                   # the real_time_factor parameter (<= 0: as fast as can)
    regime: str = ''                    # classification label, '' if not known yet
    event_rates: Mapping[str, float] = field(default_factory=dict)   # kind -> events / sim s
    subscribers: int = 0                # DDS subscriptions over all our publishers
    topics: int = 0                     # publishers with at least one subscriber
    recording_path: Optional[str] = None
    recording_bytes: int = 0
    state: str = ''                     # '', 'paused', 'holding', 'stalled'


def si_rate(value: float) -> str:
    """14770 -> '14.8k', 7.0 -> '7', 0.25 -> '0.25'."""
    if not math.isfinite(value):
        return '?'
    v = abs(value)
    if v >= 1e6:
        return f'{value / 1e6:.3g}M'
    if v >= 1e3:
        return f'{value / 1e3:.3g}k'
    return f'{value:.3g}'


def si_bytes(n: int) -> str:
    """Decimal units, as file managers and `du --si` show them."""
    for unit, scale in (('GB', 1e9), ('MB', 1e6), ('kB', 1e3)):
        if n >= scale:
            return f'{n / scale:.1f} {unit}'
    return f'{int(n)} B'


def format_status(s: Status) -> str:
    """``t 12.500 s | RTF 0.98/1 | period-1 | events 22.2k/s: drive 7.4k back 7.4k ... |
    subs 3 on 2 topics | rec run.mcap 41.2 MB``."""
    parts = [f't {s.sim_time_s:.3f} s']
    target = f'{s.target_rtf:g}' if s.target_rtf > 0 else 'max'
    rtf = f'RTF {s.achieved_rtf:.2f}/{target}'
    if s.state:
        rtf += f' ({s.state})'
    parts.append(rtf)
    parts.append(s.regime or 'regime ?')
    # contact events only: the tacho pulses are the shafts' revolutions, not events of the
    # dynamics (their rate is omega_h omega_n / (2 pi z))
    rates = {k: v for k, v in s.event_rates.items() if v > 0 and not k.endswith('_tacho')}
    if rates:
        detail = ' '.join(f'{SHORT_KINDS.get(k, k)} {si_rate(v)}'
                          for k, v in sorted(rates.items(), key=lambda kv: -kv[1]))
        parts.append(f'events {si_rate(sum(rates.values()))}/s: {detail}')
    else:
        parts.append('no contact events')
    parts.append(f'subs {s.subscribers} on {s.topics} topic{"" if s.topics == 1 else "s"}')
    if s.recording_path:
        parts.append(f'rec {os.path.basename(s.recording_path)} {si_bytes(s.recording_bytes)}')
    else:
        parts.append('not recording')
    return ' | '.join(parts)


def event_rates(counts_now: Mapping[str, int], counts_before: Mapping[str, int],
                sim_seconds: float) -> dict:
    """Events per simulated second per kind between two snapshots of cumulative counts."""
    if not sim_seconds > 0:
        return {k: 0.0 for k in counts_now}
    return {k: (counts_now[k] - counts_before.get(k, 0)) / sim_seconds for k in counts_now}


class StatusReporter:
    """Logs :func:`format_status` every ``status_period`` wall seconds (0: never).

    ``run`` is the pacing (its ``stalled`` and ``holding``), ``kind_totals`` the cumulative
    event counts by kind name, ``recorder()`` the running recorder or None.  The regime and the
    event rates of a line come from the same events, those since the previous line: a regime
    taken from another window (the last /diagnostics one) said "no impact" next to 8.56 k drive
    impacts/s after a change of omega_h.
    """

    def __init__(self, node: Any, steady_clock: Any, sim: Any, settings: Callable[[], Any],
                 run: Any, kind_totals: Mapping[str, int],
                 subscriber_counts: Callable[[], List[int]],
                 recorder: Callable[[], Any]) -> None:
        self._node = node
        self._clock = steady_clock
        self._sim = sim
        self._settings = settings
        self._run = run
        self._kinds = kind_totals
        self._subscriber_counts = subscriber_counts
        self._recorder = recorder
        self._regime = ''               # of the last line that simulated anything
        self._then = (time.monotonic(), 0.0, dict(kind_totals))
        self._timer = None
        self.restart_timer()

    def restart_timer(self) -> None:
        """(Re)create the timer for the current status_period."""
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
        period = self._settings().status_period
        if period > 0:
            self._timer = self._node.create_timer(period, self.log, clock=self._clock)

    def status(self) -> Status:
        """What the console status line shows, since the previous line."""
        wall_then, sim_then, kinds_then = self._then
        now, sim_t = time.monotonic(), self._sim.t
        sim_s = sim_t - sim_then
        counts = self._subscriber_counts()
        cfg = self._settings()
        rec = self._recorder()
        state = ('stalled' if self._run.stalled else 'paused' if cfg.paused
                 else 'holding' if self._run.holding else '')
        if sim_s > 0:                   # paused or holding: the regime it stopped in
            self._regime = impact_regime(counts_since(self._kinds, kinds_then))
        out = Status(sim_time_s=sim_t, achieved_rtf=sim_s / max(now - wall_then, 1e-9),
                     target_rtf=cfg.real_time_factor, regime=self._regime,
                     event_rates=event_rates(self._kinds, kinds_then, sim_s),
                     subscribers=sum(counts), topics=sum(1 for c in counts if c),
                     recording_path=rec.path if rec is not None else None,
                     recording_bytes=rec.bytes_written if rec is not None else 0,
                     state=state)
        self._then = (now, sim_t, dict(self._kinds))
        return out

    def log(self) -> None:
        self._node.get_logger().info(format_status(self.status()))


def counts_since(counts_now: Mapping[str, int], counts_before: Mapping[str, int]
                 ) -> Dict[str, int]:
    """Events per kind between two snapshots of cumulative counts."""
    return {k: counts_now[k] - counts_before.get(k, 0) for k in counts_now}
