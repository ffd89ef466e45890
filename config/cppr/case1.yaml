# Seed 001 (Childs & Rucker, "A Kinetostatic Model for Concentric Push-Pull Robots"), Case 1:
# two tubes with constant stiffness-center offsets (sec. IV-B).
#   Table II  (tube dimensions, moduli): tube 1 r_o/r_i = 1.25/1.18 mm, E = 56.27 GPa, G = 21.15 GPa
#                                        tube 2 r_o/r_i = 1.095/1.016 mm, E = 73.43 GPa, G = 27.61 GPa
#   Table III (slots): phi = 90/90 deg, psi = 120/90 deg, kerf 0.15 mm, pitch 1.5 mm,
#                      patterned lengths L_i = 30 / 37.5 mm
#   Table IV  (rigidities, N cm^2 in the paper; N m^2 here = N cm^2 * 1e-4):
#              EI_x 17.83 / 20.70, EI_y 1.25 / 1.85, GJ 1.08 / 1.71, x_i = -1.09 / 0.94 mm,
#              alpha_i = beta_i = 0
# "An additional 3 mm uncut section is added to the tip": a rigid tip section here.
# Units: SI (m, rad, N*m^2). Schema: config/cppr/README.md.
name: case1
description: Seed 001 Case 1, two tubes, constant stiffness-center offsets (Tables II-IV)
polynomial_order: 3        # N of eqs. (14)-(15); the paper used 3
integration_steps: 12      # RK4 steps over s_1 in [0, L] (enough: see docs)
load_point: centerline
tip_length: 0.003          # uncut, glued tip section (m)
strain_limit: 0.06         # eps_max of eq. (39): design strain of superelastic nitinol
tubes:
  - name: tube1
    outer_radius: 1.25e-3
    inner_radius: 1.18e-3
    youngs_modulus: 56.27e9
    shear_modulus: 21.15e9
    patterned_length: 0.030   # L = 30 mm
    offset: -1.09e-3
    EI_x: 17.83e-4
    EI_y: 1.25e-4
    GJ: 1.08e-4
    alpha_deg: 0.0
    beta_deg: 0.0
    slots: {kerf: 0.15e-3, pitch: 1.5e-3, overlap_angle_deg: 120.0, backbone_angle_deg: 90.0}
  - name: tube2
    outer_radius: 1.095e-3
    inner_radius: 1.016e-3
    youngs_modulus: 73.43e9
    shear_modulus: 27.61e9
    patterned_length: 0.0375  # pattern from s_2 = -7.5 mm to the tip
    offset: 0.94e-3
    EI_x: 20.70e-4
    EI_y: 1.85e-4
    GJ: 1.71e-4
    alpha_deg: 0.0
    beta_deg: 0.0
    slots: {kerf: 0.15e-3, pitch: 1.5e-3, overlap_angle_deg: 90.0, backbone_angle_deg: 90.0}
