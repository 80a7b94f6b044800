"""The analysis' door to ``kernel.integrate`` for one trajectory (section points only).

The Lyapunov estimator and the reference paths of the sweeps integrate the model through
these numba functions, so they run the very integrator the Simulator runs.  The carried
integrator state is a :class:`kernel.Carry` (``y`` 15, ``dy`` 15 = F(y) reused between calls,
``trig`` = [cos phi, sin phi, dy_valid], ``tau`` 1); whoever changes ``y`` or ``p`` between
calls clears ``trig[T_VALID]`` (see :func:`invalidate`).  Many trajectories at once run on the
lane-batched kernel (model/lanes.py) instead.
"""

import math

import numba as nb
import numpy as np

from ..model import kernel
from ..model.layout import (C_POINCARE, C_STATUS, C_STEPS, EVENT_ROW, N_COUNTS, N_STATE,
                            N_TRIG, PHI, ROW, T_COS, T_SIN, T_VALID)

OK = kernel.OK
DIVERGED = kernel.DIVERGED


@nb.njit(cache=True)
def invalidate(y, trig):
    """After y or p changed: cos/sin from phi, and F(y) to be recomputed."""
    trig[T_COS] = math.cos(y[PHI])
    trig[T_SIN] = math.sin(y[PHI])
    trig[T_VALID] = 0.0


@nb.njit(cache=True)
def new_carry(y):
    """A Carry holding a copy of y, with cos/sin from its phase and F(y) still to compute."""
    c = kernel.Carry(y.copy(), np.zeros(N_STATE), np.zeros(N_TRIG), np.zeros(1))
    invalidate(c.y, c.trig)
    return c


@nb.njit(cache=True)
def copy_carry(src, dst):
    """dst = src, entry by entry (the arrays of dst are kept)."""
    dst.y[:] = src.y
    dst.dy[:] = src.dy
    dst.trig[:] = src.trig
    dst.tau[:] = src.tau


@nb.njit(cache=True)
def new_outputs(section_capacity):
    """Outputs of :func:`integrate_section`: room for section points, no samples or events."""
    return kernel.Outputs(np.empty((1, ROW)), np.empty((section_capacity, ROW)),
                          np.empty((1, EVENT_ROW)), np.zeros(N_COUNTS, dtype=np.int64))


@nb.njit(cache=True)
def integrate_section(carry, p, h, n_steps, out, limit):
    """kernel.integrate with section points into out.poincare only; (status, points, steps)."""
    kernel.integrate(carry, p, kernel.Run(h, n_steps, 0.0, 0.0, False, limit), out)
    return out.counts[C_STATUS], out.counts[C_POINCARE], out.counts[C_STEPS]


@nb.njit(cache=True)
def advance_steps(carry, p, h, n_steps, out, limit):
    """n_steps whole steps, absorbing BUFFER_FULL (section points dropped); kernel status."""
    left = n_steps
    while left > 0:
        status, _, done = integrate_section(carry, p, h, left, out, limit)
        left -= done
        if status == kernel.DIVERGED:
            return kernel.DIVERGED
    return kernel.OK
