# Tube pair 2 of the simulated seed-000 experiment (`ctr-experiment tube-pair`), nominal (what the model is given).
#
# Seed 000 (Xu & Patel), section III: four Nitinol tube pairs (its Table I is lost from the text;
# "the main parameters ... curvature, length of tube, and stiffness ratio ... are almost the same
# as those in [8]"), outer tube fixed at a force/torque sensor, inner tube rotated by a motorised
# stage, 16 segments of 10 mm for a robot of 157 mm measured from the start of the curved
# section. The pairs here are chosen, not taken from the paper:
# - s = 0 is where both curved sections start (the seed measures positions from there);
#   outer tube: 50 mm straight transmission from the F/T sensor, 100 mm curved;
#   inner tube: 150 mm straight transmission from its stage, 157 mm curved (57 mm beyond the
#   outer tube's end: the robot is 157 mm long, 16 segments of 10 mm with the cut at 100 mm);
# - Nitinol E = 60 GPa, nu = 0.33; outer 2.0/1.6 mm, inner 1.4/1.0 mm (stiffness ratio
#   inner/outer 0.30);
# - pairs 1-4 differ in precurvature (4, 5, 6, 7 1/m; radius 250-143 mm), which sets how much
#   the pair twists: the seed's errors also grow from pair 1 to pair 4;
# - elastically stable over the whole rotation (pair 2: `ctr-models stability --tubes <this
#   file> --range alpha_2=0:6.2832:24 --range l_2=0.057:0.057:1`).
name: seed000_pair2
description: Seed 000 tube pair 2 (nominal), precurvature 5.0 1/m
tubes:
  - name: outer
    outer_diameter: 2.0e-3
    inner_diameter: 1.6e-3
    youngs_modulus: 60.0e9
    poissons_ratio: 0.33
    sections:
      - {length: 0.050, precurvature: [0.0, 0.0]}       # transmission (F/T sensor to s = 0)
      - {length: 0.100, precurvature: [0.0, 5.0]}
  - name: inner
    outer_diameter: 1.4e-3
    inner_diameter: 1.0e-3
    youngs_modulus: 60.0e9
    poissons_ratio: 0.33
    sections:
      - {length: 0.150, precurvature: [0.0, 0.0]}       # transmission (stage to s = 0)
      - {length: 0.157, precurvature: [0.0, 5.0]}
