# Overlay of can_motor_driver.yaml (give it after that file): the translation limits of the
# revised seed-002 robot's operating workspace (ctr_models.joints.SEED002_OPERATING_LIMITS:
# insertion z in [-0.05, 0.1] m, l_3 in [15, 86.39] mm). Seed 002's circle needs the assembly
# up to 27 mm behind the reference, below can_motor_driver.yaml's 0. `ctr-experiment stack`
# uses it. (The shipped file and ctr_hw_can.config.seed002_joints still stop at 0: the joint
# limits are being consolidated into one robot description, issue 13.)
can_motor_driver:
  ros__parameters:
    position_min: [-1000.0, -1000.0, -1000.0, -0.05, -0.035]
    position_max: [1000.0, 1000.0, 1000.0, 0.1, 0.18639]
