"""``analyze`` on recordings that start late in simulation time takes the fast transform.

A recording started at sim t = 100 s once sent the spectrum to its O(N K) fallback (the
spacing estimate, off by 4e-15 s, drifted past the 1e-9 s "uniform" tolerance over 325 k
samples) and ``analyze`` ran for minutes.  Here the node's recorded fixtures are copied with
their whole time base shifted (every header stamp, log time, the PointCloud2 ``t`` columns,
/clock, /parameter_events, the diagnostics' sim time), as a node started earlier would have
written them, and analysed like the original: same classification, and no direct transform.
The copy (shift_time.py) is written with the ``mcap`` library and the messages re-encoded by
rclpy, both independent of the package's own recorder.
"""

import json
import os
from pathlib import Path
import time

import numpy as np
import pytest

from gear_dyn_ros.cli.analyze import main as analyze_main
from gear_dyn_ros.dynamics import spectrum
from shift_time import shifted_copy

FIXTURES = Path(__file__).resolve().parents[1] / 'fixtures'
OFFSETS = (0.0, 100.0, 1000.0, 10000.0)
CASES = {'periodic_omega1.mcap': '1T-periodic', 'chaotic_omega1p6.mcap': 'chaotic'}


@pytest.fixture(scope='module', params=sorted(CASES))
def analysed(request, tmp_path_factory):
    """{offset: (analysis JSON, transforms used, wall seconds)} of one fixture."""
    src = FIXTURES / request.param
    out = {}
    for offset in OFFSETS:
        folder = tmp_path_factory.mktemp(f'late{int(offset)}')
        path = folder / request.param
        shifted_copy(str(src), str(path), offset)
        before = dict(spectrum.TRANSFORMS)
        t0 = time.monotonic()
        code = analyze_main([str(path), '--lyapunov-periods', '100', '--no-nvh',
                             '--out', str(folder / 'a')])
        wall = time.monotonic() - t0
        assert code == 0
        used = {k: spectrum.TRANSFORMS[k] - before.get(k, 0) for k in spectrum.TRANSFORMS}
        doc = json.loads((folder / 'a' / f'{path.stem}_analysis.json').read_text())
        out[offset] = (doc, used, wall)
    print(f'{request.param}: analyze wall s by start time: '
          + ', '.join(f'{o:g} s: {w:.1f}' for o, (_, _, w) in out.items()))
    return CASES[request.param], out


def test_the_copies_start_where_asked(analysed):
    _, out = analysed
    for offset, (doc, _, _) in out.items():
        seg = doc['segments'][0]['segment']
        assert seg['t_start_s'] == pytest.approx(offset, abs=1e-6)
        assert seg['t_end_s'] == pytest.approx(offset + 0.15, abs=1e-3)


def test_late_recordings_classify_as_the_one_from_zero(analysed):
    want, out = analysed
    ref = out[0.0][0]['segments'][0]
    for offset, (doc, _, _) in out.items():
        seg = doc['segments'][0]
        assert seg['classification']['motion'] == want, offset
        for key in ('period_n', 'impact_regime'):
            assert seg['classification'][key] == ref['classification'][key], (offset, key)
        assert seg['impacts']['counts'] == ref['impacts']['counts'], offset
        if want != 'chaotic':       # the same lines, to the phase error of a shifted clock
            la = {round(x['ratio'], 6): x['amplitude'] for x in seg['spectrum']['lines'][:5]}
            lb = {round(x['ratio'], 6): x['amplitude'] for x in ref['spectrum']['lines'][:5]}
            assert la.keys() == lb.keys(), offset
            for k in la:
                assert la[k] == pytest.approx(lb[k], rel=1e-6), (offset, k)


def test_late_recordings_take_the_fast_transform(analysed):
    _, out = analysed
    for offset, (_, used, _) in out.items():
        assert used.get('direct', 0) == 0, (offset, used)
        assert used.get('chirp-z', 0) + used.get('rfft', 0) >= 1, (offset, used)


def test_the_copy_of_time_zero_is_the_fixture(tmp_path):
    """The copying itself changes nothing but the times (the shift is the only difference)."""
    from gear_dyn_ros.recording.reader import RunReader
    src = FIXTURES / 'periodic_omega1.mcap'
    dst = tmp_path / 'copy.mcap'
    shifted_copy(str(src), str(dst), 0.0)
    with RunReader(str(src)) as a, RunReader(str(dst)) as b:
        np.testing.assert_array_equal(a.samples().t, b.samples().t)
        np.testing.assert_array_equal(a.samples().delta, b.samples().delta)
        np.testing.assert_array_equal(a.poincare().t, b.poincare().t)
    later = tmp_path / 'later.mcap'
    shifted_copy(str(src), str(later), 1000.0)
    with RunReader(str(src)) as a, RunReader(str(later)) as b:
        np.testing.assert_allclose(b.samples().t - 1000.0, a.samples().t, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a.samples().delta, b.samples().delta)
        assert os.path.getsize(later) > 0
