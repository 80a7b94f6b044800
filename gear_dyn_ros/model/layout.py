"""Named positions of the engine's arrays: state vector, packed parameters, output rows.

Every index the numba kernels, the Simulator and the analysis use into the state vector, the
packed parameter vector (``derived.pack``), the kernel's output rows and its counters is named
here once.  numba reads module-level integers as compile-time constants, so naming them costs
nothing in the kernels.
"""

# -- state vector (16 entries, dimensionless; derivatives with respect to tau) ------------------
X1, Y1, Z1, X2, Y2, Z2, D = range(7)        # bearing coordinates / b_c, then D = delta / b_c
N_COORD = 7                                 # coordinates (and velocities)
VEL = 7                                     # velocity of coordinate i is at VEL + i
V_X1, V_Y1, V_Z1, V_X2, V_Y2, V_Z2, V_D = range(VEL, VEL + N_COORD)
PHI = 14                                    # mesh phase in [0, 2 pi)
MESH = 15                                   # mesh cycles completed (float64 integer, MESH' = 0)
N_DYN = 14                                  # coordinates and velocities (RK4 stages skip phi)
N_STATE = 16

# -- packed parameter vector (derived.pack) ---------------------------------------------------
P_ZETA_B = 0        # 0..5   zeta_ij, bearing damping
P_KBAR = 6          # 6..11  kbar_ij = k_ij / (m_j omega_n^2)
P_BBAR = 12         # 12..17 bearing half clearances / b_c
P_ZETA_M1 = 18      # zeta_m1 = c_m / (2 m1 omega_n)
P_ZETA_M2 = 19
P_ME_M1 = 20        # m_e / m1
P_ME_M2 = 21
P_A = 22            # 22..27 a1..a6
P_ZETA_M = 28       # zeta_m = c_m / (2 m_e omega_n)
P_BACKLASH = 29     # b / b_c
P_EPS = 30
P_LAMBDA = 31
P_OMEGA_H = 32
P_F_M = 33
P_YSIGN = 34        # +1 consistent, -1 printed
P_SPLIT = 35        # 1: split RK4 steps at clearance crossings (kernel.integrate)
# Seeded faults (model/faults.py), read from the packed vector (frozen() passes them through
# unchanged); tooth indices as float64 integers.
P_CRACK_TOOTH = 36      # 36, 37: pinion, gear tooth with a crack/chip
P_CRACK_S = 38          # 38, 39: its severity s (stiffness loss at the window's peak)
P_PIT_TOOTH = 40        # 40, 41: pinion, gear tooth with pitting
P_PIT_F = 42            # 42, 43: omega_h^2 * amplitude / b_c (the bump's force coefficient)
P_PIT_C0 = 44           # 44, 45: c0 = -cos(pi width), the bump's support edge in cos(phi)
P_PIT_INV = 46          # 46, 47: 1 / (1 + c0)
P_RUN_F = 48            # 48, 49: (omega_h / z)^2 * run-out / b_c (run-out force coefficient)
P_RUN_PHASE = 50        # 50, 51: run-out phase [rad]
P_RUN_ON = 52           # 1: some run-out amplitude is non-zero
# Readings of the printed equations (params.py: mesh_damping_factor, load_term, mesh_damping),
# values read by the kernel, so that every reading runs the same compiled code.
P_DAMP_FACTOR = 53      # 2 or 4: the mesh row's damping is factor * zeta_m * a6
P_LOAD_GAIN = 54        # 1 (load_term f_m) or a6 (a6_f_m): the mesh row's load is gain * f_m
P_DAMP_GATE = 55        # 1: mesh damping only in contact (|D| > b, mesh_damping in_contact)
N_PARAMS = 56

# The kernel's frozen coefficient tuple (kernel.frozen) keeps the packed layout, with products
# formed once: Q_2ZETA_B + i = 2 zeta_i, Q_2ZETA_M1/2 = 2 zeta_mj, Q_SA2 = s a2,
# Q_2ZETA_M_A6 = factor zeta_m a6 (factor 2 by default), Q_FE = lambda omega_h^2,
# Q_LOAD = gain f_m (gain 1 by default).  Other positions equal P_*.
Q_2ZETA_B = P_ZETA_B
Q_2ZETA_M1 = P_ZETA_M1
Q_2ZETA_M2 = P_ZETA_M2
Q_SA2 = P_A + 1
Q_2ZETA_M_A6 = P_ZETA_M
Q_FE = P_LAMBDA
Q_LOAD = P_F_M

# -- clearance channels (events): 0 mesh (coordinate D), 1..6 bearings X1..Z2 ------------------
N_CHANNELS = 7

# -- output rows: samples and Poincare points, events -------------------------------------------
R_TAU = 0
R_STATE = 1                                 # state i at R_STATE + i
R_ACC = R_STATE + N_STATE                   # acceleration of coordinate i at R_ACC + i
ROW = R_ACC + N_COORD                       # 24
R_MESH = R_STATE + MESH                     # mesh counter of the row (phi_total = 2 pi m + phi)
E_TAU, E_KIND, E_CHANNEL, E_VELOCITY, E_POSITION = range(5)
EVENT_ROW = 5

# -- carried phase trigonometry: [cos(phi), sin(phi), F(y) valid] --------------------------------
T_COS, T_SIN, T_VALID = range(3)
N_TRIG = 3

# -- counters the kernel writes for the caller -------------------------------------------------
C_SAMPLES, C_POINCARE, C_EVENTS, C_STEPS, C_STATUS, C_NEXT_SAMPLE = range(6)
N_COUNTS = 6
