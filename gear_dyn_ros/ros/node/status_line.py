"""The one-line console status the node logs every few seconds of wall time (at INFO, so
``--ros-args --log-level warn`` silences it).

Pure formatting, no rclpy: the node fills a :class:`Status` from its own totals and calls
:func:`format_status`.  Event rates are per simulated second (the physics, independent of the
achieved real-time factor); the real-time factor is simulated seconds per wall second.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from typing import Mapping, Optional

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
