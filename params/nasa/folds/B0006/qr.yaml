# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-24.6000399948065, -13.679532824618022, -5.9849066600040235]
adaptive: false
q_at_soh_1:
- [2.0717549046273648e-11, 0.0]
- [0.0, 1.1456563833768466e-06]
r_at_soh_1: 0.0025164485928184446
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
soc_std_calibration: {white_scale: 4.0, voltage_error_v: 0.0, innovation_weight: 0.0, capacity_error_rel: 0.0025,
  innovation_window_s: 300.0}
fitted_on:
  dataset: nasa
  test_cell: B0006
  cells: [B0005, B0007, B0018]
cell_profile: params/nasa/folds/B0006/cell.yaml
grad: fd
init: grid
n_train: 374
n_val: 94
validation_rmse: 0.0021497151184307678
training_rmse: 0.0021324500169092936
best_epoch: 20
epochs_run: 45
seconds: 13.0
dosoc_ros_version: 0.1.0
git_revision: 9af78b3803349363ce9eb69546a063186e656340+dirty
created_utc: '2026-12-13T11:48:09+00:00'
command: dosoc train qr --dataset nasa --test-cell B0006 --cell params/nasa/folds/B0006/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0006/qr.yaml
soc_std_calibration_fit:
  n_records: 94
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.7006274835406613, nees: 11.238742960486482, mean_soc_std: 0.0009849173418998223}
  after: {coverage_2sigma: 0.9314801422078854, nees: 1.5140216503744641, mean_soc_std: 0.0024799539587229288}
  records:
    dataset: nasa
    test_cell: B0006
    cells: [B0005, B0007, B0018]
  mid_starts: 0
  dosoc_ros_version: 0.1.0
  git_revision: 3da92ce74b4c0f685db13306072dc30abcd6e288+dirty
  created_utc: '2026-12-16T08:39:04+00:00'
  command: dosoc train calibrate --dataset nasa --test-cell B0006 --cell params/nasa/folds/B0006/cell.yaml
    --qr params/nasa/folds/B0006/qr.yaml -o params/nasa/folds/B0006/qr.yaml
