"""Operating scenarios: parameters scripted over simulation time, read from a YAML file.

A scenario is a pure function of simulation time: ``values_at(t)`` gives every scripted
parameter at ``t`` (vectorised: :meth:`Scenario.schedule`), and ``changes_between(t0, t1)``
gives the changes a node or the offline driver (:mod:`gear_dyn_ros.scenario.offline`) applies at
step boundaries.  Random load is drawn at load time from the file's seed, so a scenario gives
the same values bit for bit on every machine and in every run.

File format (times in s of simulation time, values in the parameter's unit)::

    name: run_up
    duration: 4.2               # s, required
    update_interval: 0.001      # s, how often continuously varying values are re-applied
    seed: 7                     # random segments
    initial: {omega_h: 0.2}     # values at t = 0 (defaults: the GearParams given to load())
    timeline:
      omega_h:
        - {t: 0.1, ramp_to: 2.3, over: 4.0}          # linear ramp from the current value
        - {t: 4.1, set: 1.0}                         # step
      load_torque:                                   # [N m], scripted as f_m = T1 / (r1 F_unit)
        - {t: 0.5, sine: {amplitude: 3.0, frequency: 25.0, phase: 0.0}, until: 3.0}
        - {t: 0.5, random: {std: 1.0, correlation_time: 0.01}, until: 3.0}
      half_backlash:
        - {t: 0.0, rate_per_hour: 1.0e-6}            # wear, 1 um per simulated hour

Base entries (``set``, ``ramp_to``/``over``, ``rate``/``rate_per_hour`` [unit/s, unit/h],
optionally ``until``) define a piecewise-linear value with steps; ``sine`` and ``random``
entries add to it between ``t`` and ``until`` (default: the end).  ``random`` is Gaussian
(clipped at 3 std) at knots ``correlation_time`` apart, linearly interpolated.  Every entry of
a parameter is listed in time order.  Values are checked against the parameter specification
(:mod:`gear_dyn_ros.model.params`) over the whole run, the additive parts by their envelope
(sine amplitude, 3 std).  Errors name the file and line.

The seeded faults of issue 11 (``pinion_fault_severity``, ``gear_runout``, ...) are live
model parameters and scripted like any other (a crack severity ramp, say).

Where the parts live: the YAML with line numbers in :mod:`.yaml_lines`, the vocabulary and the
validation in :mod:`.build`, one scripted parameter in :mod:`.channel`, the rule of when a
change applies in :mod:`.cursor`; this module holds the loaded :class:`Scenario`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..model.params import GearParams
from .build import Builder, RESERVED_FAULTS
from .channel import Channel
from .errors import ScenarioError
from .yaml_lines import read

__all__ = ['Scenario', 'ScenarioError']

LOAD_TIMEOUT_S = 3.0        # reading and validating one file, unless the caller says otherwise


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario (use :meth:`load` or :meth:`from_text`)."""

    name: str
    description: str
    duration: float
    update_interval: float
    seed: int
    channels: Dict[str, Channel]
    source: str = '<string>'
    reserved: Tuple[str, ...] = field(default=())     # reserved fault names it scripts
    params: GearParams = field(default_factory=GearParams)   # defaults of unscripted values
    # every jump of every channel, sorted, computed once: a node asks for them at each piece
    _breaks: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        breaks = [c.breaks() for c in self.channels.values()]
        object.__setattr__(self, '_breaks', np.unique(np.concatenate(breaks)) if breaks
                           else np.empty(0))

    def start_params(self) -> GearParams:
        """``params`` with the model parameters' values at t = 0 (faults left out)."""
        first = {k: v for k, v in self.values_at(0.0).items() if k not in RESERVED_FAULTS}
        return self.params.with_changes(**first)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def load(cls, path: str, params: Optional[GearParams] = None,
             deadline: Optional[float] = None) -> 'Scenario':
        """Read and validate a scenario file; ``params`` gives the starting values.  The file
        is read within the limits of :mod:`.yaml_lines`; past ``deadline``
        (``time.monotonic()``, default: :data:`LOAD_TIMEOUT_S` from now) loading stops."""
        if deadline is None:
            deadline = time.monotonic() + LOAD_TIMEOUT_S
        return cls.from_text(read(str(path)), params, source=str(path), deadline=deadline)

    @classmethod
    def from_text(cls, text: str, params: Optional[GearParams] = None,
                  source: str = '<string>', deadline: Optional[float] = None) -> 'Scenario':
        return cls(**Builder(source, params or GearParams(), deadline).build(text))

    # -- evaluation -----------------------------------------------------------------------
    @property
    def names(self) -> Tuple[str, ...]:
        """The model parameters this scenario drives."""
        return tuple(self.channels)

    def values_at(self, t: float) -> Dict[str, Any]:
        """{parameter: value} at simulation time t [s] (Python float / int)."""
        arr = np.array([float(t)])
        return {n: c.values(arr)[0].item() for n, c in self.channels.items()}

    def schedule(self, t: Sequence[float]) -> Dict[str, np.ndarray]:
        """{parameter: values at each of the times t} (vectorised ``values_at``)."""
        arr = np.asarray(t, dtype=float)
        return {n: c.values(arr) for n, c in self.channels.items()}

    def active_at(self, t: float) -> Dict[str, List[str]]:
        """{parameter: ['line N: what ...']} of the entries acting at t: the ground truth a
        node reports in /diagnostics (the scenario step)."""
        out: Dict[str, List[str]] = {}
        for name, c in self.channels.items():
            now = [text for t0, t1, text in c.entries if t0 <= t < t1]
            if now:
                out[name] = now
        return out

    def breaks_between(self, t0: float, t1: float) -> np.ndarray:
        """Times in (t0, t1) where some value jumps: a chunk is split there."""
        b = self._breaks
        lo, hi = np.searchsorted(b, t0, side='right'), np.searchsorted(b, t1, side='left')
        return b[lo:max(lo, hi)].copy()

    def changes_between(self, t0: float, t1: float) -> List[Tuple[float, Dict[str, Any]]]:
        """[(t, {parameter: new value})] to apply in (t0, t1], in time order.

        Each jump inside (t0, t1) gets its own entry at its time, and ``t1`` gets every value
        that differs from the last one applied.  A value therefore holds from one boundary to
        the next (sample and hold at the update grid); parameters that did not change are not
        listed.
        """
        if not t1 > t0:
            raise ValueError(f'changes_between needs t1 > t0, got {t0}, {t1}')
        points = np.concatenate([self.breaks_between(t0, t1), [t1]])
        last = self.values_at(t0)
        out = []
        for p in points:
            now = self.values_at(float(p))
            diff = {n: v for n, v in now.items() if v != last[n]}
            if diff:
                out.append((float(p), diff))
            last = now
        return out
