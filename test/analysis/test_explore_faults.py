"""Sweeps and atlases over a seeded fault run on the lanes and equal the scalar kernel's runs."""

import numpy as np
import pytest

from gear_dyn_ros.analysis.explore.atlas import AtlasSpec, Axis, run_tile
from gear_dyn_ros.analysis.explore.sweep import point_params, sweep
from gear_dyn_ros.cli import bifurcation as bifurcation_cli
from gear_dyn_ros.model import GearParams, kernel
from gear_dyn_ros.model.derived import derive, pack, static_equilibrium
from gear_dyn_ros.model.layout import (C_POINCARE, D, N_COUNTS, N_STATE, R_STATE, ROW,
                                       T_VALID, VEL)

BASE = GearParams(omega_h=1.0, pinion_fault_tooth=2)
SEVERITY = np.array([0.0, 0.1, 0.35, 0.7])
TRANSIENT, RECORD = 24, 12


def _scalar_sweep(base, name, values, continuation):
    """The sweep's points by kernel.integrate: from rest at the static equilibrium of the first
    point (continuation: the state carried, F(y) recomputed for each new point) or of each."""
    d_out, v_out = [], []
    carry = None
    for value in values:
        p = point_params(base, name, float(value))
        if carry is None or not continuation:
            carry = kernel.Carry(static_equilibrium(p), np.zeros(N_STATE),
                                 np.array([1.0, 0.0, 0.0]), np.zeros(1))
        carry.trig[T_VALID] = 0.0
        spp = p.steps_per_period
        for steps, keep in ((TRANSIENT * spp, False), (RECORD * spp, True)):
            out = kernel.Outputs(np.empty((1, ROW)), np.empty((steps // spp + 4, ROW)),
                                 np.empty((1, 8)), np.zeros(N_COUNTS, dtype=np.int64))
            kernel.integrate(carry, pack(p),
                             kernel.Run(derive(p).step, steps, 0.0, 0.0, False, 1.0e3), out)
        rows = out.poincare[:out.counts[C_POINCARE]]
        d_out.append(rows[:, R_STATE + D])
        v_out.append(rows[:, R_STATE + VEL + D])
    return d_out, v_out


@pytest.mark.parametrize('mode', ['fresh', 'continuation'])
def test_a_sweep_over_crack_severity_equals_the_scalar_kernel(mode):
    res = sweep(BASE, 'pinion_fault_severity', SEVERITY, TRANSIENT, RECORD, mode=mode,
                segments=1, progress=False)
    d_ref, v_ref = _scalar_sweep(BASE, 'pinion_fault_severity', SEVERITY,
                                 mode == 'continuation')
    for i in range(SEVERITY.size):
        n = res.count[i]
        assert n == len(d_ref[i]) and n >= RECORD - 1
        assert np.array_equal(res.d[i, :n], d_ref[i]), i
        assert np.array_equal(res.v[i, :n], v_ref[i]), i
    # the crack really changes the section points
    assert not np.array_equal(res.d[0, :res.count[0]], res.d[-1, :res.count[-1]])


def test_an_atlas_over_crack_severity_is_its_sweeps():
    """Each atlas row (fixed omega_h) equals the lane sweep along the severity, which equals
    the scalar kernel (above)."""
    spec = AtlasSpec(BASE, Axis('pinion_fault_severity', 0.0, 0.6, 4),
                     Axis('omega_h', 0.9, 1.1, 2), False, transient_periods=TRANSIENT,
                     record_periods=RECORD,
                     tile_rows=2, tile_cols=3)
    spec.check()
    got = {}
    for t in spec.tiles():
        arrays = run_tile(t)
        for r, row in enumerate(t.rows):
            for k, c in enumerate(t.cols):
                got[row, c] = (arrays['d'][r, k], arrays['count'][r, k])
    for row in range(spec.y.count):
        base_y = point_params(BASE, 'omega_h', float(spec.y.values[row]))
        d_ref, _ = _scalar_sweep(base_y, 'pinion_fault_severity', spec.x.values, False)
        for c in range(spec.x.count):
            d, count = got[row, c]
            assert count == len(d_ref[c])
            assert np.array_equal(d[:count], d_ref[c]), (row, c)


def test_bifurcation_over_a_fault_runs(tmp_path):
    """Formerly refused: the executable's sweep over a crack severity writes its points."""
    out = tmp_path / 'out'
    code = bifurcation_cli.main(['--param', 'pinion_fault_severity', '--start', '0', '--stop',
                                 '0.5', '--step', '0.25', '--transient', '10', '--record', '10',
                                 '--no-progress', '--serial', '--out', str(out)])
    assert code == 0
    assert any(out.iterdir())
