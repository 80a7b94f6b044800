"""Largest Lyapunov exponent by the two-trajectory (Benettin) method.

The estimator is generic over an ``advance(y, aux, p) -> status`` numba function that moves a
state ``y`` (and its side state ``aux``) on by one renormalisation interval, so the very same
code is validated on the Lorenz system (published exponent 0.906) and run on the gear model.
The two-trajectory method needs no Jacobian, which matters here: the dead zones of eq. (19)
are piecewise linear, and a tangent map would need jump conditions at every kink.

The gear's ``advance`` is ``kernel.integrate`` over one mesh period: the model is integrated by
its one integrator, never by a copy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Optional, Sequence, Tuple

import numba as nb
import numpy as np

from ..model import kernel, lanes
from ..model.derived import derive, lane_table, pack
from ..model.layout import N_DYN, N_STATE, N_TRIG
from ..model.params import GearParams
from . import stepper

DEFAULT_D0 = 1.0e-8         # initial separation (state units: b_c for the gear)
GEAR_MASK = np.array([1.0] * N_DYN + [0.0] * (N_STATE - N_DYN))  # not phi, mesh count

# aux layout of the gear advance: [tau, h, steps per interval, divergence limit]
AUX_TAU, AUX_H, AUX_STEPS, AUX_LIMIT = range(4)


@nb.njit(cache=True)
def renormalise(y, yp, mask, d0):
    """Distance of yp from y over the masked coordinates; pull yp back to d0 along it.

    Unmasked coordinates are copied from the reference.  Returns log(d / d0); -inf if the two
    trajectories coincide exactly (no direction is left to follow) and NaN if d is not
    finite, so the caller can stop.
    """
    d2 = 0.0
    for i in range(y.shape[0]):
        if mask[i] != 0.0:
            e = yp[i] - y[i]
            d2 += e * e
    d = math.sqrt(d2)
    if not d > 0.0 or not math.isfinite(d):
        return -math.inf if d == 0.0 else math.nan
    s = d0 / d
    for i in range(y.shape[0]):
        if mask[i] != 0.0:
            yp[i] = y[i] + (yp[i] - y[i]) * s
        else:
            yp[i] = y[i]
    return math.log(d / d0)


@nb.njit(cache=True)
def perturb(y, yp, mask, d0):
    """yp = y + a displacement of length d0 along the diagonal of the masked coordinates."""
    norm = 0.0
    for i in range(y.shape[0]):
        if mask[i] != 0.0:
            norm += 1.0
    e = d0 / math.sqrt(norm)
    for i in range(y.shape[0]):
        yp[i] = y[i] + e if mask[i] != 0.0 else y[i]


@nb.njit(cache=True)
def benettin(advance, y, aux, p, mask, d0, n_discard, n_intervals, logs):
    """Run reference and perturbed copies side by side; logs[k] = log stretch of interval k.

    The first ``n_discard`` intervals let the separation align with the most unstable
    direction and are not stored.  ``y``/``aux`` are advanced in place (the reference ends
    where the estimate ends).  Returns the number of stored intervals (fewer than
    ``n_intervals`` if a trajectory diverged or the separation became singular).
    """
    yp = np.empty_like(y)
    perturb(y, yp, mask, d0)
    auxp = aux.copy()
    stored = 0
    for k in range(n_discard + n_intervals):
        if advance(y, aux, p) != 0 or advance(yp, auxp, p) != 0:
            break
        g = renormalise(y, yp, mask, d0)
        if not math.isfinite(g):
            break
        for i in range(aux.shape[0]):
            auxp[i] = aux[i]
        if k >= n_discard:
            logs[stored] = g
            stored += 1
    return stored


@nb.njit(cache=True)
def gear_advance(y, aux, p):
    """One renormalisation interval of the gear model: ``aux[AUX_STEPS]`` kernel steps.

    cos/sin(phi) and F(y) are rebuilt from ``y`` on entry, so nothing but ``y`` and tau is
    carried between intervals (the perturbed copy's ``y`` is rewritten at each renormalisation).
    """
    n_steps = int(aux[AUX_STEPS])
    out = stepper.new_outputs(n_steps // 8 + 4)
    carry = kernel.Carry(y, np.empty(N_STATE), np.empty(N_TRIG), np.empty(1))
    stepper.invalidate(y, carry.trig)
    carry.tau[0] = aux[AUX_TAU]
    status = stepper.advance_steps(carry, p, aux[AUX_H], n_steps, out, aux[AUX_LIMIT])
    tau = carry.tau
    aux[AUX_TAU] = tau[0]
    return 0 if status == stepper.OK else 1


@nb.njit(cache=True)
def _pairs_interval(pair, S, aux_tau, k, n_discard, running, logs, stored, d0):
    """After one interval of every pair: what benettin does after its two advance() calls."""
    y = np.empty(N_STATE)
    yp = np.empty(N_STATE)
    for j in range(S):
        if not running[j]:
            continue
        if pair.status[j] != 0 or pair.status[S + j] != 0:
            running[j] = False
            pair.status[j] = 1
            pair.status[S + j] = 1
            continue
        for i in range(N_STATE):
            y[i] = pair.y[i, j]
            yp[i] = pair.y[i, S + j]
        g = renormalise(y, yp, GEAR_MASK, d0)
        if not math.isfinite(g):
            running[j] = False
            pair.status[j] = 1
            pair.status[S + j] = 1
            continue
        for i in range(N_STATE):
            pair.y[i, S + j] = yp[i]
        aux_tau[j] = pair.tau[j]
        if k >= n_discard:
            logs[j, stored[j]] = g
            stored[j] += 1
    for j in range(2 * S):                 # gear_advance rebuilds cos/sin and F from y
        lanes.invalidate(pair, j)
        pair.tau[j] = aux_tau[j % S]


def lane_exponents(params: Sequence[GearParams], states: np.ndarray, periods: int,
                   discard: int, d0: float = DEFAULT_D0, limit: float = 1.0e3,
                   advance=None) -> Tuple[np.ndarray, np.ndarray]:
    """benettin(gear_advance, ...) for many points at once on the lane-batched kernel.

    Reference and perturbed copy of each point are two lanes, renormalised every mesh period;
    the sequence per point is that of :func:`benettin` with :func:`gear_advance`, so the logs
    are bit for bit those of the scalar estimator.  Returns (logs (S, periods), stored (S)).
    """
    S = len(params)
    P = lane_table(list(params), 'lane_exponents')
    h = np.array([derive(p).step for p in params])
    spp = np.array([p.steps_per_period for p in params])
    if np.any(spp != spp[0]):
        raise ValueError('lane_exponents: all points need the same steps_per_period')
    y0 = np.asarray(states, dtype=np.float64)
    yp0 = np.empty_like(y0)
    for j in range(S):
        perturb(y0[j], yp0[j], GEAR_MASK, d0)
    pair = lanes.new_carry(np.concatenate([y0, yp0]))
    P2 = np.ascontiguousarray(np.concatenate([P, P]))
    run = lanes.LaneRun(np.concatenate([h, h]), int(spp[0]), False, False, float(limit))
    out = lanes.new_outputs(2 * S, int(spp[0]) // 8 + 4)
    logs = np.zeros((S, periods))
    stored = np.zeros(S, dtype=np.int64)
    running = np.ones(S, dtype=np.bool_)
    aux_tau = np.zeros(S)
    step = advance or lanes.advance_parallel
    for k in range(discard + periods):
        if not running.any():
            break
        step(pair, P2, run, out)
        _pairs_interval(pair, S, aux_tau, k, discard, running, logs, stored, d0)
    return logs, stored


@dataclass(frozen=True)
class LyapunovEstimate:
    """Largest exponent with a batch-means standard error, in the estimator's time unit."""

    exponent: float             # per unit time of the system (tau for the gear)
    stderr: float               # standard error of the mean over blocks
    intervals: int              # renormalisation intervals used
    interval_time: float        # length of one interval in the same time unit
    blocks: int

    def to_dict(self) -> dict:
        return asdict(self)


def estimate_from_logs(logs: np.ndarray, interval_time: float,
                       blocks: int = 16) -> LyapunovEstimate:
    """Mean log stretch per unit time; error from the spread of block means (correlated data)."""
    logs = np.asarray(logs, dtype=float)
    n = logs.size
    if n == 0:
        return LyapunovEstimate(math.nan, math.nan, 0, interval_time, 0)
    lam = float(np.mean(logs) / interval_time)
    b = max(2, min(blocks, n // 4)) if n >= 8 else 1
    if b < 2:
        return LyapunovEstimate(lam, math.nan, n, interval_time, 1)
    per = n // b
    means = logs[:per * b].reshape(b, per).mean(axis=1) / interval_time
    err = float(np.std(means, ddof=1) / math.sqrt(b))
    return LyapunovEstimate(lam, err, n, interval_time, b)


def largest_exponent(advance, y0: np.ndarray, aux0: np.ndarray, p: np.ndarray,
                     interval_time: float, n_intervals: int, n_discard: int = 20,
                     mask: Optional[np.ndarray] = None, d0: float = DEFAULT_D0,
                     blocks: int = 16) -> LyapunovEstimate:
    """Generic estimator: any numba ``advance(y, aux, p) -> status`` over one interval."""
    y = np.array(y0, dtype=np.float64)
    aux = np.array(aux0, dtype=np.float64)
    m = np.ones(y.size) if mask is None else np.asarray(mask, dtype=np.float64)
    logs = np.empty(n_intervals)
    stored = benettin(advance, y, aux, np.asarray(p, dtype=np.float64), m, float(d0),
                      int(n_discard), int(n_intervals), logs)
    return estimate_from_logs(logs[:stored], interval_time, blocks)


def gear_aux(params: GearParams, state: np.ndarray, tau: float = 0.0,
             limit: float = 1.0e3) -> np.ndarray:
    """aux vector of :func:`gear_advance` (the phase is state[14])."""
    return np.array([tau, derive(params).step, float(params.steps_per_period), limit])


def gear_exponent(params: GearParams, state: np.ndarray, periods: int = 1000,
                  discard: int = 50, d0: float = DEFAULT_D0, blocks: int = 16) -> dict:
    """Largest exponent of the gear model from ``state``, renormalised every mesh period.

    Returned per tau (the paper's dimensionless time), per mesh period and per second.
    """
    interval = 2.0 * math.pi / params.omega_h
    est = largest_exponent(gear_advance, state, gear_aux(params, state), pack(params),
                           interval, periods, discard, GEAR_MASK, d0, blocks)
    omega_n = derive(params).omega_n
    return {
        'per_tau': est.exponent, 'per_tau_stderr': est.stderr,
        'per_mesh_period': est.exponent * interval,
        'per_mesh_period_stderr': est.stderr * interval,
        'per_second': est.exponent * omega_n, 'per_second_stderr': est.stderr * omega_n,
        'intervals': est.intervals, 'discarded_intervals': int(discard),
        'blocks': est.blocks, 'd0_state_units': d0,
        'method': 'two-trajectory (Benettin) renormalisation every mesh period, '
                  'kernel.integrate; error = batch-means standard error',
    }
