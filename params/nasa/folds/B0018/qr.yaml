# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-24.49883005757352, -9.58239500933554, -8.322937149191889]
adaptive: false
q_at_soh_1:
- [2.292415271252941e-11, 0.0]
- [0.0, 6.893165790576744e-05]
r_at_soh_1: 0.00024288143653382465
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
soc_std_calibration: {white_scale: 1.0, voltage_error_v: 0.0, innovation_weight: 0.0, capacity_error_rel: 0.005,
  innovation_window_s: 300.0}
fitted_on:
  dataset: nasa
  test_cell: B0018
  cells: [B0005, B0006, B0007]
cell_profile: params/nasa/folds/B0018/cell.yaml
grad: fd
init: grid
n_train: 402
n_val: 102
validation_rmse: 0.00210704059997399
training_rmse: 0.0024507553574842408
best_epoch: 17
epochs_run: 42
seconds: 11.01
dosoc_ros_version: 0.1.0
git_revision: 9af78b3803349363ce9eb69546a063186e656340+dirty
created_utc: '2026-12-13T11:48:31+00:00'
command: dosoc train qr --dataset nasa --test-cell B0018 --cell params/nasa/folds/B0018/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0018/qr.yaml
soc_std_calibration_fit:
  n_records: 102
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.7228518474738266, nees: 11.132750557064064, mean_soc_std: 0.0009881199652129883}
  after: {coverage_2sigma: 0.9318820999747033, nees: 0.9368641668330647, mean_soc_std: 0.003071300628805296}
  records:
    dataset: nasa
    test_cell: B0018
    cells: [B0005, B0006, B0007]
  mid_starts: 0
  dosoc_ros_version: 0.1.0
  git_revision: 3da92ce74b4c0f685db13306072dc30abcd6e288+dirty
  created_utc: '2026-12-16T08:39:08+00:00'
  command: dosoc train calibrate --dataset nasa --test-cell B0018 --cell params/nasa/folds/B0018/cell.yaml
    --qr params/nasa/folds/B0018/qr.yaml -o params/nasa/folds/B0018/qr.yaml
