"""The result of a one-parameter sweep, its classification and its files (NPZ, CSV).

Kept apart from the engine (sweep.py) so that readers of sweep files (figures, reports,
notebooks) need nothing of numba.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import json
import math
from typing import Any, Dict, List, Optional

import numpy as np

from ...model.layout import N_STATE
from ...dynamics import poincare as pc
from ...dynamics import classify as cl
from ...dynamics.classify import label_points, spread_ratio

STATUS_OK = 0
STATUS_DIVERGED = 1


@dataclass
class SweepResult:
    """Section points per parameter value (NaN-padded) and their classification."""

    name: str
    values: np.ndarray          # parameter values (SI / dimensionless as in GearParams)
    d: np.ndarray               # (n, cap) D = delta/b_c at phi = 0
    v: np.ndarray               # (n, cap) D' = dD/dtau
    count: np.ndarray           # valid points per value
    status: np.ndarray          # 0 ok, 1 diverged
    lyap: Optional[np.ndarray]  # (n, 2) exponent per mesh period and its standard error
    state_end: Optional[np.ndarray] = None     # (n, N_STATE) model state after each point
    config: Dict[str, Any] = field(default_factory=dict)
    elapsed_s: float = 0.0
    decision: Optional[Dict[str, np.ndarray]] = None    # decide.DECISION_FIELDS, if decided

    @property
    def period(self) -> np.ndarray:
        return pc.detect_periods(self.d, self.v)

    @property
    def labels(self) -> List[str]:
        """Class per point: the decided ones (and 'undecided') where the sweep was decided."""
        if self.decision is not None:
            return decided_labels(self.decision)
        return label_points(self.period, self.lyap, self.status, self.spread_ratio)

    def undecided(self) -> List[dict]:
        """The undecided points with their figures (none if the sweep was not decided)."""
        if self.decision is None:
            return []
        return undecided_figures(self.decision, self.values, self.name)

    @property
    def spread_ratio(self) -> np.ndarray:
        """Spread of the later half of each point's section points over the earlier half."""
        return spread_ratio(self.d, self.v, self.count)

    def save_npz(self, path: str) -> None:
        np.savez_compressed(path, name=self.name, values=self.values, D=self.d, D_dot=self.v,
                            count=self.count, status=self.status,
                            lyapunov=(self.lyap if self.lyap is not None else np.zeros((0, 2))),
                            period=self.period, labels=np.array(self.labels),
                            state_end=(self.state_end if self.state_end is not None
                                       else np.zeros((0, N_STATE))),
                            config=json.dumps(self.config), **(self.decision or {}))

    def save_csv(self, points_path: str, classes_path: str) -> None:
        """Long CSV of all section points, and one row per value with its class."""
        with open(points_path, 'w', encoding='utf-8') as f:
            f.write(f'{self.name},point,D,D_dot\n')
            for i, val in enumerate(self.values.tolist()):
                for k in range(int(self.count[i])):
                    f.write(f'{val!r},{k},{float(self.d[i, k])!r},{float(self.v[i, k])!r}\n')
        period, labels = self.period, self.labels
        dec = self.decision
        with open(classes_path, 'w', encoding='utf-8') as f:
            f.write(f'{self.name},class,period_n,lyapunov_per_period,lyapunov_stderr,points'
                    + (DECISION_CSV_HEAD if dec is not None else '') + '\n')
            for i, val in enumerate(self.values.tolist()):
                lam = self.lyap[i].tolist() if self.lyap is not None else (math.nan, math.nan)
                f.write(f'{val!r},{labels[i]},{int(period[i])},{lam[0]!r},{lam[1]!r},'
                        f'{int(self.count[i])}' + (_decision_cells(dec, i) if dec else '')
                        + '\n')

    @classmethod
    def load_npz(cls, path: str) -> 'SweepResult':
        z = np.load(path, allow_pickle=False)
        lyap = z['lyapunov']
        return cls(name=str(z['name']), values=z['values'], d=z['D'], v=z['D_dot'],
                   count=z['count'], status=z['status'], lyap=lyap if lyap.size else None,
                   state_end=(z['state_end'] if 'state_end' in z.files and z['state_end'].size
                              else None),
                   config=json.loads(str(z['config'])),
                   decision=({k: z[k] for k in DECISION_FIELDS} if 'dec_reason' in z.files
                             else None))


DECISION_FIELDS = ('dec_period', 'dec_lyap', 'dec_ratio', 'dec_near', 'dec_rounds',
                   'dec_reason', 'dec_status', 'dec_periods')
"""The arrays of a decided sweep (explore/decide.py), per point: period, exponent and error
(per mesh period), spread ratio, near-miss return (residual / tolerance), extra rounds run,
ambiguity left (classify.AMBIGUITY, 0 = decided), status, and the mesh periods of the record
the figures come from."""
DECISION_CSV_HEAD = (',decided_period_n,decided_lyapunov_per_period,decided_lyapunov_stderr,'
                     'near_return_tolerances,extra_rounds,record_periods,ambiguity')


def _decision_cells(dec: Dict[str, np.ndarray], i: int) -> str:
    """The decision's figures of point i as CSV cells (the ambiguity left, 0 = decided)."""
    return (f",{int(dec['dec_period'][i])},{float(dec['dec_lyap'][i, 0])!r},"
            f"{float(dec['dec_lyap'][i, 1])!r},{float(dec['dec_near'][i])!r},"
            f"{int(dec['dec_rounds'][i])},{int(dec['dec_periods'][i])},"
            f"{int(dec['dec_reason'][i])}")


def decided_labels(dec: Dict[str, np.ndarray]) -> List[str]:
    """The class of every point of a decision: its motion, or 'undecided'."""
    out = []
    for i in range(dec['dec_period'].size):
        if int(dec['dec_reason'][i]) != cl.DECIDED:
            out.append(cl.UNDECIDED)
            continue
        out.append(cl.motion(int(dec['dec_period'][i]), float(dec['dec_lyap'][i, 0]),
                             float(dec['dec_lyap'][i, 1]), float(dec['dec_ratio'][i]),
                             int(dec['dec_status'][i])))
    return out


def undecided_figures(dec: Dict[str, np.ndarray], values: np.ndarray,
                      name: str = 'value') -> List[dict]:
    """One record per undecided point: where, why, and the last round's figures."""
    rows = []
    for i in np.nonzero(dec['dec_reason'] != cl.DECIDED)[0]:
        rows.append({name: float(values[i]), 'reason': cl.AMBIGUITY[int(dec['dec_reason'][i])],
                     'lyapunov_per_period': float(dec['dec_lyap'][i, 0]),
                     'lyapunov_stderr': float(dec['dec_lyap'][i, 1]),
                     'period_n': int(dec['dec_period'][i]),
                     'near_return_tolerances': float(dec['dec_near'][i]),
                     'spread_ratio': float(dec['dec_ratio'][i]),
                     'rounds': int(dec['dec_rounds'][i]),
                     'record_periods': int(dec['dec_periods'][i])})
    return rows
