"""Offline driver: run a :class:`~gear_dyn_ros.scenario.format.Scenario` on the Simulator.

The run advances from one change to the next: chunks end on the scenario's update grid
``k * update_interval`` and at every jump (a step, the start or end of a sine or random term),
and the changes of :meth:`Scenario.changes_between` are applied there with
``Simulator.set_params``, i.e. at the first RK4 step boundary at or after that time (less than
one step late, never accumulating).  Values hold until the next boundary.  Given
the same scenario, parameters and starting state, the samples are the same bit for bit.

Reserved parameter names (:data:`gear_dyn_ros.scenario.format.RESERVED_FAULTS`, none today: the
seeded faults are model parameters now) would have no model: they are listed in
``ScenarioRun.unapplied`` (and a warning is issued), or refused with ``strict=True``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple
import warnings

import numpy as np

from ..model.layout import ROW
from ..model.simulator import Chunk, Simulator
from .format import RESERVED_FAULTS, Scenario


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


def _model_changes(values: Dict[str, Any], skip: Sequence[str]) -> Dict[str, Any]:
    return {k: v for k, v in values.items() if k not in skip}


class ScenarioCursor:
    """Where a scenario stands on a running simulation: the one rule of *when* a change applies.

    Boundaries are the update grid ``k * update_interval`` (up to the duration) and every jump
    (:meth:`Scenario.breaks_between`); after passing boundary ``p`` the scripted values are
    ``values_at(p)`` (sample and hold).  :meth:`pass_boundary` moves to the next boundary and
    returns what changed there, vs the scenario's own previous values (so a value set by
    someone else holds until the scenario next changes that parameter).  The offline driver
    (:func:`iter_scenario`) and the node (``ros/scenario_driver.py``) both drive a sim with
    this, so the two apply the same values at the same step boundaries.
    """

    def __init__(self, scenario: Scenario, end: Optional[float] = None,
                 skip: Sequence[str] = tuple(RESERVED_FAULTS)) -> None:
        self.scenario = scenario
        self.end = scenario.duration if end is None else float(end)
        if not (self.end > 0 and math.isfinite(self.end)):
            raise ValueError(f'duration must be > 0 s, got {end}')
        self.skip = tuple(skip)
        self.t = 0.0                # scenario time of the last boundary passed
        self._k = 0                 # update-grid index of the last grid point passed
        self._values = scenario.values_at(0.0)

    def start(self) -> Dict[str, Any]:
        """The values at scenario time 0 (to apply before the first step)."""
        return _model_changes(self._values, self.skip)

    @property
    def ended(self) -> bool:
        return not self.t < self.end

    def _grid_next(self) -> float:
        return min((self._k + 1) * self.scenario.update_interval, self.end)

    def next_boundary(self) -> Optional[float]:
        """Scenario time of the next boundary after :attr:`t` (None once the end is passed)."""
        if self.ended:
            return None
        grid = self._grid_next()
        inside = self.scenario.breaks_between(self.t, grid)
        return float(inside[0]) if inside.size else grid

    def pass_boundary(self) -> Dict[str, Any]:
        """Move to the next boundary; the changes of the scripted values there."""
        p = self.next_boundary()
        if p is None:
            return {}
        if p == self._grid_next():
            self._k += 1
        self.t = p
        now = self.scenario.values_at(p)
        diff = {n: v for n, v in now.items() if v != self._values[n]}
        self._values = now
        return _model_changes(diff, self.skip)

    def pass_until(self, s: float) -> Dict[str, Any]:
        """Pass every boundary at or before scenario time ``s``; the changes, combined."""
        out: Dict[str, Any] = {}
        while True:
            p = self.next_boundary()
            if p is None or p > s:
                return out
            out.update(self.pass_boundary())

    @property
    def values(self) -> Dict[str, Any]:
        """The scripted values held now (every scripted parameter, faults included)."""
        return dict(self._values)


def iter_scenario(scenario: Scenario, sim: Simulator, duration: Optional[float] = None,
                  strict: bool = False) -> Iterator[Tuple[Chunk, float, Dict[str, Any]]]:
    """Apply the scenario to ``sim`` chunk by chunk; yields (chunk, t0, changes applied at t0).

    ``t0`` is the scenario time where the chunk starts (0 = ``sim.t`` when called).
    ``duration`` defaults to the scenario's.  The changes due at the very end are not applied:
    the run stops there.
    """
    cursor = ScenarioCursor(scenario, duration)
    if strict and scenario.reserved:
        raise ValueError(f'{scenario.source}: {", ".join(scenario.reserved)} have no model '
                         'yet (reserved fault parameters)')
    t_offset = sim.t
    pending = cursor.start()
    while True:
        p = cursor.next_boundary()
        if p is None:
            return
        if pending:
            sim.set_params(**pending)
        t0 = cursor.t
        # Aim at the absolute time: advance() ends on the first step boundary at or
        # after it, so the rounding does not accumulate from chunk to chunk.
        chunk = sim.advance(max(0.0, t_offset + p - sim.t))
        yield chunk, t0, pending
        if chunk.diverged:
            return
        pending = cursor.pass_boundary()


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
