"""The clearance-crossing root finder (kernel._root) against independent roots of the cubic.

The kernel locates a crossing of D = +-b or of a bearing clearance on the step's Hermite cubic
by safeguarded Newton.  Here the same cubic is written in the power basis and solved by numpy
(eigenvalues of the companion matrix) and by scipy's brentq at xtol 1e-15, for random steps
with one or three roots in the step, nearly tangent crossings and roots at the ends.
"""

import numpy as np
from numpy.polynomial import polynomial as npoly
import pytest
from scipy.optimize import brentq

from gear_dyn_ros.model import kernel
from gear_dyn_ros.model.layout import N_STATE

C = 3       # any coordinate index: the finder reads entry c of the four state vectors


def _vectors(a, da, b, db):
    ys = [np.zeros(N_STATE) for _ in range(4)]
    for v, x in zip(ys, (a, da, b, db)):
        v[C] = x
    return ys


def _power_basis(a, da, b, db, h, level):
    """Coefficients (constant first) of H(th) - level, H the cubic Hermite of kernel._hermite."""
    return np.array([a - level, h * da, -3 * a - 2 * h * da + 3 * b - h * db,
                     2 * a + h * da - 2 * b + h * db])


def _real_roots(coef):
    r = npoly.polyroots(coef)
    return np.sort(r[np.abs(r.imag) < 1e-9].real)


def _cases(n, seed):
    """Random steps whose ends lie on either side of the level (the kernel's precondition)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        level = rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 2.0)
        h = rng.uniform(1e-3, 0.05)
        a = level + rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-9, -1)
        b = level - np.sign(a - level) * 10.0 ** rng.uniform(-9, -1)
        da, db = rng.normal(0.0, 10.0 ** rng.uniform(-2, 2), 2)
        out.append((a, da, b, db, h, level))
    return out


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_root_is_a_root_of_the_cubic_inside_the_step(seed):
    three = 0
    for a, da, b, db, h, level in _cases(400, seed):
        th = kernel._root(C, level, *_vectors(a, da, b, db), h)
        assert 0.0 <= th <= 1.0
        coef = _power_basis(a, da, b, db, h, level)
        roots = _real_roots(coef)
        inside = roots[(roots > -1e-9) & (roots < 1 + 1e-9)]
        assert len(inside) >= 1, (a, da, b, db, h, level, roots)
        three += len(inside) == 3
        # Near one of the cubic's roots in the step, to the conditioning of that root.
        k = np.argmin(np.abs(inside - th))
        slope = abs(npoly.polyval(inside[k], npoly.polyder(coef)))
        scale = abs(a) + abs(b) + h * (abs(da) + abs(db))
        assert abs(th - inside[k]) <= 1e-14 + 1e-14 * scale / max(slope, 1e-300), \
            (th, inside, slope)
        if len(inside) == 1:
            ref = brentq(lambda x: npoly.polyval(x, coef), 0.0, 1.0, xtol=1e-15, rtol=1e-15)
            assert abs(th - ref) <= 1e-14 + 1e-14 * scale / max(slope, 1e-300)
    assert three > 0, 'no case with three roots in the step: the draw tests too little'


def test_nearly_tangent_and_end_point_roots():
    # A cubic that touches the level just after its start and crosses it at the end side.
    level = 1.0
    th = kernel._root(C, level, *_vectors(level + 1e-12, -1e-3, level - 0.2, -5.0), 0.02)
    assert 0.0 <= th <= 1.0
    coef = _power_basis(level + 1e-12, -1e-3, level - 0.2, -5.0, 0.02, level)
    assert abs(npoly.polyval(th, coef)) < 1e-13
    # Ends exactly on the level: the fraction is that end.
    assert kernel._root(C, level, *_vectors(level, 1.0, level + 0.1, 1.0), 0.02) == 0.0
    assert kernel._root(C, level, *_vectors(level - 0.1, 1.0, level, 1.0), 0.02) == 1.0
