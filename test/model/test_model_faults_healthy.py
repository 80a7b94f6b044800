"""Healthy is healthy: with every fault off the model gives today's numbers bit for bit.

``test/fixtures/healthy_reference.npz`` was written by the kernel *before* the fault model
(main at 47cb925; re-based once for the Newton crossing root finder, see
``test/fixtures/make_healthy_reference.py``): section points in full,
digests of every sample row, of the housing-acceleration spectrum and of the events, for a
periodic, a chaotic and a plain-RK4 operating point.  The chaotic case amplifies a difference
in the last bit of any operation to O(1) within a few hundred periods, so exact equality here
means the healthy path runs the same floating-point operations as before.
"""

import os
import sys

import numpy as np
import pytest

from gear_dyn_ros.model import GearParams, Simulator

FIXTURES = os.path.join(os.path.dirname(__file__), '..', 'fixtures')
sys.path.insert(0, FIXTURES)
import make_healthy_reference as ref  # noqa: E402


@pytest.fixture(scope='module')
def stored():
    return np.load(os.path.join(FIXTURES, 'healthy_reference.npz'))


@pytest.mark.parametrize('case', ref.CASES, ids=[c[0] for c in ref.CASES])
def test_section_points_samples_and_spectra_equal_the_pre_fault_kernel(case, stored):
    name, changes, periods, rate = case
    got = ref.run(changes, periods, rate)
    assert stored[f'{name}.n_samples'] == got['n_samples']
    np.testing.assert_array_equal(got['sections'], stored[f'{name}.sections'])
    np.testing.assert_array_equal(got['samples_head'], stored[f'{name}.samples_head'])
    for key in ('samples_digest', 'spectrum_digest', 'events_digest'):
        assert got[key] == str(stored[f'{name}.{key}']), key


ZERO_FAULTS = dict(pinion_fault_tooth=5, gear_fault_tooth=17, pinion_pitting_tooth=2,
                   gear_pitting_tooth=40, pinion_pitting_width=0.7, gear_pitting_width=1.0,
                   pinion_runout_phase=1.0, gear_runout_phase=-2.0)


def test_faults_at_exact_zero_are_the_healthy_model_and_a_tiny_one_is_not():
    """Teeth, widths and phases set but every severity/amplitude 0: identical rows.  A
    severity of 1e-9 on one tooth already moves the chaotic section points (so the exact
    comparisons above and here can fail)."""
    base = Simulator(GearParams(omega_h=1.6)).advance_periods(300)
    zero = Simulator(GearParams(omega_h=1.6, **ZERO_FAULTS)).advance_periods(300)
    assert np.array_equal(zero.poincare.raw, base.poincare.raw)
    assert np.array_equal(zero.samples.raw, base.samples.raw)
    assert np.array_equal(zero.samples.mesh_force, base.samples.mesh_force)
    tiny = Simulator(GearParams(omega_h=1.6, pinion_fault_tooth=3, pinion_fault_severity=1e-9)
                     ).advance_periods(300)
    # Section k ends mesh cycle k; tooth 3 meshes in cycles 3, 11, ...  (At omega_h = 1.6 the
    # teeth happen to be apart during cycle 3's window, so cycle 11 is the first to differ.)
    assert np.array_equal(tiny.poincare.raw[:3], base.poincare.raw[:3])
    first = int(np.argmax(np.any(tiny.poincare.raw != base.poincare.raw, axis=1)))
    assert first in (3, 11), first
    assert np.max(np.abs(tiny.poincare.coords - base.poincare.coords)) > 1e-3
