"""One /diagnostics window: what the pacing counts between two reports.

Its own module because both the pacing (which fills it) and the diagnostics report (which reads
and resets it) need it, and neither should import the other for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Dict

import numpy as np

from ...model import Chunk


@dataclass
class Window:
    """Accumulates one diagnostics window (reset after each report)."""

    sim_seconds: float = 0.0
    samples: int = 0
    blocks: int = 0
    events: int = 0
    kinds: Dict[int, int] = field(default_factory=dict)
    mesh_kinds: Dict[int, int] = field(default_factory=dict)
    divergences: int = 0
    stalls: int = 0
    behind: int = 0             # ticks that ended more than one chunk late
    lag_resets: int = 0         # times the pacing gave up catching up
    max_abs_delta: float = 0.0
    finite: bool = True
    started: float = field(default_factory=time.monotonic)     # wall clock [s] at the start

    def add(self, chunk: Chunk) -> None:
        self.sim_seconds += chunk.t_end - chunk.t_start
        n = len(chunk.samples)
        self.samples += n
        if n:
            self.blocks += 1
            d = chunk.samples.delta
            self.finite &= bool(np.isfinite(chunk.samples.raw).all())
            self.max_abs_delta = max(self.max_abs_delta, float(np.max(np.abs(d))))
        ev = chunk.events
        self.events += len(ev)
        if len(ev):
            kinds, counts = np.unique(ev.kind, return_counts=True)
            for k, c in zip(kinds.tolist(), counts.tolist()):
                self.kinds[k] = self.kinds.get(k, 0) + c
            mesh = ev.kind[ev.channel == 0]
            for k in mesh.tolist():
                self.mesh_kinds[k] = self.mesh_kinds.get(k, 0) + 1
