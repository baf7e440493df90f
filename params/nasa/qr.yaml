# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-24.382305196962452, -9.685532815303864, -8.339620015057847]
adaptive: false
q_at_soh_1:
- [2.5757244284132332e-11, 0.0]
- [0.0, 6.217653903501608e-05]
r_at_soh_1: 0.00023886309007206338
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
soc_std_calibration: {white_scale: 1.0, voltage_error_v: 0.08, innovation_weight: 0.0, capacity_error_rel: 0.005,
  innovation_window_s: 300.0}
fitted_on:
  dataset: nasa
  cells: [B0005, B0006, B0007, B0018]
cell_profile: params/nasa/cell.yaml
grad: fd
init: grid
n_train: 508
n_val: 128
validation_rmse: 0.002362177359933772
training_rmse: 0.0025204723168934383
best_epoch: 13
epochs_run: 38
seconds: 11.61
dosoc_ros_version: 0.1.0
git_revision: cc516198080cd181626e5a6d0b5e89fc7ef11051+dirty
created_utc: '2026-12-13T11:53:56+00:00'
command: dosoc train qr --dataset nasa --cell params/nasa/cell.yaml --soc-bounds 0 1 --init grid -o params/nasa/qr.yaml
soc_std_calibration_fit:
  n_records: 128
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.6940841076068445, nees: 12.301721959052543, mean_soc_std: 0.000986727932349594}
  after: {coverage_2sigma: 0.9301181079613343, nees: 0.9944156602146018, mean_soc_std: 0.003110064934948098}
  records:
    dataset: nasa
    cells: [B0005, B0006, B0007, B0018]
  mid_starts: 0
  dosoc_ros_version: 0.1.0
  git_revision: 3da92ce74b4c0f685db13306072dc30abcd6e288+dirty
  created_utc: '2026-12-16T08:39:10+00:00'
  command: dosoc train calibrate --dataset nasa --cell params/nasa/cell.yaml --qr params/nasa/qr.yaml
    -o params/nasa/qr.yaml
