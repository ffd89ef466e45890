# The seed-002 robot as data: joints in drive order, their kinds, limits and drive scaling.
# Read by the CAN driver and the simulated amplifiers (parameter robot_description), through
# ctr_hw_can.description. SI units: rad, m.
#
# Scaling: rotation counts/rad = encoder_counts_per_rev * gear_ratio / (2 pi); translation
# counts/m = encoder_counts_per_rev * gear_ratio / lead_screw_pitch_m. Assumed lab values (the
# seed gives none): 4096 counts/rev motor encoders, 19:1 gearheads on the rotations, direct
# drive on 2 mm lead screws.
#
# Limits (position_limits, boxes per joint; the coupled l_3 = tube3_translation -
# outer_translation >= 15 mm is teleop's IK's, through the joint map):
# - rotations +-1000 rad: no cable wrap, and a path around the robot's axis winds the
#   assembly one turn per lap; they guard against runaway, not against wrap;
# - outer_translation (insertion z of tubes 1-2): [-0.05, 0.1] m, the operating range of
#   ctr_models.joints.SEED002_OPERATING_LIMITS['z'] (the circle needs the assembly 27 mm
#   behind the reference, the square 47 mm ahead);
# - tube3_translation = z + l_3 with l_3 in SEED002_OPERATING_LIMITS['l_3'] = [0.015,
#   0.08639] m: [-0.035, 0.18639] m.
robot:
  name: seed002
  joints:
    - {name: tube1_rotation, kind: rotation, position_limits: [-1000.0, 1000.0],
       velocity_max: 3.0, acceleration_max: 15.0, encoder_counts_per_rev: 4096.0,
       gear_ratio: 19.0, lead_screw_pitch_m: 0.0, position_offset: 0.0}
    - {name: tube2_rotation, kind: rotation, position_limits: [-1000.0, 1000.0],
       velocity_max: 3.0, acceleration_max: 15.0, encoder_counts_per_rev: 4096.0,
       gear_ratio: 19.0, lead_screw_pitch_m: 0.0, position_offset: 0.0}
    - {name: tube3_rotation, kind: rotation, position_limits: [-1000.0, 1000.0],
       velocity_max: 3.0, acceleration_max: 15.0, encoder_counts_per_rev: 4096.0,
       gear_ratio: 19.0, lead_screw_pitch_m: 0.0, position_offset: 0.0}
    - {name: outer_translation, kind: translation, position_limits: [-0.05, 0.1],
       velocity_max: 0.02, acceleration_max: 0.2, encoder_counts_per_rev: 4096.0,
       gear_ratio: 1.0, lead_screw_pitch_m: 0.002, position_offset: 0.0}
    - {name: tube3_translation, kind: translation, position_limits: [-0.035, 0.18639],
       velocity_max: 0.02, acceleration_max: 0.2, encoder_counts_per_rev: 4096.0,
       gear_ratio: 1.0, lead_screw_pitch_m: 0.002, position_offset: 0.0}
