"""/diagnostics words the impact regime exactly as the analysis does (analysis/classify.py)."""

import pytest

from gear_dyn_ros.dynamics import classify as cl
from gear_dyn_ros.model.kernel import (BACK_IMPACT, BACK_RELEASE, BEARING_CONTACT,
                                       DRIVE_CONTACT_LOSS, DRIVE_IMPACT)
from gear_dyn_ros.ros.node import diagnostics


@pytest.mark.parametrize('codes,want', [
    ({}, 'no impact'),
    ({BACK_RELEASE: 2, BEARING_CONTACT: 4}, 'no impact'),
    ({DRIVE_CONTACT_LOSS: 1}, 'single-sided impact'),
    ({DRIVE_IMPACT: 1}, 'single-sided impact'),
    ({BACK_IMPACT: 1, DRIVE_IMPACT: 3}, 'double-sided impact'),
])
def test_node_regime_is_the_classifier_regime(codes, want):
    assert diagnostics.regime(codes) == want
    assert diagnostics.REGIMES is cl.REGIMES
