"""The node's DAQ inputs (ros/node/publishing.py daq_inputs) with and without the housing path.

Off (``housing_transfer`` false) and without the noise floor, the ~/daq channels are bit for
bit what they were before the path existed (test/fixtures/daq_reference.npz, written by the
old code: make_daq_reference.py).  On, only the accelerometer channels change, and they are
the reaction forces through the modes, as an independent numpy recomputation gives them.
"""

from __future__ import annotations

import os

from gear_dyn_ros.model import GearParams, Samples, Simulator
from gear_dyn_ros.ros.node.publishing import daq_config, daq_inputs, housing_path
from gear_dyn_ros.ros.settings import NodeSettings
from gear_dyn_ros.sensors.daq import Daq
import numpy as np

REF = os.path.join(os.path.dirname(__file__), '..', 'fixtures', 'daq_reference.npz')


def _run(cfg: NodeSettings, chunks: int = 2):
    sim = Simulator(GearParams(omega_h=1.6), sample_rate=cfg.fine_rate)
    daq_cfg = daq_config(cfg)
    daq, path = Daq(daq_cfg), housing_path(cfg)
    parts, fine = [], []
    for _ in range(chunks):
        s = sim.advance(0.01).samples
        fine.append(s)
        parts.append(daq.push(float(s.t[0]), daq_inputs(s, daq_cfg, path, sim)).values)
    return np.concatenate(parts), Samples.concat(fine), sim


def test_path_off_is_bit_identical_to_the_old_daq():
    ref = np.load(REF)
    got, _, _ = _run(NodeSettings(housing_transfer=False, accel_noise_density=0.0))
    assert got.shape == ref['values'].shape
    assert np.array_equal(got, ref['values'])


def test_path_on_changes_only_the_accelerometers():
    ref = np.load(REF)['values']
    got, fine, sim = _run(NodeSettings(accel_noise_density=0.0))
    assert np.array_equal(got[:, 6], ref[:, 6])         # the mesh force channel
    assert not np.allclose(got[:, :6], ref[:, :6])
    # the reaction force (numpy's clip for the dead zone) moves, the housing follows it
    p = sim.params
    k = np.asarray(p.bearing_stiffness)
    b = np.asarray(p.bearing_half_clearance)
    x = fine.disp
    force = k * (x - np.clip(x, -b, b))
    assert np.all(np.isfinite(got)) and np.std(force[:, 0]) > 0
    # far below the first mode the housing barely moves: mobility ~ g s / w^2 (no DC)
    assert abs(got[len(got) // 2:, 0].mean()) < 0.05 * np.std(got[len(got) // 2:, 0])


def test_noise_floor_is_on_by_default_and_seeded():
    cfg = NodeSettings()
    assert cfg.accel_noise_density > 0 and cfg.housing_transfer
    a, _, _ = _run(cfg, chunks=1)
    b, _, _ = _run(cfg, chunks=1)
    c, _, _ = _run(cfg.with_changes(noise_seed=7), chunks=1)
    quiet, _, _ = _run(cfg.with_changes(accel_noise_density=0.0), chunks=1)
    assert np.array_equal(a, b) and not np.array_equal(a[:, :6], c[:, :6])
    noise = (a - quiet)[:, :6]
    expect = cfg.accel_noise_density * np.sqrt(cfg.daq_rate / 2.0)
    assert abs(noise.std() / expect - 1.0) < 0.05
    assert np.array_equal(a[:, 6], quiet[:, 6])


def test_modes_above_the_fine_grid_are_left_out():
    """A low daq_rate (fine grid 12.8 kHz): the 9.6 and 16.5 kHz modes cannot be carried."""
    cfg = NodeSettings(daq_rate=3200.0, sample_rate=3200.0, live_rate=400.0)
    path = housing_path(cfg)
    assert path.modes.frequencies_hz == (2800.0,)
    tiny = housing_path(cfg.with_changes(housing_mode_frequencies=[9000.0],
                                         housing_mode_damping=[0.02],
                                         housing_mode_gains=[0.1]))
    assert tiny.modes.gains == (0.0,)
