# Test fixture: the FIRST version of config/tubesets/seed002_three_tube.yaml (transmissions
# 100/150/200 mm), kept because it is bistable (stability number up to 16.6): the mechanics
# tests of snapping, continuation and branch-following need a robot with several equilibria.
# The shipped tube set is the revised, stable one (docs/ctr_models_mechanics.md).
# The three-tube robot of seed 002 (Dupont lab, "Real-time Adaptive Kinematic Model Estimation of
# Concentric Tube Robots"), Table I:
#
#                      Tube 1     Tube 2     Tube 3 (sec. 1)  Tube 3 (sec. 2)
#   length (mm)        150        150        150              86.39
#   curvature (1/m)    4.348      4.348      0.0              18.182
#   relative stiffness 1          1          0.286            0.286
#
# Tubes 1 and 2 translate together and rotate independently; tube 3 translates and rotates on its
# own (kinematic variables alpha_2, alpha_3, L_3). Units: SI (m, 1/m, N*m^2).
#
# Assumptions (not in the paper), chosen here:
# - Absolute stiffness: Nitinol with E = 60 GPa and nu = 0.33 (GJ/EI = 1/(1 + nu) = 0.752) for a
#   tube 3 of OD 1.60 mm / ID 1.20 mm: EI_3 = E*pi*(OD^4 - ID^4)/64 = 0.0131960 N*m^2.
#   EI_1 = EI_2 = EI_3 / 0.286 = 0.04614 N*m^2 (the values below keep the ratio 0.286 exact).
#   The diameters of tubes 1 and 2 (2.57/2.30 and 2.214/1.70 mm) were picked so that
#   E*pi*(OD^4 - ID^4)/64 gives that stiffness to within 0.2 % and the tubes nest; they are used
#   here only for the nesting check.
# - The table's lengths are the parts of the tubes that leave the entry point (s = 0). Each tube
#   also has a straight transmission section between its actuator and the entry point, whose
#   torsion the model includes: 100 mm (tube 1), 150 mm (tube 2), 200 mm (tube 3).
# - Precurvature lies along the material y axis, (u_x*, u_y*) = (0, kappa): with all alphas zero
#   the tubes bend towards +x of ctr_base, so the tip starts at (r, 0, d) as in seed 002 Fig. 2b.
# - Nominal configuration: curved sections of tubes 1 and 2 start at the entry point, so
#   beta_1 = -0.100 m and beta_2 = -0.150 m; tube 3's tip lies L_3 beyond the tip of tubes 1-2
#   (0 <= L_3 <= 0.08639 m): beta_3 = L_3 - 0.28639 m (tube 3 length 0.43639 m).
name: seed002_three_tube
description: Seed 002 Table I three-tube robot, E = 60 GPa Nitinol, transmissions 100/150/200 mm
tubes:
  - name: tube1
    bending_stiffness: 0.04614
    torsional_stiffness: 0.03469
    outer_diameter: 2.57e-3
    inner_diameter: 2.30e-3
    sections:
      - {length: 0.100, precurvature: [0.0, 0.0]}      # transmission (held straight)
      - {length: 0.150, precurvature: [0.0, 4.348]}
  - name: tube2
    bending_stiffness: 0.04614
    torsional_stiffness: 0.03469
    outer_diameter: 2.214e-3
    inner_diameter: 1.70e-3
    sections:
      - {length: 0.150, precurvature: [0.0, 0.0]}      # transmission (held straight)
      - {length: 0.150, precurvature: [0.0, 4.348]}
  - name: tube3
    bending_stiffness: 0.01319604                       # 0.286 * 0.04614
    torsional_stiffness: 0.00992134                     # 0.286 * 0.03469
    outer_diameter: 1.60e-3
    inner_diameter: 1.20e-3
    sections:
      - {length: 0.200, precurvature: [0.0, 0.0]}      # transmission (held straight)
      - {length: 0.150, precurvature: [0.0, 0.0]}      # Table I section 1
      - {length: 0.08639, precurvature: [0.0, 18.182]} # Table I section 2
