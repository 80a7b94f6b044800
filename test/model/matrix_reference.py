"""Test-only reference: eq. (21) assembled as matrices M, C, K(tau) and solved with numpy.

Written independently of the numba kernel (matrix form instead of the kernel's row-by-row
elimination, explicit time instead of the phase state) so that agreement between the two means
something.  It shares only ``derive`` (the derived quantities are tested on their own); the
readings of the printed equations (``mesh_damping_factor``, ``load_term``, ``force_sign``,
``mesh_damping``) are taken from the parameter set here, by their documented meaning.
"""

from typing import Tuple

import numpy as np
from scipy.integrate import solve_ivp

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
    # the printed "2[... 2 zeta_m a6]": 2 zeta_m a6 (mesh_damping_factor 2) or 4 zeta_m a6 (4)
    c[6, 6] = float(p.mesh_damping_factor) * d.zeta_m * a6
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


def load(p: GearParams) -> float:
    """Right-hand side's load of the mesh row: f_m as printed, a6 f_m (load_term a6_f_m)."""
    a6 = np.cos(p.pressure_angle) * np.cos(p.helix_angle)
    return a6 * p.f_m if p.load_term == 'a6_f_m' else p.f_m


class MatrixModel:
    """y = [q(7), q'(7)] as a function of explicit time tau (phi = omega_h tau).

    With ``mesh_damping: in_contact`` the mesh damping (column 7 of C) acts only while
    |delta| > b; ``contact`` forces that choice (True/False) for an integration segment that
    is known to lie on one side (see :func:`solve`), None decides from the state."""

    def __init__(self, p: GearParams, contact=None) -> None:
        self.p = p
        self.m, self.c, self.kb, self.mesh_col = matrices(p)
        self.c_apart = self.c.copy()
        if p.mesh_damping == 'in_contact':
            self.c_apart[:, 6] = 0.0
        self.m_inv = np.linalg.inv(self.m)
        d = derive(p)
        self.b = np.array(list(d.clearance_bar) + [d.backlash_bar])
        self.load = load(p)
        self.contact = contact

    def __call__(self, tau: float, y: np.ndarray) -> np.ndarray:
        p = self.p
        q, v = y[:7], y[7:]
        phi = p.omega_h * tau
        k_t = 1.0 - p.epsilon * np.cos(phi)
        fq = np.where(q > self.b, q - self.b, np.where(q < -self.b, q + self.b, 0.0))
        force = np.zeros(7)
        force[6] = self.load + p.lambda_e * p.omega_h ** 2 * np.sin(phi)
        contact = abs(q[6]) > self.b[6] if self.contact is None else self.contact
        c = self.c if contact else self.c_apart
        rhs = force - c @ v - (self.kb + k_t * self.mesh_col) @ fq
        return np.concatenate([v, self.m_inv @ rhs])


def solve(p: GearParams, y0: np.ndarray, t_eval: np.ndarray, rtol: float = 1e-11,
          atol: float = 1e-13, max_step: float = np.inf) -> np.ndarray:
    """DOP853 from y0 (14) at tau = 0 to the times t_eval; (14, n) states there.

    Where the mesh damping is gated (``in_contact``) the right-hand side jumps where delta
    crosses +-b, so the run is cut there (terminal events) and restarted with the region the
    motion enters (drive contact, apart, back contact) fixed for the segment: every segment is
    then smooth apart from the bearing kinks, as the ungated model is."""
    kw = dict(method='DOP853', rtol=rtol, atol=atol, max_step=max_step)
    if p.mesh_damping != 'in_contact':
        sol = solve_ivp(MatrixModel(p), (0.0, t_eval[-1]), y0, t_eval=t_eval, **kw)
        assert sol.success, sol.message
        return sol.y
    b = derive(p).backlash_bar
    out = np.full((14, t_eval.size), np.nan)
    tau, y = 0.0, np.array(y0, dtype=float)
    region = 1 if y[6] > b else (-1 if y[6] < -b else 0)       # drive, apart, back
    assert abs(abs(y[6]) - b) > 1e-9, 'start off the backlash levels'
    while True:
        levels = {1: ((b, -1),), -1: ((-b, 1),), 0: ((b, 1), (-b, -1))}[region]
        events = []
        for level, direction in levels:
            def event(t, z, level=level):
                return z[6] - level
            event.terminal, event.direction = True, direction
            events.append(event)
        sol = solve_ivp(MatrixModel(p, region != 0), (tau, t_eval[-1]), y, events=events,
                        dense_output=True, **kw)
        assert sol.success, sol.message
        end = sol.t[-1]
        inside = (t_eval > tau) & (t_eval <= end) if tau > 0.0 else (t_eval <= end)
        if inside.any():
            out[:, inside] = sol.sol(t_eval[inside])
        if sol.status != 1:                         # reached the end
            return out
        k = next(i for i, te in enumerate(sol.t_events) if te.size)
        tau, y = float(sol.t_events[k][0]), sol.y_events[k][0].copy()
        level, _ = levels[k]
        region = 0 if region != 0 else (1 if level > 0 else -1)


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
