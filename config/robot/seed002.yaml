# The seed-002 robot as data: joints in drive order, their kinds, limits and drive scaling.
# The one robot description of the stack (SI units: rad, m):
# - the joint part (name, kind, position_limits, velocity_max, acceleration_max) is read by
#   ctr_models.robot_description, for every reader;
# - the CAN driver and the simulated amplifiers (parameter robot_description) read all of
#   it through ctr_hw_can.description, which adds the drive part (encoder_counts_per_rev,
#   gear_ratio, lead_screw_pitch_m, position_offset, following_error_window) and refuses
#   unknown keys;
# - teleop (parameter robot_description) refuses a model whose joint names (in this order)
#   or z / l_3 limits differ from these, and a max_velocity above a joint's velocity_max;
# - the seed-002 joint map's operating limits (ctr_models.joints.SEED002_OPERATING_LIMITS,
#   what the shipped Fourier model was fitted over) are the z and l_3 derived below
#   (ctr_models.joints.seed002_operating_limits; test_joints.py fails if they differ).
#
# Scaling: rotation counts/rad = encoder_counts_per_rev * gear_ratio / (2 pi); translation
# counts/m = encoder_counts_per_rev * gear_ratio / lead_screw_pitch_m. Assumed lab values (the
# seed gives none): 4096 counts/rev motor encoders, 19:1 gearheads on the rotations, direct
# drive on 2 mm lead screws.
#
# Limits (position_limits, boxes per joint; the coupled l_3 = tube3_translation -
# outer_translation >= 15 mm is teleop's IK's, through the joint map):
# - rotations +-1000 rad: no cable wrap, and a path around the robot's axis winds the
#   assembly one turn per lap; they guard against runaway, not against wrap (the model's
#   alpha_2 range is its own workspace choice, not a joint box: not here);
# - outer_translation (insertion z of tubes 1-2): [-0.05, 0.1] m, the operating range of z
#   (the circle needs the assembly 27 mm behind the reference, the square 47 mm ahead);
# - tube3_translation = z + l_3: its limits are outer_translation's plus the range of l_3,
#   [0.015, 0.08639] m: [-0.035, 0.18639] m. l_3's range is read back as the difference of
#   the two joints' lower limits and of their upper limits (so a new z range alone changes
#   l_3's: move tube3_translation's limits with it).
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
