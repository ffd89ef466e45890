# A two-segment CPPR (seed 001, sec. II-J and Fig. 2): a proximal Case 1 pair and a smaller
# distal pair deployed through its lumen. The paper gives no numbers for this robot: the distal
# tubes here are illustrative (sized to pass inside tube 2 of Case 1, rigidities of the order of
# Case 1's scaled by the fourth power of the radius, and balanced, EI_x1 |x_1| = EI_x2 |x_2|, so
# that a force through the centerline does not twist the pair: the shear center of the pair is
# at sum EI_x,i (-x_i) / sum EI_x,i, 0.0006 mm from the centerline for Case 1). The distal pair's transmission runs through the
# proximal segment, bends with its centerline (bending stiffness below) and is axially and
# torsionally rigid, so the distal segment's base is the proximal tip frame.
# Actuation order: q = [q_1, q_2 (proximal), q_3, q_4 (distal)], m. Units: SI.
name: dual_segment
description: Two CPPR segments in series (sec. II-J), proximal = Case 1, distal illustrative
polynomial_order: 3
integration_steps: 12
load_point: centerline
strain_limit: 0.06
segments:
  - name: proximal
    tip_length: 0.003
    tubes:
      - name: p_tube1
        outer_radius: 1.25e-3
        inner_radius: 1.18e-3
        patterned_length: 0.030
        offset: -1.09e-3
        EI_x: 17.83e-4
        EI_y: 1.25e-4
        GJ: 1.08e-4
        slots: {kerf: 0.15e-3, pitch: 1.5e-3, overlap_angle_deg: 120.0}
      - name: p_tube2
        outer_radius: 1.095e-3
        inner_radius: 1.016e-3
        patterned_length: 0.0375
        offset: 0.94e-3
        EI_x: 20.70e-4
        EI_y: 1.85e-4
        GJ: 1.71e-4
        slots: {kerf: 0.15e-3, pitch: 1.5e-3, overlap_angle_deg: 90.0}
  - name: distal
    tip_length: 0.002
    transmission_bending_stiffness: 0.2e-4   # flexible symmetric pattern, N m^2
    tubes:
      - name: d_tube1
        outer_radius: 0.80e-3
        inner_radius: 0.74e-3
        patterned_length: 0.020
        offset: -0.50e-3
        EI_x: 2.4e-4
        EI_y: 0.21e-4
        GJ: 0.18e-4
      - name: d_tube2
        outer_radius: 0.68e-3
        inner_radius: 0.62e-3
        patterned_length: 0.025
        offset: 0.60e-3
        EI_x: 2.0e-4
        EI_y: 0.17e-4
        GJ: 0.15e-4
