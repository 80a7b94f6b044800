"""Test-only reference: eq. (21) assembled as matrices M, C, K(tau) and solved with numpy.

Written independently of the numba kernel (matrix form instead of the kernel's row-by-row
elimination, explicit time instead of the phase state) so that agreement between the two means
something.  It shares only ``derive`` (the derived quantities are tested on their own).
"""

from typing import Tuple

import numpy as np

from gear_dyn_ros.model import derive, GearParams


def matrices(p: GearParams) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K0 (bearing part), and the mesh column pattern of eq. (21), with our sign reading.

    Returns (M, C, Kb, mesh_col) where the stiffness matrix at time tau is
    ``Kb + K(tau) * mesh_col`` acting on the vector of dead-zone values.
    """
    d = derive(p)
    a1, a2, a3, a4, a5, a6 = d.a
    s = d.ysign
    m = np.eye(7)
    m[6, :6] = [-a4, a5, a6, a4, -a5, -a6]
    coef = np.array([a1, s * a2, -a3, -a1, -s * a2, a3])   # LHS column 7 of eq. (21)
    zmj = np.repeat(d.zeta_mj, 3)
    kmj = np.repeat(d.kbar_mj, 3)
    c = np.zeros((7, 7))
    c[np.arange(6), np.arange(6)] = 2.0 * np.asarray(d.zeta_b)
    c[:6, 6] = 2.0 * coef * zmj
    c[6, 6] = 2.0 * d.zeta_m * a6          # the printed "2[... 2 zeta_m a6]" read as 2 zeta_m a6
    kb = np.zeros((7, 7))
    kb[np.arange(6), np.arange(6)] = d.kbar
    mesh_col = np.zeros((7, 7))
    mesh_col[:6, 6] = coef * kmj
    mesh_col[6, 6] = a6
    return m, c, kb, mesh_col


def dead_zones(q: np.ndarray, p: GearParams) -> np.ndarray:
    d = derive(p)
    b = np.array(list(d.clearance_bar) + [d.backlash_bar])
    return np.where(q > b, q - b, np.where(q < -b, q + b, 0.0))


class MatrixModel:
    """y = [q(7), q'(7)] as a function of explicit time tau (phi = omega_h tau)."""

    def __init__(self, p: GearParams) -> None:
        self.p = p
        self.m, self.c, self.kb, self.mesh_col = matrices(p)
        self.m_inv = np.linalg.inv(self.m)
        d = derive(p)
        self.b = np.array(list(d.clearance_bar) + [d.backlash_bar])

    def __call__(self, tau: float, y: np.ndarray) -> np.ndarray:
        p = self.p
        q, v = y[:7], y[7:]
        phi = p.omega_h * tau
        k_t = 1.0 - p.epsilon * np.cos(phi)
        fq = np.where(q > self.b, q - self.b, np.where(q < -self.b, q + self.b, 0.0))
        force = np.zeros(7)
        force[6] = p.f_m + p.lambda_e * p.omega_h ** 2 * np.sin(phi)
        rhs = force - self.c @ v - (self.kb + k_t * self.mesh_col) @ fq
        return np.concatenate([v, self.m_inv @ rhs])


def linear_response(p: GearParams, omega: float) -> np.ndarray:
    """Complex steady-state amplitudes Q (7) of q for forcing lambda w^2 sin(w tau) on row 7.

    Valid with zero clearances and epsilon = 0 (then the model is linear time-invariant):
    q = Re(Q e^{i w tau}) with (-w^2 M + i w C + K) Q = F, F = -i lambda w^2 e_7 (sin = Re(-i e)).
    """
    m, c, kb, mesh_col = matrices(p)
    k = kb + mesh_col
    f = np.zeros(7, dtype=complex)
    f[6] = -1j * p.lambda_e * omega ** 2
    return np.linalg.solve(-omega ** 2 * m + 1j * omega * c + k, f)
