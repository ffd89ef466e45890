# Adaptive model estimator (ctr_control/adaptive_estimator): seed 002's 240 Hz RLS.
adaptive_estimator:
  ros__parameters:
    model_file: models/seed002_fourier_q2.json   # relative: config/
    sigma: 0.1                  # M_0 = sigma I (seed 002)
    forgetting_factor: 1.0      # kappa (seed 002)
    innovation_gate: 0.01       # m; skip samples predicted worse than 10 mm
    trace_limit: 0.0            # 0: library default
    publish_rate_hz: 240.0
    adapt: true
    max_joint_age_s: 0.01
    frame_id: ctr_base
