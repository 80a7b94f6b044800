"""The one engine: a stateful simulator that advances by simulation time in chunks.

The node, the recorder, the analysis and the sweeps all run this (or, for sweeps, the same
``kernel.integrate``).  Results are chunk-independent: advancing 1 s once or 0.01 s a hundred
times gives the same samples, because steps sit on one fixed grid and the output sample grid
is absolute in simulation time.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Optional, Sequence, TypeVar

import numpy as np

from . import bearing_trains, kernel
from .derived import Derived, derive, pack, static_equilibrium
from .faults import GEAR_TEETH, PINION_TEETH, stiffness_factor
from .layout import (C_EVENTS, C_NEXT_SAMPLE, C_POINCARE, C_SAMPLES, C_STATUS, C_STEPS, D,
                     E_CHANNEL, E_KIND, E_POSITION, E_TAU, E_VELOCITY, EVENT_ROW, MESH, N_COORD,
                     N_COUNTS, N_PARAMS, N_STATE, PHI, R_ACC, R_MESH, R_STATE, R_TAU, ROW,
                     T_VALID, VEL)
from .params import GearParams, STRUCTURAL
from ..contract.events import CHANNEL_NAMES, KIND_NAMES  # noqa: F401 (re-exported)

COORD_NAMES = ('X1', 'Y1', 'Z1', 'X2', 'Y2', 'Z2', 'D')
DEFAULT_LIMIT = 1.0e3     # |state| bound in b_c units (1 cm at b_c = 10 um): beyond = diverged

_Rows = TypeVar('_Rows')      # Samples or Events


def _dead_zone(x: np.ndarray, b: float) -> np.ndarray:
    return np.where(x > b, x - b, np.where(x < -b, x + b, 0.0))


@dataclass(frozen=True)
class Samples:
    """Output rows in SI, converted with one vectorised pass; ``raw`` keeps the kernel rows.

    Bearing arrays are ``(n, 6)`` in the order pinion x, y, z, gear x, y, z.  ``gear_force`` is
    the mesh force acting on the gear, ``(n, 3)`` [N], as the equations integrate it.
    """

    raw: np.ndarray             # (n, 24) [tau, state(16), accelerations(7)], dimensionless
    t: np.ndarray               # simulation time [s]
    delta: np.ndarray           # mesh displacement [m]
    delta_dot: np.ndarray       # [m/s]
    delta_ddot: np.ndarray      # [m/s^2]
    mesh_force: np.ndarray      # F_n = k(t) f(delta) + c_m delta_dot [N]
    gear_force: np.ndarray      # (n, 3) [N]
    disp: np.ndarray            # (n, 6) bearing displacements [m]
    vel: np.ndarray             # (n, 6) [m/s]
    acc: np.ndarray             # (n, 6) housing accelerations [m/s^2]
    phi: np.ndarray             # mesh phase [rad] in [0, 2 pi)
    phi_total: np.ndarray       # unwrapped mesh phase 2 pi m + phi [rad] (float64)

    def __len__(self) -> int:
        return self.raw.shape[0]

    @property
    def mesh_cycle(self) -> np.ndarray:
        """Mesh cycles completed, m (float64 integers): pinion tooth m mod 8 is in mesh."""
        return self.raw[:, R_MESH]

    @property
    def pinion_angle(self) -> np.ndarray:
        """Pinion shaft angle phi_total / z1 [rad], unwrapped (z1 = 8)."""
        return self.phi_total / PINION_TEETH

    @property
    def gear_angle(self) -> np.ndarray:
        """Gear shaft angle phi_total / z2 [rad], unwrapped (z2 = 41)."""
        return self.phi_total / GEAR_TEETH

    @property
    def tau(self) -> np.ndarray:
        return self.raw[:, R_TAU]

    @property
    def coords(self) -> np.ndarray:
        """Dimensionless coordinates (n, 7): X1..Z2, D."""
        return self.raw[:, R_STATE:R_STATE + N_COORD]

    @property
    def velocities(self) -> np.ndarray:
        """Dimensionless velocities (n, 7) with respect to tau."""
        return self.raw[:, R_STATE + VEL:R_STATE + VEL + N_COORD]

    @classmethod
    def concat(cls, parts: Sequence['Samples']) -> 'Samples':
        """Consecutive sample runs as one, field by field (see :func:`concat_fields`)."""
        return concat_fields(parts)

    @classmethod
    def from_rows(cls, raw: np.ndarray, params: GearParams, d: Derived) -> 'Samples':
        b_c, w = d.b_c, d.omega_n
        q = raw[:, R_STATE:R_STATE + N_COORD]
        v = raw[:, R_STATE + VEL:R_STATE + VEL + N_COORD]
        a = raw[:, R_ACC:R_ACC + N_COORD]
        phi = raw[:, R_STATE + PHI]
        k_t = 1.0 - params.epsilon * np.cos(phi)
        if raw.shape[0]:
            k_t = k_t * stiffness_factor(raw[:, R_MESH], phi, pack(params, d))
        f_n = (d.k_m * b_c * k_t * _dead_zone(q[:, D], d.backlash_bar)
               + d.c_m * b_c * w * v[:, D])
        direction = np.array([d.a[0], d.ysign * d.a[1], -d.a[2]])
        return cls(
            raw=raw, t=raw[:, R_TAU] / w,
            delta=q[:, D] * b_c, delta_dot=v[:, D] * b_c * w, delta_ddot=a[:, D] * b_c * w * w,
            mesh_force=f_n, gear_force=f_n[:, None] * direction[None, :],
            disp=q[:, :6] * b_c, vel=v[:, :6] * b_c * w, acc=a[:, :6] * b_c * w * w,
            phi=phi, phi_total=2.0 * np.pi * raw[:, R_MESH] + phi,
        )


@dataclass(frozen=True)
class Events:
    """Clearance crossings located inside the kernel, in SI."""

    t: np.ndarray               # event time [s]
    kind: np.ndarray            # int codes, see KIND_NAMES
    channel: np.ndarray         # 0 mesh, 1..6 bearings (CHANNEL_NAMES)
    velocity: np.ndarray        # relative normal velocity at the crossing [m/s]
    position: np.ndarray        # the clearance level crossed [m] (+-b or +-b_ij)

    def __len__(self) -> int:
        return self.t.shape[0]

    @classmethod
    def concat(cls, parts: Sequence['Events']) -> 'Events':
        """Event lists one after the other, field by field (see :func:`concat_fields`)."""
        return concat_fields(parts)

    @classmethod
    def from_rows(cls, raw: np.ndarray, d: Derived) -> 'Events':
        return cls(t=raw[:, E_TAU] / d.omega_n, kind=raw[:, E_KIND].astype(np.int64),
                   channel=raw[:, E_CHANNEL].astype(np.int64),
                   velocity=raw[:, E_VELOCITY] * d.b_c * d.omega_n,
                   position=raw[:, E_POSITION] * d.b_c)

    def names(self) -> list:
        return [KIND_NAMES[int(k)] for k in self.kind]


@dataclass(frozen=True)
class Chunk:
    """What one ``advance`` produced."""

    samples: Samples
    poincare: Samples
    events: Events
    t_start: float
    t_end: float
    steps: int
    diverged: bool

    @classmethod
    def concat(cls, parts: Sequence['Chunk']) -> 'Chunk':
        """Consecutive chunks (pieces of one run cut by resets or scenario boundaries) as one:
        the rows joined, the span from the first start to the last end.  One chunk comes back
        as it is, so the common case copies nothing."""
        if len(parts) == 1:
            return parts[0]
        return cls(samples=Samples.concat([c.samples for c in parts]),
                   poincare=Samples.concat([c.poincare for c in parts]),
                   events=Events.concat([c.events for c in parts]),
                   t_start=parts[0].t_start, t_end=parts[-1].t_end,
                   steps=sum(c.steps for c in parts), diverged=any(c.diverged for c in parts))


def concat_fields(parts: Sequence[_Rows]) -> _Rows:
    """Samples or Events joined field by field; a single part is returned as it is."""
    first = parts[0]
    if len(parts) == 1:
        return first
    return type(first)(**{f.name: np.concatenate([getattr(x, f.name) for x in parts])
                          for f in fields(first)})


class Simulator:
    """Holds the state of one run and advances it; parameters change only at step boundaries."""

    def __init__(self, params: Optional[GearParams] = None, sample_rate: float = 51200.0,
                 state: Optional[np.ndarray] = None, events: bool = True,
                 divergence_limit: float = DEFAULT_LIMIT, bearing_seed: int = 0) -> None:
        self._params = params if params is not None else GearParams()
        self._params.validate()
        self._derived = derive(self._params)
        self._trains = bearing_trains.BearingTrains(bearing_seed)
        self._p = self._packed(self._params, self._derived)
        self._dy_p: Optional[np.ndarray] = None     # the packed parameters F(y) was made with
        self._y = _full_state(state if state is not None else static_equilibrium(self._params))
        self._dy = np.zeros(N_STATE)
        self._trig = np.array([math.cos(self._y[PHI]), math.sin(self._y[PHI]), 0.0])
        self._tau = np.zeros(1)
        self._carry = kernel.Carry(self._y, self._dy, self._trig, self._tau)
        self._goal_tau = 0.0
        self._events = bool(events)
        self._limit = float(divergence_limit)
        self._counts = np.zeros(N_COUNTS, dtype=np.int64)
        self._sample_rate = 0.0
        self._grid_tau0 = 0.0
        self.set_sample_rate(sample_rate)

    # -- read-only views -------------------------------------------------------------------
    @property
    def params(self) -> GearParams:
        return self._params

    @property
    def derived(self) -> Derived:
        return self._derived

    @property
    def tau(self) -> float:
        return float(self._tau[0])

    @property
    def t(self) -> float:
        """Simulation time [s] of the current state."""
        return self.tau / self._derived.omega_n

    @property
    def state(self) -> np.ndarray:
        return self._y.copy()

    @property
    def sample_rate(self) -> float:
        return self._sample_rate

    @property
    def divergence_limit(self) -> float:
        """|state| bound (b_c units) beyond which a run counts as diverged."""
        return self._limit

    @divergence_limit.setter
    def divergence_limit(self, limit: float) -> None:
        if not limit > 0.0:
            raise ValueError(f'divergence_limit must be > 0, got {limit}')
        self._limit = float(limit)

    @property
    def step(self) -> float:
        """RK4 step in tau."""
        return self._derived.step

    # -- changes (take effect at the next step boundary) -------------------------------------
    def set_params(self, **changes) -> GearParams:
        """Validate and apply live changes; the state (and phase) is never touched."""
        structural = sorted(k for k in changes
                            if k in STRUCTURAL and changes[k] != getattr(self._params, k))
        if structural:
            raise ValueError(f'{structural} are structural: they cannot change while running')
        new = self._params.with_changes(**changes)
        self.apply_params(new)
        return new

    def apply_params(self, params: GearParams) -> None:
        """Take a parameter set the caller has validated (the node validates once, on set)."""
        self._params = params
        self._derived = derive(params)
        self._p = self._packed(params, self._derived)
        # F(y) depends on the parameters: recompute it at the next step, unless they are the
        # very ones it was made with (a change undone before any step, or a no-op set): the
        # carried F(y) is then exactly what an uninterrupted run carries, whereas a recomputed
        # one may differ in the last bit (after a split step it was made with libm's cos/sin,
        # the carried pair is the rotated one), and the run would no longer equal the run
        # without the change.
        same = self._dy_p is not None and np.array_equal(self._p, self._dy_p)
        self._trig[T_VALID] = 1.0 if same else 0.0

    def _packed(self, params: GearParams, d: Derived) -> np.ndarray:
        """derived.pack's vector, followed by the bearing block's header while a bearing defect
        or an unbalance is set (or a defect's train has started): model/bearing_force.py."""
        p = pack(params, d)
        if bearing_trains.active(params) or any(t.started for t in self._trains.trains):
            return np.concatenate([p, bearing_trains.header(params, d)])
        return p

    def _kernel_vector(self, n_steps: int) -> np.ndarray:
        """The vector the kernel reads for the next n_steps: with the bearing block's impulse
        rows for the phase span of those steps when there is a block."""
        if self._p.shape[0] == N_PARAMS:
            return self._p
        phi0 = 2.0 * math.pi * self._y[MESH] + self._y[PHI]
        phi1 = phi0 + n_steps * self.step * self._params.omega_h
        head = self._p[N_PARAMS:]
        return np.concatenate([self._p[:N_PARAMS], self._trains.block(
            self._params, self._derived, head, phi0, phi1)])

    @property
    def bearing_seed(self) -> int:
        """Seed of the bearing defects' slip streams."""
        return self._trains.seed

    def set_sample_rate(self, sample_rate: float) -> None:
        """Output grid t_k = t_0 + k / rate, restarted right after the last sample emitted."""
        if not (sample_rate >= 0.0 and math.isfinite(sample_rate)):
            raise ValueError(f'sample_rate: must be >= 0 and finite, got {sample_rate}')
        w = self._derived.omega_n
        if self._sample_rate > 0.0 and self._counts[C_NEXT_SAMPLE] > 0:
            last = self._grid_tau0 + (self._counts[C_NEXT_SAMPLE] - 1) * w / \
                self._sample_rate
            start = last + (w / sample_rate if sample_rate > 0 else 0.0)
        else:
            start = self.tau
        self._sample_rate = float(sample_rate)
        self._grid_tau0 = start
        self._counts[C_NEXT_SAMPLE] = 0

    def reset(self, state: Optional[np.ndarray] = None) -> None:
        """Put the system back at rest (static equilibrium) keeping time, mesh phase and cycle."""
        phi, m = self._y[PHI], self._y[MESH]
        self._y[:] = _full_state(static_equilibrium(self._params) if state is None else state)
        self._y[PHI] = phi
        self._y[MESH] = m
        self._trig[T_VALID] = 0.0
        self._dy_p = None

    # -- the work ---------------------------------------------------------------------------
    def advance(self, duration: float) -> Chunk:
        """Integrate ``duration`` seconds of simulation time (rounded up to whole steps)."""
        if not (duration >= 0.0 and math.isfinite(duration)):
            raise ValueError(f'duration must be >= 0 and finite, got {duration}')
        d = self._derived
        t_start = self.t
        self._goal_tau = max(self._goal_tau, self.tau) + duration * d.omega_n
        h = self.step
        n_steps = max(0, math.ceil((self._goal_tau - self.tau) / h - 1e-9))
        dtau = d.omega_n / self._sample_rate if self._sample_rate > 0 else 0.0
        est_s = int(n_steps * h / dtau) + int(h / dtau) + 8 if dtau > 0 else 1
        est_p = n_steps // self._params.steps_per_period + 4
        parts_s, parts_p, parts_e = [], [], []
        cap_e = 256
        diverged = False
        remaining = n_steps
        done = 0
        kp = self._kernel_vector(n_steps)
        while remaining > 0:
            out = kernel.Outputs(np.empty((max(est_s, 4), ROW)), np.empty((est_p, ROW)),
                                 np.empty((cap_e, EVENT_ROW)), self._counts)
            run = kernel.Run(h, remaining, self._grid_tau0, dtau, self._events, self._limit)
            kernel.integrate(self._carry, kp, run, out)
            self._dy_p = self._p
            c = self._counts
            parts_s.append(out.samples[:c[C_SAMPLES]])
            parts_p.append(out.poincare[:c[C_POINCARE]])
            parts_e.append(out.events[:c[C_EVENTS]])
            remaining -= int(c[C_STEPS])
            done += int(c[C_STEPS])
            status = int(c[C_STATUS])
            if status == kernel.DIVERGED:
                diverged = True
                self._goal_tau = self.tau
                break
            if status == kernel.BUFFER_FULL:
                cap_e *= 4
        return Chunk(
            samples=Samples.from_rows(_concat(parts_s, ROW), self._params, d),
            poincare=Samples.from_rows(_concat(parts_p, ROW), self._params, d),
            events=Events.from_rows(_concat(parts_e, EVENT_ROW), d),
            t_start=t_start, t_end=self.t, steps=done, diverged=diverged)

    def advance_periods(self, periods: float) -> Chunk:
        """Integrate a number of mesh periods at the current omega_h."""
        return self.advance(periods * self._derived.mesh_period)


def _full_state(state: np.ndarray) -> np.ndarray:
    """A float64 state of N_STATE entries; a state without the mesh counter starts at cycle 0."""
    y = np.array(state, dtype=np.float64)
    if y.shape == (MESH,):
        y = np.append(y, 0.0)
    if y.shape != (N_STATE,):
        raise ValueError(f'state must have {N_STATE} entries (or {MESH} without the mesh '
                         'counter; see model/layout.py)')
    if not (y[MESH] >= 0.0 and float(y[MESH]).is_integer()):
        raise ValueError(f'state[{MESH}] (mesh cycles) must be a whole number >= 0')
    return y


def _concat(parts: list, width: int) -> np.ndarray:
    if not parts:
        return np.empty((0, width))
    if len(parts) == 1:
        return parts[0]
    return np.concatenate(parts)
