# Spiral bevel gear pair of the paper (Table 1 and Section 3.1), SI units, angles in rad.
# ROS 2 parameter-file format: the node `gear_dyn` reads it by default; the offline tools too.
# Bearing arrays are ordered [x1, y1, z1, x2, y2, z2] (pinion = 1, gear = 2).
gear_dyn:
  ros__parameters:
    # --- structural (read-only while the node runs) -------------------------------------
    pinion_mass: 1.0                     # m1 [kg]
    gear_mass: 5.0                       # m2 [kg]
    pinion_inertia: 3.0e-3               # I1 [kg m^2]  (3000 kg mm^2)
    gear_inertia: 11.2e-3                # I2 [kg m^2]  (11 200 kg mm^2)
    pinion_base_radius: 0.030            # r1 [m]
    gear_mesh_radius: 0.130              # r_m [m]
    pressure_angle: 0.36913713679680066      # alpha_n [rad] = 21.15 deg
    helix_angle: 0.6108652381980153          # beta [rad] = 35 deg
    pinion_cone_angle: 0.22252947962927702    # gamma_1 [rad] = 12.75 deg
    mesh_stiffness: 1.19e+9              # k_m [N/m]  (1.19e6 N/mm)
    bearing_stiffness: [0.35e+9, 0.35e+9, 0.35e+9, 0.35e+9, 0.35e+9, 0.35e+9]   # k_ij [N/m]
    characteristic_length: 10.0e-6       # b_c [m]
    force_sign: consistent               # 'consistent' or 'printed' (see docs/model.md)
    # --- clearances (live) -----------------------------------------------------------------
    half_backlash: 40.0e-6               # b [m]
    bearing_half_clearance: [10.0e-6, 10.0e-6, 10.0e-6, 10.0e-6, 10.0e-6, 10.0e-6]  # [m]
    # --- damping (live) --------------------------------------------------------------------
    zeta: 0.08                           # mesh damping ratio (eq. 7)
    bearing_damping_ratio: 0.05          # zeta_ij of all six bearings (not in the paper)
    # bearing_damping_ratios: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]   # optional per-axis override
    # --- excitation and load, dimensionless as in the paper (live) -------------------------
    omega_h: 1.0                         # Omega_h / omega_n
    f_m: 0.1                             # F_m / (m_e b_c omega_n^2); T1 = f_m * 11 900 N * r1
    lambda_e: 0.3                        # static transmission error amplitude
    epsilon: 0.2                         # k(t)/k_m = 1 - epsilon cos(phi)
    # --- seeded faults (live; zero severity / amplitude = healthy, docs/model.md) -----------
    pinion_fault_tooth: 0                # crack / chipped tooth, 0..7
    pinion_fault_severity: 0.0           # stiffness loss s in [0, 1): K (1 - s sin^8(phi/2))
    gear_fault_tooth: 0                  # 0..40
    gear_fault_severity: 0.0
    pinion_pitting_tooth: 0              # pitting / spall: transmission-error bump
    pinion_pitting_amplitude: 0.0        # [m]
    pinion_pitting_width: 0.25           # support, fraction of a mesh cycle
    gear_pitting_tooth: 0
    gear_pitting_amplitude: 0.0          # [m]
    gear_pitting_width: 0.25
    pinion_runout: 0.0                   # [m] run-out transmission error at the pinion speed
    pinion_runout_phase: 0.0             # [rad]
    gear_runout: 0.0                     # [m]
    gear_runout_phase: 0.0               # [rad]
    # --- rolling-element bearings (docs/explanation/bearings.md) ---------------------------
    pinion_bearing_elements: 9           # read-only; SKF 6205-2RS JEM (CWRU)
    pinion_bearing_element_diameter: 0.007940039999999999  # [m]
    pinion_bearing_pitch_diameter: 0.0390398  # [m]
    pinion_bearing_contact_angle: 0.0    # [rad]
    gear_bearing_elements: 9
    gear_bearing_element_diameter: 0.007940039999999999
    gear_bearing_pitch_diameter: 0.0390398
    gear_bearing_contact_angle: 0.0
    pinion_bearing_outer_severity: 0.0   # [N] peak impulse force; 0 = healthy
    pinion_bearing_outer_size: 0.000178  # [m] defect width along the race
    pinion_bearing_inner_severity: 0.0
    pinion_bearing_inner_size: 0.000178
    pinion_bearing_element_severity: 0.0
    pinion_bearing_element_size: 0.000178
    pinion_bearing_cage_severity: 0.0
    pinion_bearing_cage_size: 0.000178
    gear_bearing_outer_severity: 0.0
    gear_bearing_outer_size: 0.000178
    gear_bearing_inner_severity: 0.0
    gear_bearing_inner_size: 0.000178
    gear_bearing_element_severity: 0.0
    gear_bearing_element_size: 0.000178
    gear_bearing_cage_severity: 0.0
    gear_bearing_cage_size: 0.000178
    bearing_slip: 0.015                  # random slip of the impulse periods
    pinion_unbalance: 0.0                # [kg m] m_u e
    gear_unbalance: 0.0
    # --- numerics --------------------------------------------------------------------------
    steps_per_period: 256                # RK4 steps per mesh period
    split_at_clearances: true            # split steps at clearance crossings (4th order)
