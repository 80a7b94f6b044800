"""The mesh regions of the contact-gated damping (``mesh_damping: in_contact``).

With the damping gated, the mesh force ``k(t) f(delta) + c_m delta'`` acts only while the teeth
touch (``|delta| > b``) and is zero inside the backlash.  It then *jumps* where delta crosses a
backlash level (by ``c_m delta'``), whereas the ungated force only kinks there.  A fixed RK4
step whose stages straddle a jump loses its order altogether (a first-order error per
crossing), so the kernel's split sub-steps (kernel.split_step) each integrate one region's
force law, extended smoothly beyond it:

* ``DRIVE`` (delta > b): ``f = delta - b``, damping on;
* ``APART`` (|delta| <= b): no mesh force;
* ``BACK`` (delta < -b): ``f = delta + b``, damping on.

Every other evaluation of a gated reading (``STATE``) decides from the state, which is the
same law wherever the state lies inside its region (the same operations, so the same bits).
``NONE`` is the ungated model with no gate code at all: the kernel's and the lanes' hot loops
take it, as a compile-time constant, unless the reading is gated, so the default reading runs
exactly the operations it ran before the gate existed.  Numba code inlined by kernel.py.
"""

import numba as nb

from .layout import D, P_BACKLASH, VEL

NONE = 0.0          # no gate code (the ungated readings' hot loops)
STATE = 1.0         # gated where the reading says so (q[P_DAMP_GATE]), by the state
DRIVE = 2.0         # a region's law, fixed (split sub-steps of a gated reading)
APART = 3.0
BACK = 4.0


@nb.njit(cache=True, inline='always')
def region_dead_zone(x, b, side):
    """f(x) of the region's law: x - b, 0 or x + b (written as the dead zone writes them)."""
    if side == DRIVE:
        return x - b
    if side == BACK:
        return x - (-b)
    return 0.0


@nb.njit(cache=True, inline='always')
def side_of(y, q):
    """The region y lies in (q = kernel.frozen)."""
    b = q[P_BACKLASH]
    if y[D] > b:
        return DRIVE
    if y[D] < -b:
        return BACK
    return APART


@nb.njit(cache=True, inline='always')
def entered(y, q):
    """The region y enters from the backlash level it sits on (a split sub-step ended there):
    by the sign of delta'.  At +b the teeth meet when delta' > 0 and part when it is < 0, at
    -b the other way round; with no backlash (b = 0) the motion goes from flank to flank."""
    v = y[VEL + D]
    if v == 0.0:
        return side_of(y, q)
    if q[P_BACKLASH] == 0.0:
        return DRIVE if v > 0.0 else BACK
    if y[D] >= 0.0:
        return DRIVE if v > 0.0 else APART
    return BACK if v < 0.0 else APART
