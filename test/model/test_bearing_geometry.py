"""Bearing kinematic frequencies against the textbook formulas and the CWRU catalogue table."""

import math

import pytest

from gear_dyn_ros.model.bearing_geometry import DEFAULT_BEARING, BearingGeometry
from gear_dyn_ros.model.errors import ParameterError


def test_the_default_bearing_matches_the_catalogue_factors():
    # CWRU Bearing Data Center, SKF 6205-2RS JEM (drive end); "rolling element" = 2 BSF.
    # The table is rounded from slightly different dimensions: agreement to 1e-4.
    f = DEFAULT_BEARING.factors()
    table = {'bpfi': 5.4152, 'bpfo': 3.5848, 'ftf': 0.39828}
    for key, value in table.items():
        assert f[key] == pytest.approx(value, rel=1e-4), key
    assert 2.0 * f['bsf'] == pytest.approx(4.7135, rel=1e-4)


@pytest.mark.parametrize('n,d,D,alpha', [(9, 0.00794, 0.03904, 0.0), (16, 0.01, 0.08, 0.26),
                                         (7, 0.003, 0.02, 0.7)])
def test_the_frequencies_are_the_textbook_formulas(n, d, D, alpha):
    g = BearingGeometry(n, d, D, alpha, name='test')
    fr = 23.7
    c = d / D * math.cos(alpha)
    want = {'ftf': fr / 2 * (1 - c), 'bpfo': n * fr / 2 * (1 - c),
            'bpfi': n * fr / 2 * (1 + c), 'bsf': D * fr / (2 * d) * (1 - c * c)}
    got = g.frequencies(fr)
    for key in want:
        assert got[key] == pytest.approx(want[key], rel=1e-12), key
    assert got['bpfo'] + got['bpfi'] == pytest.approx(n * fr, rel=1e-12)


@pytest.mark.parametrize('kw', [dict(n_elements=2), dict(n_elements=8.5),
                                dict(element_diameter=0.05), dict(contact_angle=2.0)])
def test_an_impossible_geometry_is_refused(kw):
    with pytest.raises(ParameterError, match='bearing'):
        BearingGeometry(**kw)
