"""LaneGroup: each lane's chunks equal a Simulator's for the same calls, bit for bit.

Lanes of different omega_h take different numbers of steps per chunk (each lane pauses when its
own steps are done), sample on their own grid at the DAQ's fine rate, get parameter changes of
their own (a crack set mid-run, a speed step) and may diverge while the others go on.
"""

import numpy as np
import pytest

from gear_dyn_ros.model import GearParams, Simulator
from gear_dyn_ros.model.lane_group import LaneGroup, lane_ready

RUNS = [
    dict(omega_h=0.6),
    dict(omega_h=1.0, pinion_fault_severity=0.3, pinion_fault_tooth=3),
    dict(omega_h=1.4, gear_pitting_amplitude=1e-5, gear_pitting_tooth=7),
    dict(omega_h=0.8, pinion_runout=2e-5, pinion_runout_phase=0.7),
    dict(omega_h=1.2, mesh_damping='in_contact', pinion_fault_severity=0.5),
    dict(omega_h=1.0, f_m=0.5, bearing_half_clearance=[40e-6] * 6),
    dict(omega_h=0.7, split_at_clearances=False),
    dict(omega_h=1.6),
    dict(omega_h=1.3, gear_fault_severity=0.3, gear_fault_tooth=12, lambda_e=40.0),   # diverges
]
LIMIT = 50.0        # |state| bound: the last run passes 170 within 12 ms, the others stay under 6
# Per lane, per chunk: (duration [s], changes applied before it).
CHANGES = {1: {2: dict(pinion_fault_severity=0.6)}, 0: {1: dict(pinion_fault_severity=0.2)},
           3: {2: dict(omega_h=0.9)}, 7: {1: dict(omega_h=1.5, f_m=0.2)},
           # changes on both sides of the chunk of no steps
           2: {3: dict(f_m=0.3), 4: dict(f_m=GearParams().f_m)},
           6: {3: dict(f_m=0.3), 4: dict(f_m=0.2)}}
DURATIONS = [2.1e-3, 1.0e-3, 3.3e-3, 0.0, 1.7e-3]


def _same(a, b, what):
    assert a.shape == b.shape, what
    assert np.array_equal(a, b, equal_nan=True), what


@pytest.mark.parametrize('rate', [204800.0, 51200.0])
def test_each_lane_equals_a_simulator(rate):
    plist = [GearParams(**r) for r in RUNS]
    group = LaneGroup(plist, sample_rate=rate, divergence_limit=LIMIT)
    sims = [Simulator(p, sample_rate=rate, divergence_limit=LIMIT) for p in plist]
    stopped = [False] * len(plist)
    for c, dur in enumerate(DURATIONS):
        durations = []
        for i, sim in enumerate(sims):
            ch = CHANGES.get(i, {}).get(c)
            if ch and not stopped[i]:
                sim.set_params(**ch)
                group.lane(i).set_params(**ch)
            durations.append(None if stopped[i] else dur * (1 + 0.1 * i))
        chunks = group.advance(durations)
        for i, sim in enumerate(sims):
            if stopped[i]:
                assert chunks[i] is None
                continue
            ref = sim.advance(durations[i])
            got = chunks[i]
            what = f'lane {i} chunk {c}'
            _same(got.samples.raw, ref.samples.raw, what + ' samples')
            _same(got.poincare.raw, ref.poincare.raw, what + ' sections')
            for f in ('t', 'kind', 'channel', 'velocity', 'position'):
                _same(getattr(got.events, f), getattr(ref.events, f), what + ' events ' + f)
            assert got.steps == ref.steps and got.diverged == ref.diverged, what
            assert got.t_start == ref.t_start and got.t_end == ref.t_end, what
            view = group.lane(i)
            _same(view.state, sim.state, what + ' state')
            assert view.tau == sim.tau and view.params == sim.params, what
            stopped[i] = ref.diverged
    assert stopped[-1] and not any(stopped[:-1])
    assert all(len(group.advance([None] * len(plist))[i] or ()) == 0 for i in range(len(plist)))


def test_bearing_runs_are_refused():
    """Bearing defects carry impulse rows per chunk: they stay on the Simulator."""
    faulty = GearParams(pinion_bearing_outer_severity=0.5)
    assert lane_ready(GearParams()) and not lane_ready(faulty)
    with pytest.raises(ValueError, match='bearing defects'):
        LaneGroup([GearParams(), faulty])
    group = LaneGroup([GearParams()])
    with pytest.raises(ValueError, match='bearing defects'):
        group.lane(0).set_params(pinion_bearing_outer_severity=0.5)
    with pytest.raises(ValueError, match='structural'):
        group.lane(0).set_params(mesh_stiffness=1e9)
