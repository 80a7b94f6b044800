"""Simulators of several runs advanced together on the lane kernel, by simulation time.

A corpus integrates many runs that differ in their parameters (speed, load, fault, severity)
over the same span of time.  :class:`LaneGroup` holds them as the lanes of one
:func:`lanes.advance_sampled` call: each lane has its own step (omega_h), its own number of
steps per chunk, its own sample grid and its own parameter changes, and the SIMD pass moves
all of them at once.

Why it can stand in for :class:`~gear_dyn_ros.model.simulator.Simulator`: lane l's chunks are
exactly what ``Simulator(params[l], sample_rate).advance`` returns for the same durations and
the same parameter changes, bit for bit (test/model/test_lane_group.py): the step counts, the
sample grid, the carried F(y) and the rule for when it is recomputed are the Simulator's, and
the lane kernel reproduces the scalar kernel per lane.  :meth:`LaneGroup.lane` gives a view with
the part of the Simulator's interface a scenario driver uses (``t``, ``tau``, ``state``,
``params``, ``derived``, ``set_params``).

Runs with rolling-element bearing defects or unbalance (a bearing block behind the packed
parameters, whose impulse rows change with every chunk) are not lane runs: the lane kernel's
parameter matrix has the plain layout only, so :class:`LaneGroup` refuses them and they stay
on the Simulator.
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence

import numpy as np

from . import bearing_trains, lanes
from .derived import derive, pack, static_equilibrium
from .layout import EVENT_ROW, N_PARAMS, N_STATE, PHI, ROW, T_COS, T_SIN, T_VALID
from .params import GearParams, STRUCTURAL
from .simulator import Chunk, DEFAULT_LIMIT, Events, Samples

__all__ = ['LaneGroup', 'LaneView', 'lane_ready']


def _packed(params: GearParams) -> np.ndarray:
    """The kernel vector a Simulator would make (bearing trains of seed 0 included)."""
    d = derive(params)
    return bearing_trains.BearingTrains(0).packed(pack(params, d), params, d)


def lane_ready(params: GearParams) -> bool:
    """Whether a run with these parameters can be a lane (no bearing block)."""
    return _packed(params).shape[0] == N_PARAMS


class LaneView:
    """Lane l of a group through the Simulator's interface (what a scenario driver reads)."""

    def __init__(self, group: 'LaneGroup', lane: int) -> None:
        self._group = group
        self._lane = lane

    @property
    def params(self) -> GearParams:
        return self._group._params[self._lane]

    @property
    def derived(self):
        return self._group._derived[self._lane]

    @property
    def tau(self) -> float:
        return float(self._group._carry.tau[self._lane])

    @property
    def t(self) -> float:
        return self.tau / self.derived.omega_n

    @property
    def state(self) -> np.ndarray:
        return self._group._carry.y[:, self._lane].copy()

    def set_params(self, **changes) -> GearParams:
        """Simulator.set_params for this lane: validated, at the next step boundary."""
        return self._group.set_params(self._lane, **changes)


class LaneGroup:
    """L runs, each starting at rest in the static equilibrium of its parameters at t = 0."""

    def __init__(self, params: Sequence[GearParams], sample_rate: float = 51200.0,
                 events: bool = True, divergence_limit: float = DEFAULT_LIMIT) -> None:
        if not params:
            raise ValueError('a lane group needs at least one run')
        if not (sample_rate >= 0.0 and math.isfinite(sample_rate)):
            raise ValueError(f'sample_rate: must be >= 0 and finite, got {sample_rate}')
        self._params: List[GearParams] = []
        self._derived = []
        L = len(params)
        self._P = np.zeros((L, N_PARAMS))
        self._dy_p: List[Optional[np.ndarray]] = [None] * L
        y = np.zeros((L, N_STATE))
        for i, p in enumerate(params):
            p.validate()
            self._apply(i, p, new=True)
            y[i] = static_equilibrium(p)
        self._carry = lanes.new_carry(y)
        # The Simulator's trigonometry at the start, from Python's math as it does it.
        for i in range(L):
            self._carry.trig[T_COS, i] = math.cos(y[i, PHI])
            self._carry.trig[T_SIN, i] = math.sin(y[i, PHI])
            self._carry.trig[T_VALID, i] = 0.0
        self._goal_tau = np.zeros(L)
        self._events = bool(events)
        self._limit = float(divergence_limit)
        self._rate = float(sample_rate)
        self._grid = lanes.LaneGrid(np.zeros(L), np.zeros(L), np.zeros(L, dtype=np.int64),
                                    np.zeros(L, dtype=np.int64))

    def __len__(self) -> int:
        return len(self._params)

    def lane(self, i: int) -> LaneView:
        return LaneView(self, i)

    def _apply(self, i: int, params: GearParams, new: bool = False) -> None:
        p = _packed(params)
        if p.shape[0] != N_PARAMS:
            raise ValueError('bearing defects and unbalance run on the Simulator, not on lanes '
                             '(their impulse rows are not in the lane layout)')
        if new:
            self._params.append(params)
            self._derived.append(derive(params))
        else:
            self._params[i] = params
            self._derived[i] = derive(params)
        self._P[i] = p

    def set_params(self, i: int, **changes) -> GearParams:
        """Validate and apply live changes to lane i (Simulator.set_params)."""
        old = self._params[i]
        structural = sorted(k for k in changes
                            if k in STRUCTURAL and changes[k] != getattr(old, k))
        if structural:
            raise ValueError(f'{structural} are structural: they cannot change while running')
        new = old.with_changes(**changes)
        self._apply(i, new)
        # As the Simulator: F(y) is recomputed unless the vector is the one it was made with.
        same = self._dy_p[i] is not None and np.array_equal(self._P[i], self._dy_p[i])
        self._carry.trig[T_VALID, i] = 1.0 if same else 0.0
        return new

    def advance(self, durations: Sequence[Optional[float]]) -> List[Optional[Chunk]]:
        """Advance lane l by ``durations[l]`` seconds (None: not at all, no chunk); the chunks
        are the Simulator's for the same calls."""
        L = len(self)
        if len(durations) != L:
            raise ValueError(f'{len(durations)} durations for {L} lanes')
        carry, grid = self._carry, self._grid
        h = np.array([d.step for d in self._derived])
        t_start = [self.lane(i).t for i in range(L)]
        n_steps = np.zeros(L, dtype=np.int64)
        for i, dur in enumerate(durations):
            if dur is None or carry.status[i] != lanes.OK:
                continue
            if not (dur >= 0.0 and math.isfinite(dur)):
                raise ValueError(f'duration must be >= 0 and finite, got {dur}')
            d = self._derived[i]
            tau = float(carry.tau[i])
            self._goal_tau[i] = max(self._goal_tau[i], tau) + dur * d.omega_n
            n_steps[i] = max(0, math.ceil((self._goal_tau[i] - tau) / h[i] - 1e-9))
            grid.dtau[i] = d.omega_n / self._rate if self._rate > 0 else 0.0
        dtau = np.where(grid.dtau > 0, grid.dtau, np.inf)
        cap_s = int(np.max(n_steps * h / dtau + h / dtau)) + 8 if self._rate > 0 else 1
        spp = np.array([p.steps_per_period for p in self._params])
        cap_p = int(np.max(n_steps // spp)) + 4
        cap_e = 256 + int(np.max(n_steps)) // 8
        stopped = carry.status != lanes.OK         # diverged in an earlier call
        before = lanes.LaneCarry(*(a.copy() for a in carry))
        k_before = grid.k_next.copy()
        while True:
            out = lanes.new_outputs(L, cap_p, cap_e if self._events else 0)
            smp = lanes.LaneSamples(np.empty((L, max(cap_s, 4), ROW)),
                                    np.zeros(L, dtype=np.int64))
            grid.n_steps[:] = n_steps
            run = lanes.LaneRun(h, 0, self._events, False, self._limit)
            lanes.advance_sampled(carry, self._P, run, grid, out, smp)
            lost = self._events and bool(np.any(out.kinds.sum(axis=1) > out.n_events))
            if not lost and not np.any(out.n_poincare > cap_p) and not np.any(smp.n > cap_s):
                break
            # A buffer was too small: the calls are deterministic, so run them again from
            # the state before, with room to spare (as the Simulator grows its event buffer).
            for a, s in zip(carry, before):
                a[...] = s
            grid.k_next[...] = k_before
            cap_e *= 4
            cap_p *= 2
            cap_s *= 2
        # A lane that took no step is left as the Simulator leaves it (which then calls no
        # kernel): the kernel made its F(y) where it was invalid; it is made at its next step,
        # with the parameters in force then.
        idle = np.flatnonzero(n_steps == 0)
        carry.dy[:, idle] = before.dy[:, idle]
        carry.trig[:, idle] = before.trig[:, idle]
        chunks: List[Optional[Chunk]] = []
        for i, dur in enumerate(durations):
            if dur is None or stopped[i]:
                chunks.append(None if dur is None else self._empty(i, t_start[i]))
                continue
            diverged = bool(carry.status[i] == lanes.DIVERGED)
            if diverged:
                self._goal_tau[i] = float(carry.tau[i])
            if n_steps[i]:
                self._dy_p[i] = self._P[i].copy()
            p, d = self._params[i], self._derived[i]
            chunks.append(Chunk(
                samples=Samples.from_rows(smp.rows[i, :smp.n[i]].copy(), p, d),
                poincare=Samples.from_rows(out.poincare[i, :out.n_poincare[i]].copy(), p, d),
                events=Events.from_rows(out.events[i, :out.n_events[i]].copy(), d),
                t_start=t_start[i], t_end=self.lane(i).t, steps=int(out.steps[i]),
                diverged=diverged))
        return chunks

    def _empty(self, i: int, t: float) -> Chunk:
        """The chunk of a lane that diverged before: nothing, as a stopped Simulator gives."""
        p, d = self._params[i], self._derived[i]
        return Chunk(samples=Samples.from_rows(np.empty((0, ROW)), p, d),
                     poincare=Samples.from_rows(np.empty((0, ROW)), p, d),
                     events=Events.from_rows(np.empty((0, EVENT_ROW)), d),
                     t_start=t, t_end=t, steps=0, diverged=True)
