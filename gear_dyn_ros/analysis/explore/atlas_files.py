"""Atlas outputs: NPZ with a JSON sidecar (coordinates, attributes), CSV and PNG heat maps.

The NPZ holds every per-point array on the grid ``[y, x]``; the sidecar ``atlas.json`` says
what each array is (unit, meaning), gives both coordinate axes with their values and units,
and the attributes: the full parameter set, the run settings and the software versions.  The
CSV has one row per point, numbers written with ``repr`` (shortest exact round trip), so the
same atlas always gives the same bytes.
"""

from __future__ import annotations

from importlib import metadata
import json
import os
import platform
from typing import Dict, List

import matplotlib

matplotlib.use('Agg')
from matplotlib.patches import Patch  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...model import kernel  # noqa: E402
from .atlas import AtlasResult, REGIME_NAMES  # noqa: E402

VARIABLES = {
    'period': ('1', 'period n of the motion in mesh periods (nT); 0 none up to 16T; -1 diverged'),
    'label': ('', 'motion class: nT, chaotic, quasi-periodic, unresolved, nonperiodic, diverged'),
    'lyapunov': ('1/mesh period', 'largest Lyapunov exponent per mesh period (NaN: not asked)'),
    'lyapunov_stderr': ('1/mesh period', 'its batch-means standard error'),
    'impact_regime': ('', 'code into impact_regime_names: ' + ', '.join(REGIME_NAMES)),
    'drive_impacts_per_period': ('1', 'drive-side tooth re-contacts per mesh period'),
    'back_impacts_per_period': ('1', 'back-side tooth impacts per mesh period'),
    'bearing_contacts_per_period': ('1', 'bearing clearance closures per mesh period'),
    'max_mesh_force': ('N', 'peak dynamic mesh force k(t) f(delta) + c_m delta_dot'),
    'housing_acc_rms': ('m/s^2', 'RMS housing acceleration over the six bearing axes'),
    'status': ('', '0 ok, 1 diverged'),
    'D': ('1', 'Poincare section points D = delta/b_c, NaN-padded [y, x, k]'),
    'D_dot': ('1', "Poincare section points D' = dD/dtau, NaN-padded [y, x, k]"),
    'points': ('1', 'valid section points per grid point'),
}


def software_versions() -> Dict[str, str]:
    out = {}
    for dist in ('gear_dyn_ros', 'numpy', 'numba', 'dask', 'distributed'):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = 'unknown'
    out['python'] = platform.python_version()
    return out


def arrays_of(res: AtlasResult) -> Dict[str, np.ndarray]:
    return {
        'period': res.period, 'label': res.labels.astype(str),
        'lyapunov': res.lyap[..., 0], 'lyapunov_stderr': res.lyap[..., 1],
        'impact_regime': res.regime,
        'drive_impacts_per_period': res.per_period(kernel.DRIVE_IMPACT),
        'back_impacts_per_period': res.per_period(kernel.BACK_IMPACT),
        'bearing_contacts_per_period': res.per_period(kernel.BEARING_CONTACT),
        'max_mesh_force': res.max_mesh_force, 'housing_acc_rms': res.housing_acc_rms,
        'status': res.status, 'D': res.d, 'D_dot': res.v, 'points': res.count,
    }


def write_npz_json(res: AtlasResult, out_dir: str) -> List[str]:
    spec = res.spec
    arrays = arrays_of(res)
    npz = os.path.join(out_dir, 'atlas.npz')
    np.savez_compressed(npz, x=spec.x.values, y=spec.y.values, **arrays)
    side = {
        'format': 'gear_dyn_ros atlas 1: arrays in atlas.npz on the grid [y, x]',
        'coordinates': {
            'x': {'name': spec.x.name, 'unit': spec.x.unit, 'values': spec.x.values.tolist()},
            'y': {'name': spec.y.name, 'unit': spec.y.unit, 'values': spec.y.values.tolist()},
        },
        'variables': {k: {'unit': u, 'description': d} for k, (u, d) in VARIABLES.items()},
        'impact_regime_names': list(REGIME_NAMES),
        'attributes': {'parameters': spec.base.to_dict(), 'settings': spec.config(),
                       'software': software_versions(), 'key': spec.key(),
                       'elapsed_s': res.elapsed_s},
    }
    path = os.path.join(out_dir, 'atlas.json')
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(side, f, indent=1)
    return [npz, path]


def _num(v: float) -> str:
    return repr(float(v))


def write_csv(res: AtlasResult, out_dir: str) -> str:
    spec = res.spec
    a = arrays_of(res)
    cols = ['label', 'period', 'lyapunov', 'lyapunov_stderr', 'impact_regime',
            'drive_impacts_per_period', 'back_impacts_per_period',
            'bearing_contacts_per_period', 'max_mesh_force', 'housing_acc_rms', 'status',
            'points']
    names = {'max_mesh_force': 'max_mesh_force_N', 'housing_acc_rms': 'housing_acc_rms_m_s2',
             'period': 'period_n', 'lyapunov': 'lyapunov_per_period'}
    path = os.path.join(out_dir, 'atlas.csv')
    xs, ys = spec.x.values, spec.y.values
    with open(path, 'w', encoding='utf-8', newline='\n') as f:
        f.write(','.join([spec.x.name, spec.y.name] + [names.get(c, c) for c in cols]) + '\n')
        for r in range(ys.size):
            for c in range(xs.size):
                row = [_num(xs[c]), _num(ys[r])]
                for name in cols:
                    v = a[name][r, c]
                    if name == 'label':
                        row.append(str(v))
                    elif name == 'impact_regime':
                        row.append(REGIME_NAMES[int(v)])
                    elif isinstance(v, (np.integer, int)):
                        row.append(str(int(v)))
                    else:
                        row.append(_num(v))
                f.write(','.join(row) + '\n')
    return path


def _axis_label(axis) -> str:
    return f'{axis.name} [{axis.unit}]' if axis.unit else axis.name


def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _categorical(ax, res, codes: np.ndarray, names: List[str]):
    cmap = plt.get_cmap('tab20', max(1, len(names)))
    ax.pcolormesh(_edges(res.spec.x.values), _edges(res.spec.y.values), codes, cmap=cmap,
                  vmin=-0.5, vmax=len(names) - 0.5, shading='flat')
    present = sorted(set(codes.ravel().tolist()))
    ax.legend(handles=[Patch(color=cmap(k), label=names[k]) for k in present],
              loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)


def _continuous(fig, ax, res, z: np.ndarray, label: str, cmap: str = 'viridis',
                symmetric: bool = False):
    kw = {}
    if symmetric and np.isfinite(z).any():
        m = float(np.nanmax(np.abs(z))) or 1.0
        kw = dict(vmin=-m, vmax=m)
    mesh = ax.pcolormesh(_edges(res.spec.x.values), _edges(res.spec.y.values),
                         np.ma.masked_invalid(z), cmap=cmap, shading='flat', **kw)
    fig.colorbar(mesh, ax=ax, label=label)


def write_pngs(res: AtlasResult, out_dir: str) -> List[str]:
    """One heat map per quantity, labelled axes, a legend (categories) or a colour bar."""
    spec = res.spec
    a = arrays_of(res)
    files = []
    period_names = ['diverged', 'no period <= 16T'] + [f'{n}T' for n in range(1, 17)]
    labels = sorted(set(a['label'].ravel().tolist()))
    maps = [
        ('period', 'period (Poincare section)',
         lambda fig, ax: _categorical(ax, res, a['period'] + 1, period_names)),
        ('class', 'motion class',
         lambda fig, ax: _categorical(ax, res, np.vectorize(labels.index)(a['label']),
                                      labels)),
        ('lyapunov', 'largest Lyapunov exponent',
         lambda fig, ax: _continuous(fig, ax, res, a['lyapunov'],
                                     'largest Lyapunov exponent [1/mesh period]', 'coolwarm',
                                     True)),
        ('impact_regime', 'impact regime',
         lambda fig, ax: _categorical(ax, res, a['impact_regime'], list(REGIME_NAMES))),
        ('max_mesh_force', 'peak mesh force',
         lambda fig, ax: _continuous(fig, ax, res, a['max_mesh_force'],
                                     'peak mesh force [N]')),
        ('housing_acc_rms', 'RMS housing acceleration',
         lambda fig, ax: _continuous(fig, ax, res, a['housing_acc_rms'],
                                     'RMS housing acceleration [m/s$^2$]', 'magma')),
    ]
    mode = 'continuation along x' if spec.continuation else 'fresh starts'
    for stem, title, draw in maps:
        if stem == 'lyapunov' and not spec.lyapunov:
            continue
        fig, ax = plt.subplots(figsize=(8.5, 5.5), constrained_layout=True)
        draw(fig, ax)
        ax.set_xlabel(_axis_label(spec.x))
        ax.set_ylabel(_axis_label(spec.y))
        ax.set_title(f'{title}: {spec.x.count} x {spec.y.count} points, {mode}, '
                     f'{spec.transient_periods}+{spec.record_periods} periods', fontsize=10)
        path = os.path.join(out_dir, f'atlas_{stem}.png')
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files


def write_all(res: AtlasResult, out_dir: str) -> List[str]:
    os.makedirs(out_dir, exist_ok=True)
    return write_npz_json(res, out_dir) + [write_csv(res, out_dir)] + write_pngs(res, out_dir)
