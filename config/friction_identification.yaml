# The rotation drives' friction, identified through the stack (ctr_control/friction_identification):
# turn the whole tube set back and forth at `speeds` (the tubes' torques stay constant under a
# rigid turn about z, so what changes with the speed is friction), regress each drive's effort
# on (1, sign v, v), save friction_file for shape_estimator. In bringup_shape_estimator.yaml;
# call /friction_identification/identify with teleop's master disengaged (it takes joint goals).
friction_identification:
  ros__parameters:
    robot_description: robot/seed002.yaml
    start_joints: [0.0, 3.141592653589793, 0.0, 0.0, 0.02]   # the registration configuration
    speeds: [0.2, 0.5, 1.0]        # rad/s, within teleop's max_velocity (1.5)
    sweep_deg: 120.0
    settle_s: 0.5
    arrival_tolerance: [0.005, 0.005, 0.005, 0.0002, 0.0002]   # rad, m
    move_timeout_s: 30.0
    goal_rate_hz: 200.0
    joint_goal_topic: teleop/joint_goal
    min_speed: 0.05                # rad/s: slower samples left out (static friction unknown)
    min_samples: 50
    friction_file: ~/.ros/ctr_drive_friction.yaml
    reload_service: shape_estimator/reload_friction
