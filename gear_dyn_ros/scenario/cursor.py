"""When a scripted change applies: the one rule the node and the offline driver share.

Why its own module: the node (``ros/node/scenario_driver.py``) and the offline driver
(:mod:`.offline`) must apply the same values at the same step boundaries, so both drive their
simulation with this cursor and neither owns it.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Optional, Sequence

from .build import RESERVED_FAULTS
from .format import Scenario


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
