"""Offline driver: run a :class:`~gear_dyn_ros.scenario.format.Scenario` on the Simulator.

The run advances from one change to the next: chunks end on the scenario's update grid
``k * update_interval`` and at every jump (a step, the start or end of a sine or random term),
and the changes of :meth:`Scenario.changes_between` are applied there with
``Simulator.set_params``, i.e. at the first RK4 step boundary at or after that time (less than
one step late, never accumulating).  Values hold until the next boundary.  Given
the same scenario, parameters and starting state, the samples are the same bit for bit.

Reserved parameter names (:data:`gear_dyn_ros.scenario.build.RESERVED_FAULTS`, none today: the
seeded faults are model parameters now) would have no model: they are listed in
``ScenarioRun.unapplied`` (and a warning is issued), or refused with ``strict=True``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple
import warnings

import numpy as np

from ..model.lane_group import LaneGroup
from ..model.layout import ROW
from ..model.simulator import Chunk, Simulator
from .build import RESERVED_FAULTS
from .cursor import ScenarioCursor
from .format import Scenario


@dataclass
class ScenarioRun:
    """What a scenario run produced: the chunks and the changes applied (scenario time)."""

    chunks: List[Chunk] = field(default_factory=list)
    applied: List[Tuple[float, Dict[str, Any]]] = field(default_factory=list)
    unapplied: Tuple[str, ...] = ()
    t_offset: float = 0.0           # simulation time [s] at scenario time 0
    diverged: bool = False

    @property
    def raw(self) -> np.ndarray:
        """All kernel output rows, (n, layout.ROW)."""
        parts = [c.samples.raw for c in self.chunks]
        return np.concatenate(parts) if parts else np.empty((0, ROW))

    @property
    def t(self) -> np.ndarray:
        """Simulation time of each sample [s]."""
        parts = [c.samples.t for c in self.chunks]
        return np.concatenate(parts) if parts else np.empty(0)

    @property
    def acc(self) -> np.ndarray:
        """Housing (bearing) accelerations (n, 6) [m/s^2]."""
        parts = [c.samples.acc for c in self.chunks]
        return np.concatenate(parts) if parts else np.empty((0, 6))


class _Walk:
    """One scenario's walk over its boundaries on one simulation, a chunk per turn: the loop
    of :func:`iter_scenario`, cut so that :func:`iter_lanes` can take many walks in step."""

    def __init__(self, scenario: Scenario, sim: Any, duration: Optional[float],
                 strict: bool) -> None:
        self.cursor = ScenarioCursor(scenario, duration)
        if strict and scenario.reserved:
            raise ValueError(f'{scenario.source}: {", ".join(scenario.reserved)} have no model '
                             'yet (reserved fault parameters)')
        self.sim = sim
        self.t_offset = sim.t
        self.pending = self.cursor.start()

    def begin(self) -> Optional[Tuple[float, float, Dict[str, Any]]]:
        """Apply the pending changes; (seconds to advance, t0, the changes), None at the end."""
        p = self.cursor.next_boundary()
        if p is None:
            return None
        if self.pending:
            self.sim.set_params(**self.pending)
        # Aim at the absolute time: advance() ends on the first step boundary at or
        # after it, so the rounding does not accumulate from chunk to chunk.
        return max(0.0, self.t_offset + p - self.sim.t), self.cursor.t, self.pending

    def end(self, chunk: Chunk) -> bool:
        """After the turn's chunk: whether the walk goes on."""
        if chunk.diverged:
            return False
        self.pending = self.cursor.pass_boundary()
        return True


def iter_scenario(scenario: Scenario, sim: Simulator, duration: Optional[float] = None,
                  strict: bool = False) -> Iterator[Tuple[Chunk, float, Dict[str, Any]]]:
    """Apply the scenario to ``sim`` chunk by chunk; yields (chunk, t0, changes applied at t0).

    ``t0`` is the scenario time where the chunk starts (0 = ``sim.t`` when called).
    ``duration`` defaults to the scenario's.  The changes due at the very end are not applied:
    the run stops there.
    """
    walk = _Walk(scenario, sim, duration, strict)
    while True:
        turn = walk.begin()
        if turn is None:
            return
        chunk = sim.advance(turn[0])
        yield chunk, turn[1], turn[2]
        if not walk.end(chunk):
            return


def iter_lanes(scenarios: Sequence[Scenario], group: LaneGroup,
               duration: Optional[float] = None, strict: bool = False
               ) -> Iterator[List[Optional[Tuple[Chunk, float, Dict[str, Any]]]]]:
    """:func:`iter_scenario` for lane i of ``group`` running ``scenarios[i]``, all in step.

    Each turn advances every lane to its own next boundary (one lane-kernel call) and yields,
    per lane, what :func:`iter_scenario` on a Simulator would yield at that turn, or None for
    a lane whose run has ended (or diverged).  Lane i's chunks are those of
    ``iter_scenario(scenarios[i], Simulator(...))`` bit for bit (LaneGroup).
    """
    walks = [_Walk(s, group.lane(i), duration, strict) for i, s in enumerate(scenarios)]
    live = [True] * len(walks)
    while True:
        turns = [w.begin() if on else None for w, on in zip(walks, live)]
        live = [t is not None for t in turns]
        if not any(live):
            return
        chunks = group.advance([t[0] if t else None for t in turns])
        yield [(c, t[1], t[2]) if t else None for c, t in zip(chunks, turns)]
        live = [t is not None and w.end(c) for w, c, t in zip(walks, chunks, turns)]


def run_scenario(scenario: Scenario, sim: Optional[Simulator] = None,
                 duration: Optional[float] = None, strict: bool = False,
                 sample_rate: float = 51200.0) -> ScenarioRun:
    """Run a whole scenario on ``sim``, or on a new Simulator that starts at rest in the static
    equilibrium of the scenario's values at t = 0 (``Scenario.start_params``)."""
    if sim is None:
        sim = Simulator(scenario.start_params(), sample_rate=sample_rate)
    run = ScenarioRun(t_offset=sim.t,
                      unapplied=tuple(n for n in scenario.reserved if n in RESERVED_FAULTS))
    if run.unapplied and not strict:
        warnings.warn(f'{scenario.source}: {", ".join(run.unapplied)} not applied: the fault '
                      'model does not exist yet', RuntimeWarning, stacklevel=2)
    for chunk, t0, applied in iter_scenario(scenario, sim, duration, strict):
        run.chunks.append(chunk)
        if applied:
            run.applied.append((t0, applied))
        run.diverged = run.diverged or chunk.diverged
    return run
