"""The work loop: when to integrate, how much at a time, and what a divergence does.

All work runs in the node's single-threaded executor: a timer on the steady clock integrates
pieces of simulation time and paces them against the wall clock, so parameter changes (also
executor callbacks) always land between two pieces, at a step boundary.  A piece is one chunk
(``chunk_duration``) cut to a bounded amount of work, so that services and diagnostics stay
responsive at any parameter values.

This part owns the pacing anchor (wall and simulation time of the last re-anchoring), the
measured wall time per step, the run state (stalled, holding, from rest), the diagnostics
window it fills and the counts of divergences and lag resets.
"""

from __future__ import annotations

import math
import time
from typing import Callable, List, Optional

import numpy as np
from rclpy.node import Node

from ...model import Chunk, Simulator
from ..settings import MAX_BLOCK_POINTS, NodeSettings
from .window import Window
from .publishing import ChunkPublisher
from .scenario_driver import ScenarioDriver

# Wall-time budget of one timer callback, so services and diagnostics stay responsive.
TICK_BUDGET_S = 0.03
FAST_TICK_BUDGET_S = 0.03
# Most RK4 steps in one Simulator.advance call (~10 ms on a current core): a heavy parameter
# set (many steps per period, high omega_h) is worked off in pieces between which the executor
# answers services, and no allocation grows with the parameter values.
MAX_STEPS_PER_PIECE = 60_000
# ... and at most this much wall time by the measured cost of a step (a loaded machine runs
# fewer steps per piece), so that a tick never stretches past about TICK_BUDGET_S.
PIECE_WALL_S = 0.015
# Timer period while a tick ended still behind: the next tick follows at once.  Without it the
# node's share of a core was capped at one tick's budget per period: chunk_duration 1 s at real
# time ticks every 0.1 s, one 15 ms piece per tick, RTF 0.33 at 0.15 core while warning
# "cannot keep up".  Back to the chunk's period as soon as a tick catches up.
CATCH_UP_PERIOD_S = 0.001
# Behind the wall clock by more than this (wall seconds) = give up catching up: re-anchor
# the pacing (no sample is dropped; simulation time just runs slower) and warn.
MAX_LAG_WALL_S = 0.5
WARN_THROTTLE_S = 5.0
# A set that diverges right after every reset gives many resets per chunk; bound the work.
MAX_RESETS_PER_CHUNK = 1000


class Pacer:
    """Integrates piece after piece on a steady-clock timer and hands each chunk on."""

    def __init__(self, node: Node, sim: Simulator, settings: Callable[[], NodeSettings],
                 scenario: ScenarioDriver, publishing: ChunkPublisher, steady_clock) -> None:
        self._node = node
        self._log = node.get_logger()
        self._sim = sim
        self._settings = settings
        self._scenario = scenario
        self._out = publishing
        self.window = Window()          # the current /diagnostics window
        self.holding = False            # reached stop_time
        self.stalled = False            # the rest state itself diverges: wait for a change
        self._from_rest = True          # no step made since the start or the last reset
        self._wall_per_step = 1e-7      # [s], measured while running
        self._wall0 = time.monotonic()
        self._sim0 = 0.0
        self.totals = {'divergences': 0, 'lag_resets': 0}
        self._period_ns = int(self.tick_period() * 1e9)
        self._timer = node.create_timer(self._period_ns * 1e-9, self.tick, clock=steady_clock)

    # -- the diagnostics window and the anchor -----------------------------------------------
    def next_window(self, now: float) -> Window:
        """The window so far; a new one starts at wall time ``now``."""
        done, self.window = self.window, Window(started=now)
        return done

    def achieved_factor(self) -> float:
        """Simulated seconds per wall second over the current diagnostics window."""
        wall = time.monotonic() - self.window.started
        return self.window.sim_seconds / wall if wall > 0 else 0.0

    def rebase(self) -> None:
        """Anchor the pacing at now: sim time t maps to wall time now + (t - t_now) / rtf."""
        self._wall0 = time.monotonic()
        self._sim0 = self._sim.t

    def resume(self) -> None:
        """A parameter changed: a stalled run may go on."""
        self.stalled = False

    def tick_period(self) -> float:
        """One chunk of simulation per period at the requested factor, within [1, 100] ms."""
        cfg = self._settings()
        rtf = cfg.real_time_factor
        if rtf <= 0:
            return 0.001
        return min(max(cfg.chunk_duration / rtf, 0.001), 0.1)

    def retime(self) -> None:
        """real_time_factor or chunk_duration changed: the timer follows."""
        self._period_ns = int(self.tick_period() * 1e9)
        self._timer.timer_period_ns = self._period_ns
        self._timer.reset()

    def _set_period(self, period: float) -> None:
        ns = int(period * 1e9)
        if ns != self._period_ns:
            self._period_ns = ns
            self._timer.timer_period_ns = ns
            self._timer.reset()

    def chunk_length(self) -> Optional[float]:
        """Simulation time of the next piece: a chunk, cut to a bounded amount of work."""
        cfg = self._settings()
        gear = self._sim.params
        per_step = self._sim.derived.mesh_period / gear.steps_per_period     # [s]
        steps = min(MAX_STEPS_PER_PIECE, max(1000, PIECE_WALL_S / self._wall_per_step))
        length = min(cfg.chunk_duration, steps * per_step, MAX_BLOCK_POINTS / cfg.fine_rate)
        stop = cfg.stop_time
        if stop > 0:
            left = stop - self._sim.t
            if left <= 1e-12:
                return None
            length = min(length, left)
        return length

    # -- the timer callback -------------------------------------------------------------------
    def tick(self) -> None:
        """The timer callback: work while behind the wall clock, within the tick's budget."""
        behind = self._work()
        self._set_period(CATCH_UP_PERIOD_S if behind else self.tick_period())

    def _work(self) -> bool:
        """Pieces until caught up with the wall clock or out of budget; True when the budget
        (not the clock) ended it at a real-time factor, i.e. the next tick should come now."""
        cfg = self._settings()
        if cfg.paused or self.stalled:
            self.rebase()
            return False
        rtf = cfg.real_time_factor
        start = time.monotonic()
        deadline = start + (TICK_BUDGET_S if rtf > 0 else FAST_TICK_BUDGET_S)
        due = math.inf
        while True:
            self._scenario.apply_due()          # scripted changes due now, via the router
            length = self.chunk_length()
            if length is None:
                if not self.holding:
                    self.holding = True
                    self._log.info(f'holding at stop_time {self._settings().stop_time:g} s')
                self.rebase()
                return False
            self.holding = False
            if rtf > 0:
                due = self._sim0 + (time.monotonic() - self._wall0) * rtf
                if self._sim.t >= due:
                    return False                # caught up (no lag to count)
            t0 = time.monotonic()
            steps = self.advance(length, deadline)
            t1 = time.monotonic()
            if steps > 0:       # wall time of one step, smoothed over the last pieces
                self._wall_per_step += 0.3 * ((t1 - t0) / steps - self._wall_per_step)
            if (self.stalled or not self._node.context.ok()
                    or t1 + (t1 - t0) >= deadline):  # the next piece would overrun the tick
                break
        if rtf > 0 and math.isfinite(due):
            self._after_tick(due, rtf, self._settings().chunk_duration)
        return rtf > 0 and not self.stalled and self._node.context.ok()

    def _after_tick(self, due: float, rtf: float, chunk_duration: float) -> None:
        """Count a late tick; far behind, give up catching up (re-anchor) and warn."""
        lag = (due - self._sim.t) / rtf
        if lag > chunk_duration / rtf:
            self.window.behind += 1
        if lag > MAX_LAG_WALL_S:
            self.totals['lag_resets'] += 1
            self.window.lag_resets += 1
            self.rebase()
            achieved = self.achieved_factor()
            self._log.warn(
                f'cannot keep up: achieved real-time factor {achieved:.3g} of '
                f'{rtf:g} requested; simulation time runs slower (no samples dropped)',
                throttle_duration_sec=WARN_THROTTLE_S)

    # -- one piece ----------------------------------------------------------------------------
    def advance(self, length: float, deadline: float = math.inf) -> int:
        """One piece, published as one chunk: normally one ``Simulator.advance``; a scenario
        cuts it at its boundaries and sets its changes in between (ros/scenario_driver.py),
        so a 1 ms ramp does not multiply the clouds per second."""
        target = self._sim.t + length
        want = self._out.wants_joints()
        parts: List[Chunk] = []
        joints: List[bytes] = []
        stamps = []
        while True:
            part = self._integrate(self._scenario.limit(target - self._sim.t), deadline)
            part, datas, st = self._out.shaft_piece(part, want)
            parts.append(part)
            joints += datas
            stamps.append(st)
            if (target - self._sim.t <= 1e-12 or self.stalled or part.steps == 0
                    or time.monotonic() >= deadline):
                break
            self._scenario.apply_due()
        chunk = Chunk.concat(parts)
        self.window.add(chunk)
        self._out.publish_chunk(chunk)
        if joints:
            self._out.publish_joints(joints, np.concatenate(stamps))
        return chunk.steps

    def _integrate(self, length: float, deadline: float) -> Chunk:
        """``Simulator.advance``; a divergence resets and goes on.

        A set that diverges again right after every reset ends the piece at ``deadline`` (or
        after MAX_RESETS_PER_CHUNK resets); the next tick goes on from there.
        """
        chunk = self._sim.advance(length)
        self._from_rest &= chunk.steps == 0
        if chunk.diverged:
            parts = [chunk]
            target = chunk.t_start + length
            while chunk.diverged and not self._on_divergence(chunk):
                left = target - self._sim.t
                if (left <= 1e-12 or len(parts) >= MAX_RESETS_PER_CHUNK
                        or time.monotonic() >= deadline):
                    break
                chunk = self._sim.advance(left)
                self._from_rest &= chunk.steps == 0
                parts.append(chunk)
            chunk = Chunk.concat(parts)
        return chunk

    def _on_divergence(self, chunk: Chunk) -> bool:
        """Report, reset to static equilibrium; True if no progress is possible at all."""
        self.totals['divergences'] += 1
        self.window.divergences += 1
        # A piece may end just before the diverging step, so that the next one diverges at
        # once: only a divergence in the first step after a (re)start from rest is a stall.
        stalled = chunk.steps == 0 and self._from_rest
        if stalled:
            # Diverges in the first step from the rest state: wait for a parameter change.
            self.stalled = True
            self.window.stalls += 1
        self._log.error(
            f'numerical divergence at t = {self._sim.t:.6f} s (|state| beyond '
            f'{self._settings().divergence_limit:g} b_c or not finite); state reset to static '
            f'equilibrium; parameters: {self._sim.params.to_dict()}',
            throttle_duration_sec=WARN_THROTTLE_S)
        self._sim.reset()
        self._from_rest = True
        return stalled
