"""The analysis' only door to ``kernel.integrate`` (Poincare points only, no samples/events).

Sweeps and the Lyapunov estimator integrate the model through these two numba functions, so
they run the very integrator the Simulator runs, and a change of the kernel's calling
convention touches one file here.  The carried integrator state is ``y`` (15), ``dy`` (15,
F(y) reused between calls), ``trig`` = [cos phi, sin phi, dy_valid] and ``tau`` (1); whoever
changes ``y`` or ``p`` between calls clears ``trig[2]`` (see :func:`invalidate`).
"""

import math

import numba as nb
import numpy as np

from ..model import kernel

ROW = kernel.ROW
EVENT_ROW = kernel.EVENT_ROW
OK = kernel.OK
DIVERGED = kernel.DIVERGED


@nb.njit(cache=True)
def invalidate(y, trig):
    """After y or p changed: cos/sin from phi, and F(y) to be recomputed."""
    trig[0] = math.cos(y[14])
    trig[1] = math.sin(y[14])
    trig[2] = 0.0


@nb.njit(cache=True)
def integrate_section(y, dy, trig, tau, p, h, n_steps, pbuf, sbuf, ebuf, counts, limit):
    """kernel.integrate with section points into pbuf only; returns (status, points, steps)."""
    kernel.integrate(y, dy, trig, tau, p, h, n_steps, 0.0, 0.0, sbuf, pbuf, ebuf, False, limit,
                     counts)
    return counts[kernel.C_STATUS], counts[kernel.C_POINCARE], counts[kernel.C_STEPS]


@nb.njit(cache=True)
def advance_steps(y, dy, trig, tau, p, h, n_steps, pbuf, sbuf, ebuf, counts, limit):
    """n_steps whole steps, absorbing BUFFER_FULL (section points dropped); kernel status."""
    left = n_steps
    while left > 0:
        status, _, done = integrate_section(y, dy, trig, tau, p, h, left, pbuf, sbuf, ebuf,
                                            counts, limit)
        left -= done
        if status == kernel.DIVERGED:
            return kernel.DIVERGED
    return kernel.OK


def new_buffers(section_capacity: int):
    """(pbuf, sbuf, ebuf, counts) for the functions above."""
    return (np.empty((section_capacity, ROW)), np.empty((1, ROW)), np.empty((1, EVENT_ROW)),
            np.zeros(6, dtype=np.int64))
