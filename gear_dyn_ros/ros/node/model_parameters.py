"""The model's and the node's own parameters: validate, apply at a step boundary, tell sinks.

One validation path (``parameters.ParameterRouter``): :meth:`ModelParameters.prepare` checks a
change on copies, :meth:`ModelParameters.commit` applies it without a second check.  The load
has two names, ``f_m`` (dimensionless, the model's) and ``pinion_torque`` [N m] (what a test
rig sets); every accepted request carries both, consistent, so both always read back.

This part owns the current :class:`~..settings.NodeSettings` (the model's parameters live in the
Simulator); the other parts read them through :meth:`ModelParameters.settings`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, List, Tuple

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events

from ... import contract
from ...model import GearParams, PARAM_NAMES, pinion_torque, Simulator, STRUCTURAL
from ...model import spec as model_spec
from ...model.derived import f_m_from_torque
from .. import parameters
from ..encoders import messages
from ..settings import NodeSettings, TORQUE_RTOL
from .emission import Emission
from .scenario_driver import ScenarioDriver

NODE_SPECS = model_spec.specs(NodeSettings)


@dataclass(frozen=True)
class Plan:
    """A validated change of the model and node settings, ready to apply."""

    gear: GearParams
    cfg: NodeSettings
    gear_names: Tuple[str, ...]
    node_names: Tuple[str, ...]


# on_commit(old settings, new settings, scripted): the other parts follow a committed change.
CommitHook = Callable[[NodeSettings, NodeSettings, bool], None]


class ModelParameters:
    """The router participant for the model and the node settings (``names``)."""

    names = frozenset(PARAM_NAMES + parameters.NODE_PARAM_NAMES)

    def __init__(self, node: Node, sim: Simulator, cfg: NodeSettings, scenario: ScenarioDriver,
                 emission: Emission, on_commit: CommitHook) -> None:
        self._node = node
        self._sim = sim
        self._cfg = cfg
        self._scenario = scenario
        self._out = emission
        self._on_commit = on_commit
        self._types = parameters.expected_types((GearParams, NodeSettings))

    def settings(self) -> NodeSettings:
        return self._cfg

    def prepare(self, changes: Dict[str, Parameter]) -> Plan:
        """Validate model and node-setting changes on copies (ValueError with the reason)."""
        parameters.check_types(changes.values(), self._types)
        values = {name: parameters.plain(p.value) for name, p in changes.items()}
        gear_kw = {k: v for k, v in values.items() if k in PARAM_NAMES}
        node_kw = {k: v for k, v in values.items() if k not in PARAM_NAMES}
        gear = self._sim.params
        for name in sorted(gear_kw):
            if name in STRUCTURAL and gear_kw[name] != getattr(gear, name):
                raise ValueError(f'{name} is structural: read-only while the node runs')
        for name in sorted(node_kw):
            if (NODE_SPECS[name].read_only
                    and node_kw[name] != getattr(self._cfg, name)):
                raise ValueError(f'{name} is read-only while the node runs')
        new_gear = gear.with_changes(**gear_kw)
        new_cfg = self._cfg.with_changes(**node_kw)
        if gear_kw or 'pinion_torque' in node_kw:
            # complete_load put both in every request that changes the load; check them
            check_load(new_gear, new_cfg.pinion_torque)
        return Plan(new_gear, new_cfg, tuple(gear_kw), tuple(node_kw))

    def commit(self, plan: Plan) -> None:
        """Apply a prepared change at the next step boundary (no second validation)."""
        old = self._cfg
        if plan.gear_names:
            self._sim.apply_params(plan.gear)
            self._sim.divergence_limit = parameters.effective_limit(plan.gear,
                                                                    self._cfg.divergence_limit)
        self._cfg = cfg = plan.cfg
        scripted = self._scenario.applying      # no re-anchoring, no INFO line per update
        self._on_commit(old, cfg, scripted)
        if scripted:
            return
        self._node.get_logger().info('parameters set: ' + ', '.join(
            f'{name}={getattr(plan.gear if name in PARAM_NAMES else cfg, name)}'
            for name in plan.gear_names + plan.node_names))

    def complete_load(self, params: List[Parameter]) -> List[Parameter]:
        """Pre-set callback: a request that changes the load (f_m, pinion_torque or a model
        parameter the torque depends on) carries both, consistent, so both read back."""
        names = {p.name for p in params}
        has_torque, has_f_m = 'pinion_torque' in names, 'f_m' in names
        if has_torque and has_f_m:
            return params               # prepare checks that they agree
        try:
            gear_kw = {p.name: parameters.plain(p.value) for p in params
                       if p.name in PARAM_NAMES}
            if has_torque:
                torque = parameters.plain(next(p for p in params
                                               if p.name == 'pinion_torque').value)
                gear = self._sim.params.with_changes(**gear_kw)
                return list(params) + [Parameter('f_m', value=f_m_from_torque(gear, torque))]
            if gear_kw:
                torque = pinion_torque(self._sim.params.with_changes(**gear_kw))
                if torque != self._cfg.pinion_torque:
                    return list(params) + [Parameter('pinion_torque', value=torque)]
        except (ValueError, TypeError, StopIteration):
            pass                        # prepare gives the reason
        return params

    def parameter_event(self, params: List[Parameter]) -> None:
        """The accepted change as a ParameterEvent to the sinks (stamped in simulation time)."""
        if not self._out.has_sinks:
            return
        stamp_ns = int(messages.to_ns(np.array([self._sim.t]))[0])
        changed = [(p.name, p.type_.value, _event_value(p)) for p in params]
        data = messages.encode_parameter_event(stamp_ns, self._node.get_fully_qualified_name(),
                                               changed=changed)
        self._out.write_sinks(contract.PARAMETER_EVENTS, contract.PARAMETER_EVENT_TYPE,
                              qos_profile_parameter_events, (data,), (stamp_ns,))


def initial_load(node: Node, gear: GearParams, cfg: NodeSettings
                 ) -> Tuple[GearParams, NodeSettings]:
    """f_m and pinion_torque at start-up: one given explicitly sets the other; both given
    and inconsistent is an error (ValueError, exit 2)."""
    given = getattr(node, '_parameter_overrides', {})   # rclpy's: what the command line set
    torque_given = 'pinion_torque' in given
    f_m_given = 'f_m' in given and gear.f_m != GearParams().f_m
    if torque_given and not f_m_given:
        gear = gear.with_changes(f_m=f_m_from_torque(gear, cfg.pinion_torque))
    elif torque_given:
        check_load(gear, cfg.pinion_torque)
    torque = pinion_torque(gear)
    if cfg.pinion_torque != torque:
        cfg = cfg.with_changes(pinion_torque=torque)
    node.set_parameters([Parameter('f_m', value=gear.f_m),
                         Parameter('pinion_torque', value=torque)])
    return gear, cfg


def check_load(gear: GearParams, torque: float) -> None:
    """ValueError unless ``torque`` [N m] is the pinion torque that ``gear.f_m`` stands for."""
    want = pinion_torque(gear)
    if not math.isclose(torque, want, rel_tol=TORQUE_RTOL, abs_tol=1e-12):
        raise ValueError(f'pinion_torque {torque:g} N m and f_m {gear.f_m:g} disagree (f_m '
                         f'{gear.f_m:g} is {want:.9g} N m); set one of them, or both '
                         f'consistently')


def _event_value(p: Parameter) -> Any:
    """A parameter's value as the ParameterEvent encoder takes it (bytes as ints)."""
    if p.type_ == Parameter.Type.BYTE_ARRAY:
        return [b[0] if isinstance(b, bytes) else int(b) for b in p.value]
    if p.type_ == Parameter.Type.NOT_SET:
        return None
    return p.value
