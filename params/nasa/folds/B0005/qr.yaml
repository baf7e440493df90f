# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-24.5898947111241, -9.494538089219438, -7.787699132188936]
adaptive: false
q_at_soh_1:
- [2.0928804268650472e-11, 0.0]
- [0.0, 7.526178244730387e-05]
r_at_soh_1: 0.0004148062010657528
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
soc_std_calibration: {white_scale: 4.0, voltage_error_v: 0.0, innovation_weight: 0.0, capacity_error_rel: 0.005,
  innovation_window_s: 300.0}
fitted_on:
  dataset: nasa
  test_cell: B0005
  cells: [B0006, B0007, B0018]
cell_profile: params/nasa/folds/B0005/cell.yaml
grad: fd
init: grid
n_train: 374
n_val: 94
validation_rmse: 0.002500608246719566
training_rmse: 0.002717067838224318
best_epoch: 22
epochs_run: 47
seconds: 10.79
dosoc_ros_version: 0.1.0
git_revision: 9af78b3803349363ce9eb69546a063186e656340+dirty
created_utc: '2026-12-13T11:45:46+00:00'
command: dosoc train qr --dataset nasa --test-cell B0005 --cell params/nasa/folds/B0005/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0005/qr.yaml
soc_std_calibration_fit:
  n_records: 94
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.6846450812213101, nees: 12.135476766035094, mean_soc_std: 0.0009944012432801716}
  after: {coverage_2sigma: 0.9460102222010286, nees: 0.7590126646323637, mean_soc_std: 0.0035842941914425914}
  records:
    dataset: nasa
    test_cell: B0005
    cells: [B0006, B0007, B0018]
  mid_starts: 0
  dosoc_ros_version: 0.1.0
  git_revision: 3da92ce74b4c0f685db13306072dc30abcd6e288+dirty
  created_utc: '2026-12-16T08:39:02+00:00'
  command: dosoc train calibrate --dataset nasa --test-cell B0005 --cell params/nasa/folds/B0005/cell.yaml
    --qr params/nasa/folds/B0005/qr.yaml -o params/nasa/folds/B0005/qr.yaml
