# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-24.882914465305632, -13.648931613431184, -6.423603192681603]
adaptive: false
q_at_soh_1:
- [1.5613042936800985e-11, 0.0]
- [0.0, 1.1812567859549596e-06]
r_at_soh_1: 0.001622798432295432
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
soc_std_calibration: {white_scale: 4.0, voltage_error_v: 0.0, innovation_weight: 0.0, capacity_error_rel: 0.005,
  innovation_window_s: 300.0}
fitted_on:
  dataset: nasa
  test_cell: B0007
  cells: [B0005, B0006, B0018]
cell_profile: params/nasa/folds/B0007/cell.yaml
grad: fd
init: grid
n_train: 374
n_val: 94
validation_rmse: 0.002592904719547051
training_rmse: 0.0025789831536997963
best_epoch: 47
epochs_run: 72
seconds: 14.95
dosoc_ros_version: 0.1.0
git_revision: 9af78b3803349363ce9eb69546a063186e656340+dirty
created_utc: '2026-12-13T11:45:50+00:00'
command: dosoc train qr --dataset nasa --test-cell B0007 --cell params/nasa/folds/B0007/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0007/qr.yaml
soc_std_calibration_fit:
  n_records: 94
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.6852792250720116, nees: 13.557054410321184, mean_soc_std: 0.0009798776738797713}
  after: {coverage_2sigma: 0.9408173158263959, nees: 0.8405301379609578, mean_soc_std: 0.0035651946870994076}
  records:
    dataset: nasa
    test_cell: B0007
    cells: [B0005, B0006, B0018]
  mid_starts: 0
  dosoc_ros_version: 0.1.0
  git_revision: 3da92ce74b4c0f685db13306072dc30abcd6e288+dirty
  created_utc: '2026-12-16T08:39:06+00:00'
  command: dosoc train calibrate --dataset nasa --test-cell B0007 --cell params/nasa/folds/B0007/cell.yaml
    --qr params/nasa/folds/B0007/qr.yaml -o params/nasa/folds/B0007/qr.yaml
