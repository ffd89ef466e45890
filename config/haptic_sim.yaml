# Simulated haptic master (ctr_control/haptic_sim): seed 002's square experiment.
haptic_sim:
  ros__parameters:
    rate_hz: 1000.0
    trajectory: square          # square | hold
    square_center: [0.0, 0.0, 0.210]   # m
    square_side: 0.040          # m
    speed: 0.016                # m/s
    direction: [0.0, 0.0, 1.0]
    frame_id: ctr_base
