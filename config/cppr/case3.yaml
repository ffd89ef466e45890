# Seed 001 Case 3: three tubes with constant stiffness-center offsets, 120 deg apart (sec. IV-F).
#   Table II  (tube dimensions): r_o/r_i = 1.25/1.18, 1.095/1.016, 0.900/0.811 mm
#   Table XI  (slots): phi = 10 deg, psi = 70 deg, gamma = 30/40/40 deg, kerf 0.15 mm,
#                      pitch 1.0 mm, patterned lengths L_i = 30 / 34 / 34 mm
#   Table XII (rigidities): EI_x 1.96 / 1.81 / 1.83, EI_y 1.78 / 1.78 / 1.89, GJ 2.73 / 2.78 / 2.91,
#              x_i = -1.12 / -0.983 / -0.764 mm, alpha_i = beta_i = 0 / 120 / 240 deg.
# Units of Table XII: the table says N m^2, but the values must be N cm^2 (as in Table IV):
#   - an UNCUT nitinol tube of Table II (tube 3, E = 68.48 GPa) has EI = E pi (r_o^4 - r_i^4)/4
#     = 0.0120 N m^2; 1.8 N m^2 would make the slotted tube 150 times stiffer than the uncut one;
#   - read as N cm^2 (1.8e-4 N m^2) they sit beside Case 1's compliant-axis values
#     (1.25 and 1.85 N cm^2), as expected for a pattern designed so that EI_x ~ EI_y (sec. III-A).
#   So EI [N m^2] = value [N cm^2] * 1e-4 below. The offsets (mm) agree with a 10 deg backbone:
#   an arc of half-angle 5 deg has its centroid at 0.999 r_mean (1.21, 1.06, 0.86 mm).
# Tip section: 3 mm rigid, as for Case 1 (an EM sensor sits at the tip in all cases; assumed).
# Units: SI (m, rad, N*m^2). Schema: config/cppr/README.md.
name: case3
description: Seed 001 Case 3, three tubes 120 deg apart, constant offsets (Tables II, XI, XII)
polynomial_order: 3
integration_steps: 12
load_point: centerline
tip_length: 0.003
strain_limit: 0.06
tubes:
  - name: tube1
    outer_radius: 1.25e-3
    inner_radius: 1.18e-3
    patterned_length: 0.030
    offset: -1.12e-3
    EI_x: 1.96e-4
    EI_y: 1.78e-4
    GJ: 2.73e-4
    alpha_deg: 0.0
    beta_deg: 0.0
    slots: {kerf: 0.15e-3, pitch: 1.0e-3, overlap_angle_deg: 70.0, backbone_angle_deg: 10.0}
  - name: tube2
    outer_radius: 1.095e-3
    inner_radius: 1.016e-3
    patterned_length: 0.034
    offset: -0.983e-3
    EI_x: 1.81e-4
    EI_y: 1.78e-4
    GJ: 2.78e-4
    alpha_deg: 120.0
    beta_deg: 120.0
    slots: {kerf: 0.15e-3, pitch: 1.0e-3, overlap_angle_deg: 70.0, backbone_angle_deg: 10.0}
  - name: tube3
    outer_radius: 0.900e-3
    inner_radius: 0.811e-3
    patterned_length: 0.034
    offset: -0.764e-3
    EI_x: 1.83e-4
    EI_y: 1.89e-4
    GJ: 2.91e-4
    alpha_deg: 240.0
    beta_deg: 240.0
    slots: {kerf: 0.15e-3, pitch: 1.0e-3, overlap_angle_deg: 70.0, backbone_angle_deg: 10.0}
