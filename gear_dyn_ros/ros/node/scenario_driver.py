"""The ``scenario`` parameter: a YAML scenario (gear_dyn_ros/scenario/format.py) driving the node.

Why through the parameter services: every scripted change is a ``set_parameters_atomically``
on the node itself, so it takes the node's one validation path (ParameterRouter), appears on
``/parameter_events`` and in the recording exactly like a user's change, and reads back with
``ros2 param get``.  *When* a change applies is :class:`~gear_dyn_ros.scenario.cursor.
ScenarioCursor`'s rule, shared with the offline driver: the node cuts its pieces at every
boundary (update grid and jumps) and applies the values there, at the first RK4 step boundary
at or after that time, so a node run equals ``scenario.offline.run_scenario`` bit for bit.

Choices (docs/nvh.md): the scenario's values at its t = 0 are set before the Simulator is
built (it starts at rest in their static equilibrium, like the offline driver); after the end
the last values hold; setting ``scenario`` live starts the new file with its clock at the
current simulation time ('' stops it, values hold); a user's change to a scripted parameter
holds until the scenario next changes that parameter (its next update for a ramp).  A file set
live is read on a worker thread and refused if it is not read within ``LIVE_WAIT_S``, so a
slow or huge file never holds the executor longer than that.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any, Dict, List, Optional, Tuple

from rclpy.node import Node
from rclpy.parameter import Parameter

from ... import contract
from ...model import GearParams, pinion_torque
from ...model.derived import bearing_frequencies
from ...model.params import BEARING_FAULTS, FAULTS
from ...scenario.build import RESERVED_FAULTS
from ...scenario.cursor import ScenarioCursor
from ...scenario.errors import ScenarioError
from ...scenario.files import resolve, shipped
from ...scenario.format import Scenario
from ...scenario.yaml_lines import read
from .. import parameters

PARAMETER = 'scenario'
WARN_THROTTLE_S = 5.0
# A boundary counts as reached within this fraction of an RK4 step (Simulator.advance's own
# rounding tolerance), plus the rounding of t itself.
STEP_TOLERANCE = 1e-9
# Reading and validating a file: at start-up the node waits for nothing else; live, the
# parameter callback (and so the executor: services, /clock) waits at most LIVE_WAIT_S, and
# the reader gives up _GRACE_S before that, so that its own refusal is the usual answer.
STARTUP_TIMEOUT_S = 2.0
LIVE_WAIT_S = 0.5
_GRACE_S = 0.1


def load(value: str, params: GearParams,
         deadline: Optional[float] = None) -> Tuple[Scenario, str, str]:
    """(scenario, resolved path, file text); ScenarioError ('file:line: ...') if bad.  The
    file is read within the reader's limits (regular file, size, nesting, no aliases) and
    loading stops at ``deadline`` (``time.monotonic()``)."""
    path = resolve(value)
    try:
        text = read(path)
    except ScenarioError as e:
        if str(e).startswith(f'{path}: cannot read the scenario: no such file'):
            raise ScenarioError(f'{e} (a path, or one of the shipped scenarios '
                                f'{shipped()})') from None
        raise
    return Scenario.from_text(text, params, source=path, deadline=deadline), path, text


class _Reader:
    """Loads a scenario on a worker thread and waits a bounded time for it.

    Why: a set-parameters callback must answer synchronously, and while it runs the
    single-threaded executor serves nothing else (no /clock, no services).  The worker has a
    deadline of its own (the reader and the builder stop themselves), so it does not go on
    using the CPU after a refusal; one blocked in the kernel (a hung network file system) is
    abandoned, and no second read starts while it lives.
    """

    def __init__(self) -> None:
        self._busy: Optional[threading.Thread] = None

    def load(self, value: str, params: GearParams,
             wait: float = LIVE_WAIT_S) -> Tuple[Scenario, str, str]:
        if self._busy is not None and self._busy.is_alive():
            raise ScenarioError(f'{value}: a previous scenario file is still being read; '
                                'try again')
        result: Dict[str, Any] = {}
        done = threading.Event()
        start = time.monotonic()
        deadline = start + max(0.0, wait - _GRACE_S)

        def work() -> None:
            try:
                result['ok'] = load(value, params, deadline)
            except ScenarioError as e:
                result['error'] = e
            except Exception as e:  # noqa: BLE001 - e.g. MemoryError: the file's fault
                result['error'] = ScenarioError(f'{value}: cannot load the scenario: '
                                                f'{type(e).__name__}: {e}')
            finally:
                done.set()

        self._busy = threading.Thread(target=work, name='scenario-reader', daemon=True)
        self._busy.start()
        if not done.wait(max(0.0, start + wait - time.monotonic())):
            raise ScenarioError(f'{resolve(value)}: not read within {wait:g} s (too large or '
                                'too complex to load live, or a slow file system); the running '
                                'scenario goes on')
        if 'error' in result:
            raise result['error']
        return result['ok']


def fault_names() -> Tuple[str, ...]:
    """The model's fault parameters (crack, pitting, run-out; bearing defects, slip and
    unbalance): its own lists, model.params."""
    return FAULTS + BEARING_FAULTS


def active_faults(gear: GearParams) -> str:
    """The faults in force, e.g. 'pinion_fault_tooth=3 pinion_fault_severity=0.2'; 'none'."""
    names = fault_names()
    out = []
    for n in names:
        if n.endswith(('_severity', '_amplitude', '_runout', '_unbalance')) and getattr(gear, n):
            prefix = n if n.endswith(('_runout', '_unbalance')) else n.rsplit('_', 1)[0]
            out.append(' '.join(f'{m}={getattr(gear, m):g}' for m in names
                                if m.startswith(prefix)))
    return '; '.join(out) or 'none'


def bearings(gear: GearParams, sim: Any) -> Dict[str, Any]:
    """Ground truth of the rolling-element bearings: each shaft's geometry, the slip seed and
    the kinematic frequencies [Hz] at the shaft speed of the moment."""
    out: Dict[str, Any] = {}
    for shaft in ('pinion', 'gear'):
        g = gear.bearing(shaft)
        out[f'{shaft}_bearing'] = {'elements': g.n_elements,
                                   'element_diameter': g.element_diameter,
                                   'pitch_diameter': g.pitch_diameter,
                                   'contact_angle': g.contact_angle}
    out['seed'] = sim.bearing_seed
    out['frequencies_hz'] = bearing_frequencies(gear, sim.derived)
    return out


class _Active:
    """One running scenario: its file, its clock origin and its cursor."""

    def __init__(self, scenario: Scenario, path: str, text: str, t_offset: float) -> None:
        self.scenario, self.path, self.text = scenario, path, text
        self.t_offset = t_offset
        # the scenario runs on after its duration only as 'hold the last values'
        self.cursor = ScenarioCursor(scenario, skip=())


class ScenarioDriver:
    """Router participant for ``scenario``, and the per-piece hooks of the node's loop."""

    names = frozenset({PARAMETER})

    def __init__(self, node: Node) -> None:
        """At start-up, before the Simulator exists: load the file given with -p and set its
        values at t = 0 as the node's parameters (ValueError, exit 2, if that fails)."""
        self._node = node
        self._active: Optional[_Active] = None
        self._pending: Dict[str, Any] = {}
        self.applying = False           # inside a scripted set_parameters (commit: no rebase)
        self.applied = 0                # scripted change sets accepted
        self.rejected = 0               # ... refused by the node's validation
        self.last_rejection = ''
        self.unapplied: Tuple[str, ...] = ()
        self._reader = _Reader()
        value = node.get_parameter(PARAMETER).value
        if value:
            scenario, path, text = load(value, parameters.read(node, GearParams),
                                        time.monotonic() + STARTUP_TIMEOUT_S)
            self._active = _Active(scenario, path, text, 0.0)
            start = self._applicable(self._active.cursor.start(), warn=True)
            if start:
                result = node.set_parameters_atomically(self._with_torque(start))
                if not result.successful:
                    raise ValueError(f'scenario {path}: its values at t = 0 are refused: '
                                     f'{result.reason}')
            node.get_logger().info(f'scenario {path} ({scenario.name or "unnamed"}, '
                                   f'{scenario.duration:g} s) scripts '
                                   + ', '.join(scenario.names))

    # -- the parameter -----------------------------------------------------------------------
    def prepare(self, changes: Dict[str, Parameter]) -> Optional[_Active]:
        value = changes[PARAMETER].value
        if not isinstance(value, str):
            raise ValueError(f'{PARAMETER}: a string (path or shipped name), got {value!r}')
        if not value:
            return None
        sim = self._node.simulator
        scenario, path, text = self._reader.load(value, sim.params)
        return _Active(scenario, path, text, sim.t)

    def commit(self, plan: Optional[_Active]) -> None:
        """Start (or stop) at the current simulation time; the values at the new scenario's
        t = 0 are set at the next piece (a set cannot run inside this callback)."""
        self._active = plan
        self._pending = {}
        if plan is None:
            self._node.get_logger().info('scenario stopped: the scripted values hold')
            return
        self._pending = self._applicable(plan.cursor.start(), warn=True)
        self._node.get_logger().info(f'scenario {plan.path} started at t = {plan.t_offset:.6g}'
                                     ' s of simulation time')
        recording = getattr(self._node, 'recording', None)
        if recording is not None:
            recording.add_metadata(self.records())

    # -- the loop's hooks --------------------------------------------------------------------
    def _tolerance(self) -> float:
        sim = self._node.simulator
        step_s = sim.step / sim.derived.omega_n
        return STEP_TOLERANCE * step_s + 4e-16 * (1.0 + abs(sim.t))

    def apply_due(self) -> None:
        """Before each piece: set every scripted change due at the current time."""
        active = self._active
        if active is None:
            return
        s = self._node.simulator.t - active.t_offset
        changes = self._pending
        self._pending = {}
        changes.update(self._applicable(active.cursor.pass_until(s + self._tolerance())))
        if changes:
            self._set(changes)

    def limit(self, length: float) -> float:
        """A piece ends at the next scenario boundary at the latest."""
        active = self._active
        if active is None:
            return length
        p = active.cursor.next_boundary()
        if p is None:
            return length
        return min(length, max(0.0, active.t_offset + p - self._node.simulator.t))

    def _applicable(self, changes: Dict[str, Any], warn: bool = False) -> Dict[str, Any]:
        """The changes the node has parameters for (reserved fault names wait for the model)."""
        declared = {n: v for n, v in changes.items() if self._node.has_parameter(n)}
        skipped = tuple(sorted(set(changes) - set(declared)))
        if skipped and warn:
            self.unapplied = tuple(sorted(set(self.unapplied) | set(skipped)))
            self._node.get_logger().warn(
                f'scenario: {", ".join(skipped)} not applied (no such parameter in this '
                'model)')
        return declared

    def _with_torque(self, changes: Dict[str, Any]) -> List[Parameter]:
        """f_m and pinion_torque together at start-up, consistent (the router does it live)."""
        params = [Parameter(n, value=v) for n, v in changes.items()]
        if 'f_m' in changes:
            gear = parameters.read(self._node, GearParams).with_changes(f_m=changes['f_m'])
            params.append(Parameter('pinion_torque', value=pinion_torque(gear)))
        return params

    def _set(self, changes: Dict[str, Any]) -> None:
        self.applying = True
        try:
            result = self._node.set_parameters_atomically(
                [Parameter(n, value=v) for n, v in changes.items()])
        finally:
            self.applying = False
        if result.successful:
            self.applied += 1
            return
        self.rejected += 1
        self.last_rejection = f't = {self._node.simulator.t:.6f} s: {result.reason}'
        self._node.get_logger().error(f'scenario change {changes} refused: {result.reason}',
                                      throttle_duration_sec=WARN_THROTTLE_S)

    # -- ground truth --------------------------------------------------------------------------
    def status(self) -> Tuple[int, str, Dict[str, Any]]:
        """(level, message, values) of the ``ground truth`` diagnostics status."""
        sim = self._node.simulator
        gear = sim.params
        values: Dict[str, Any] = {'active_faults': active_faults(gear)}
        values.update({f'fault_{n}': getattr(gear, n) for n in fault_names()})
        # the bearings' kinematic frequencies at the live shaft speed (what to look for)
        values.update(bearing_frequencies(gear, sim.derived))
        values['scripted_changes_applied'] = self.applied
        values['scripted_changes_rejected'] = self.rejected
        active = self._active
        level = 1 if self.rejected or self.unapplied else 0
        faults = values['active_faults']
        if active is None:
            values['scenario'] = ''
            return level, f'no scenario; faults: {faults}', values
        sc = active.scenario
        s = sim.t - active.t_offset
        ended = s >= sc.duration
        values.update({'scenario': sc.name, 'scenario_file': active.path,
                       'scenario_time_s': s, 'scenario_started_at_s': active.t_offset,
                       'scenario_duration_s': sc.duration,
                       'scenario_state': 'ended: last values hold' if ended else 'running'})
        for name, value in active.cursor.values.items():
            values[f'scripted_{name}'] = value
        for name, steps in sc.active_at(s).items():
            values[f'step_{name}'] = '; '.join(steps)
        if self.unapplied:
            values['not_applied'] = ', '.join(self.unapplied)
        if self.last_rejection:
            values['last_rejection'] = self.last_rejection
        what = (f'scenario {sc.name or active.path} ' +
                ('ended, holding the last values' if ended else f'at {s:.3f} s of '
                 f'{sc.duration:g} s') + f'; faults: {faults}')
        return level, what, values

    def records(self) -> Dict[str, Dict[str, str]]:
        """MCAP metadata: the scenario file and the fault values, as of now."""
        sim = self._node.simulator
        gear = sim.params
        active = self._active
        data = {
            'written_at_sim_time_s': repr(sim.t),
            'faults': json.dumps({n: getattr(gear, n) for n in fault_names()}),
            'bearings': json.dumps(bearings(gear, sim)),
            'scenario_path': active.path if active else '',
            'scenario_name': active.scenario.name if active else '',
            'scenario_started_at_s': repr(active.t_offset) if active else '',
            'scenario_text': active.text if active else '',
            'scripted': json.dumps(list(active.scenario.names) if active else []),
            'not_applied': json.dumps(list(self.unapplied)),
        }
        if active is not None:
            # names the scenario format reserves but this model lacks, with their values
            reserved = {n: v for n, v in active.cursor.values.items() if n in RESERVED_FAULTS}
            data['scripted_reserved'] = json.dumps(reserved)
        return {contract.GROUND_TRUTH_RECORD: data}
