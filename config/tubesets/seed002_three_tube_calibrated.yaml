# Calibrated tube set: seed002_three_tube with 4 scale factors identified by
# ctr_models.calibration (nonlinear least squares, loss linear, on 300 tracked tip positions;
# mechanics model step 0.001 m). Generated file: do not edit by hand, run the command again.
# Nominal tube set: config/tubesets/seed002_three_tube.yaml (content hash e7fccde17e8405b5)
# Data: 300 configurations of config/tubesets/seed002_three_tube_simulated_truth.yaml simulated
#   (uniform in the joint map's limits, tracker noise 0.5 mm per axis, seed 0)
# Command: ctr-models calibrate --tubes config/tubesets/seed002_three_tube.yaml --simulate 300 --true-tubes config/tubesets/seed002_three_tube_simulated_truth.yaml --noise 0.5 --seed 0 --parameters tube1.precurvature,tube2.precurvature,tube3.precurvature,tube3.stiffness --step 0.001 --loss linear --output config/tubesets/seed002_three_tube_calibrated.yaml
# Identified scales (1 sigma standard errors from the residual and J^T J):
#   tube1.precurvature  1.06246 +- 0.00112
#   tube2.precurvature  1.06024 +- 0.00111
#   tube3.precurvature  0.95010 +- 0.00099
#   tube3.stiffness     1.11985 +- 0.00684
# Tip residual RMS (3-D): 2.502 mm with the nominal tubes, 0.871 mm calibrated;
# condition number of the Jacobian 10.5. Stiffness scales are EI and GJ together.
# Everything else (lengths, diameters, transmissions) is the nominal file's.
name: seed002_three_tube_calibrated
description: 'seed002_three_tube calibrated: tube1.precurvature x1.0625, tube2.precurvature x1.0602,
  tube3.precurvature x0.9501, tube3.stiffness x1.1199'
tubes:
- name: tube1
  bending_stiffness: 0.04614
  torsional_stiffness: 0.03469
  sections:
  - length: 0.001
    precurvature: [0.0, 0.0]
  - length: 0.15
    precurvature: [0.0, 4.619567968421701]
  outer_diameter: 0.002549
  inner_diameter: 0.00227
- name: tube2
  bending_stiffness: 0.04614
  torsional_stiffness: 0.03469
  sections:
  - length: 0.002
    precurvature: [0.0, 0.0]
  - length: 0.15
    precurvature: [0.0, 4.609903532330811]
  outer_diameter: 0.002252
  inner_diameter: 0.00178
- name: tube3
  bending_stiffness: 0.0147776101170609
  torsional_stiffness: 0.011110431186840977
  sections:
  - length: 0.003
    precurvature: [0.0, 0.0]
  - length: 0.15
    precurvature: [0.0, 0.0]
  - length: 0.08639
    precurvature: [0.0, 17.274635878616934]
  outer_diameter: 0.001758
  inner_diameter: 0.0015
