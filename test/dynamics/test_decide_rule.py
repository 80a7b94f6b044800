"""The rule that decides near zero: an exponent's SIGMA-interval against the zero band's
edges, near-miss returns, contracting sections, a period against a chaotic exponent."""

import math

import numpy as np
import pytest

from gear_dyn_ros.dynamics import classify as cl
from gear_dyn_ros.dynamics import poincare as pc

C = cl.LYAP_CHAOS


@pytest.mark.parametrize('lam,err,want', [
    (0.1, 0.001, 1),                        # clear chaos
    (C + 3.1 * 0.002, 0.002, 1),            # interval just above the edge
    (C + 2.9 * 0.002, 0.002, None),         # straddles +C
    (0.0, 0.003, 0),                        # a torus, well resolved: |lam| + 3 se < C
    (0.0, 0.004, None),                     # the same torus, too short a record
    (-0.1, 0.001, -1),
    (-C - 2.9 * 0.002, 0.002, None),        # straddles -C
    (0.05, math.nan, None),                 # no error: no decision
    (math.nan, 0.001, None),
])
def test_exponent_side(lam, err, want):
    assert cl.exponent_side(lam, err) == want


def test_a_torus_exponent_near_zero_decides_once_its_error_is_small():
    """The literal 'within 3 se of zero' never lets a torus decide; the band edges do."""
    assert abs(0.0) <= cl.SIGMA * 1e-4                  # within 3 se of zero ...
    assert cl.ambiguity(0, 0.0, 1e-4, 1.0) == cl.DECIDED   # ... and still decided
    assert cl.decided_motion(0, 0.0, 1e-4, 1.0) == cl.QUASI_PERIODIC


@pytest.mark.parametrize('args,reason', [
    ((3, -0.2, 0.01), cl.DECIDED),
    ((3, 0.2, 0.01), cl.AMBIG_CONTRADICTION),
    ((0, 0.2, 0.01), cl.DECIDED),
    ((0, 0.012, 0.004), cl.AMBIG_EXPONENT),
    ((0, 0.0, 0.001, 1.0, 5.0), cl.AMBIG_NEAR_PERIOD),
    ((0, -0.3, 0.001, 1.0, 5.0), cl.AMBIG_NEAR_PERIOD),
    ((0, 0.0, 0.001, 0.5, 100.0), cl.AMBIG_SETTLING),
    ((0, 0.2, 0.001, 0.5, 5.0), cl.DECIDED),           # chaos does not wait for the section
    ((0, 0.0, 0.001, 1.0, 100.0), cl.DECIDED),
    ((0, math.nan, math.nan, 1.0, 100.0, cl.STATUS_DIVERGED), cl.DECIDED),
])
def test_ambiguity(args, reason):
    assert cl.ambiguity(*args) == reason
    label = cl.decided_motion(*args)
    assert (label == cl.UNDECIDED) == (reason != cl.DECIDED)
    if reason == cl.DECIDED:
        assert label == cl.motion(*(args[:3] + (args[3] if len(args) > 3 else math.nan,)
                                    + args[5:]))


def test_every_ambiguity_has_words_and_undecided_is_no_period():
    assert set(cl.AMBIGUITY) == {cl.DECIDED, cl.AMBIG_EXPONENT, cl.AMBIG_NEAR_PERIOD,
                                 cl.AMBIG_SETTLING, cl.AMBIG_CONTRADICTION}
    assert not cl.is_periodic(cl.UNDECIDED) and cl.period_of(cl.UNDECIDED) == 0
    assert cl.long_label(cl.UNDECIDED) == cl.UNDECIDED
    assert cl.UNDECIDED in cl.NONPERIODIC_CLASSES


def test_near_return_measures_a_near_miss_in_tolerances():
    k = np.arange(64)
    ang = 2 * np.pi * k / 3
    d, v = np.cos(ang), np.sin(ang)                         # an exact 3T orbit
    assert pc.detect_periods(d, v)[0] == 3
    assert pc.near_return(d, v)[0] <= 1.0
    tol = pc.RTOL * 2.0 + pc.ATOL                            # spread 2 (about)
    drift = tol * k                                          # each 3T return misses by 3 tol
    d2, v2 = d + drift, v
    assert pc.detect_periods(d2, v2)[0] == 0
    assert 1.0 < pc.near_return(d2, v2)[0] <= cl.NEAR_RETURN
    rng = np.random.default_rng(1)
    assert pc.near_return(rng.uniform(-1, 1, 64), rng.uniform(-1, 1, 64))[0] > cl.NEAR_RETURN
    assert math.isinf(pc.near_return(np.full(8, np.nan), np.full(8, np.nan))[0])
