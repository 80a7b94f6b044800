"""The node's /diagnostics reports as the handle reads them: ground truth and timing.

Why by status name: the node publishes a ``<name>: timing`` status (pacing, holding, the
messages sent per topic) and a ``<name>: ground truth`` status (faults in force, scenario
step; ros/node/scenario_driver.py) in every report, and the name is all that tells one node's
report from another's on the shared ``/diagnostics``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Optional


@dataclass(frozen=True)
class GroundTruth:
    """The node's ``ground truth`` status at simulation time ``time`` [s]: the faults in
    force, the scenario and its active steps (ros/node/scenario_driver.py)."""

    time: float
    active_faults: str
    faults: Dict[str, float]
    scenario: str
    scenario_time: Optional[float]
    steps: Dict[str, str]
    level: int
    message: str
    values: Dict[str, str] = field(repr=False)

    @property
    def faulty(self) -> bool:
        return self.active_faults != 'none'


@dataclass(frozen=True)
class Report:
    """One /diagnostics message of the node, reduced to what the handle uses."""

    stamp_ns: int
    timing_level: int
    timing: str
    totals: Dict[str, str]
    truth: Optional[GroundTruth]


def _float_or_none(text: Optional[str]) -> Optional[float]:
    try:
        return float(text) if text is not None else None
    except ValueError:
        return None


def level_of(status: Any) -> int:
    """DiagnosticStatus.level as an int (rclpy gives the byte field as bytes)."""
    level = status.level
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def _truth(stamp_ns: int, status: Any) -> GroundTruth:
    values = {kv.key: kv.value for kv in status.values}
    faults = {k[len('fault_'):]: float(v) for k, v in values.items()
              if k.startswith('fault_') and _float_or_none(v) is not None}
    return GroundTruth(
        time=stamp_ns * 1e-9, active_faults=values.get('active_faults', 'none'), faults=faults,
        scenario=values.get('scenario', ''),
        scenario_time=_float_or_none(values.get('scenario_time_s')),
        steps={k[len('step_'):]: v for k, v in values.items() if k.startswith('step_')},
        level=level_of(status), message=status.message, values=values)


def report(msg: Any, timing: Any, truth: Optional[Any]) -> Report:
    """A Report of one DiagnosticArray, given this node's two statuses in it."""
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return Report(stamp_ns=stamp, timing_level=level_of(timing), timing=timing.message,
                  totals={kv.key: kv.value for kv in timing.values},
                  truth=_truth(stamp, truth) if truth is not None else None)
