"""``describe`` prints the shafts' rates and the bearings' kinematic frequencies at omega_h."""

import math
import re

import pytest

from gear_dyn_ros.cli.describe import main
from gear_dyn_ros.model import derive, GearParams


@pytest.mark.parametrize('omega_h', [1.0, 0.6])
def test_describe_prints_the_kinematic_frequencies(capsys, omega_h):
    assert main(['-p', f'omega_h:={omega_h}']) == 0
    out = capsys.readouterr().out
    f_mesh = omega_h * derive(GearParams()).omega_n / (2.0 * math.pi)
    n, d, pitch = 9, 0.3126 * 0.0254, 1.537 * 0.0254          # SKF 6205-2RS JEM
    r = d / pitch
    for shaft, z in (('pinion', 8), ('gear', 41)):
        f_r = f_mesh / z
        want = {'shaft rate': f_r, 'FTF': 0.5 * f_r * (1 - r), 'BPFO': 4.5 * f_r * (1 - r),
                'BPFI': 0.5 * n * f_r * (1 + r), 'BSF': pitch / (2 * d) * f_r * (1 - r * r)}
        for label, f in want.items():
            m = re.search(rf'^{shaft} {label} at omega_h \[Hz\]\s+(\S+)$', out, re.M)
            assert m, (shaft, label)
            assert float(m.group(1)) == pytest.approx(f, rel=1e-5), (shaft, label)
