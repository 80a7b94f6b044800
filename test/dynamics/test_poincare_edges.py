"""Period detection at its edges (a surviving mutant of tools/mutate.py,
docs/explanation/mutation.md)."""

import numpy as np
import pytest

from gear_dyn_ros.dynamics.poincare import detect_periods, N_MAX


@pytest.mark.parametrize('period', [1, 2, 5, N_MAX])
def test_every_period_up_to_n_max_is_found(period):
    """The largest period searched, N_MAX, must be found too (not only 1..N_MAX-1)."""
    k = np.arange(8 * N_MAX)
    phase = 2 * np.pi * (k % period) / period + 0.3
    d, v = np.cos(phase), np.sin(phase) * 0.5
    assert detect_periods(d, v)[0] == period


def test_a_period_beyond_n_max_is_none():
    k = np.arange(8 * N_MAX)
    phase = 2 * np.pi * (k % (N_MAX + 1)) / (N_MAX + 1)
    assert detect_periods(np.cos(phase), np.sin(phase))[0] == 0
