"""Shaft angles and speeds (``~/joint_states``) and tacho pulses (``~/events``) of each piece.

Why here and not filtered like the live streams: the angle is kinematic, ``phi_total / z``
with phi linear in time between parameter changes, so the node can give it exactly at the
live stamps (no anti-alias filter, no latency) and the once-per-revolution pulses at their
exact times (model/shafts.py).  The messages are sensor_msgs/JointState with the joints
``pinion`` and ``gear``: position = unwrapped shaft angle [rad], velocity [rad/s], no effort.
"""

from __future__ import annotations

from dataclasses import replace
from typing import List, Optional, Tuple

import numpy as np

from ..encoders import messages
from ... import contract
from ...model import Chunk, Events, Simulator
from ...model import layout
from ...model.layout import PHI, R_STATE, R_TAU
from ...model.shafts import PhaseTracker, shaft_speeds, TEETH, Tacho, TWO_PI

MESH = getattr(layout, 'MESH', None)    # the kernel's mesh counter (issue 11's model part)

# A sample is on the live grid k / live_rate when within this fraction of a live period.
GRID_TOLERANCE = 1e-6


class ShaftStateEncoder(messages.FixedEncoder):
    """JointState with the two shafts: position and velocity, effort empty."""

    def __init__(self, frame_id: str) -> None:
        layout = messages.Layout()
        layout.header(frame_id)
        layout.strings(list(contract.SHAFT_JOINT_NAMES))
        layout.seq_f64([0.0, 0.0], 'position')
        layout.seq_f64([0.0, 0.0], 'velocity')
        layout.seq_f64([])
        super().__init__(layout)

    def encode(self, stamp_ns: np.ndarray, position: np.ndarray,
               velocity: np.ndarray) -> List[bytes]:
        batch = self.stamped(stamp_ns)
        batch['position'] = position
        batch['velocity'] = velocity
        return self.split(batch)


def tacho_events(pulses: Tacho) -> Events:
    """Pulses as event rows: channel 0, velocity = shaft speed, position = 2 pi k [rad]."""
    return Events(t=pulses.t, kind=pulses.kind, channel=np.zeros(len(pulses), dtype=np.int64),
                  velocity=pulses.speed, position=2.0 * np.pi * pulses.revolution)


def _with_events(chunk: Chunk, extra: Events) -> Chunk:
    if not len(extra):
        return chunk
    return replace(chunk, events=Events.concat([chunk.events, extra]))


def kernel_phi_total(sim: Simulator) -> Optional[float]:
    """2 pi m + phi from the simulator's mesh counter, when the model has one."""
    if MESH is None:
        return None
    y = sim.state
    return float(TWO_PI * y[MESH] + y[PHI])


class ShaftStream:
    """Follows the unwrapped mesh phase of the node's Simulator over its pieces."""

    def __init__(self, sim: Simulator, frame_id: str) -> None:
        self.tracker = PhaseTracker(float(sim.state[PHI]), sim.tau)
        self.encoder = ShaftStateEncoder(frame_id)
        self.pulses_total = 0

    def process(self, chunk: Chunk, sim: Simulator, live_rate: float, want_joints: bool
                ) -> Tuple[Chunk, List[bytes], np.ndarray]:
        """Call after each piece (sim at its end, parameters as integrated): the chunk with
        the tacho pulses among its events, and the JointState messages with their stamps."""
        omega_h, omega_n = sim.params.omega_h, sim.derived.omega_n
        datas: List[bytes] = []
        stamps = np.empty(0, dtype=np.int64)
        raw = chunk.samples.raw
        if want_joints and raw.shape[0]:
            t = chunk.samples.t
            if live_rate > 0:
                x = t * live_rate
                pick = np.abs(x - np.rint(x)) < GRID_TOLERANCE
            else:
                pick = np.zeros(t.shape, dtype=bool)
                pick[0] = True
            if pick.any():
                total = getattr(chunk.samples, 'phi_total', None)    # the kernel's counter
                phi_total = (total[pick] if total is not None else
                             self.tracker.at(raw[pick, R_TAU], raw[pick, R_STATE + PHI],
                                             omega_h))
                position = np.column_stack([phi_total / z for z in TEETH])
                velocity = np.tile(np.array(shaft_speeds(omega_h, omega_n)),
                                   (position.shape[0], 1))
                stamps = messages.to_ns(t[pick])
                datas = self.encoder.encode(stamps, position, velocity)
        _, pulses = self.tracker.advance(sim.tau, float(sim.state[PHI]), omega_h, omega_n,
                                         exact=kernel_phi_total(sim))
        self.pulses_total += len(pulses)
        return _with_events(chunk, tacho_events(pulses)), datas, stamps
