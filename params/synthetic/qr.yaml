# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-15.628122541820849, -7.7264501441292674, -3.524502131369428]
adaptive: false
q_at_soh_1:
- [1.632272326154478e-07, 0.0]
- [0.0, 0.000441006852482417]
r_at_soh_1: 0.02946647415087234
soc_bounds: [0.01, 0.99]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
soc_std_calibration: {white_scale: 0.015625, voltage_error_v: 0.04, innovation_weight: 4.0, capacity_error_rel: 0.04,
  innovation_window_s: 300.0}
fitted_on: {dataset: synthetic, seed: 447}
cell_profile: params/synthetic/cell.yaml
grad: fd
init: theta0
n_train: 96
n_val: 24
validation_rmse: 0.010908706607808627
training_rmse: 0.010781417887310964
best_epoch: 160
epochs_run: 160
seconds: 55.37
dosoc_ros_version: 0.1.0
git_revision: 2a416dde31b8fc3de5603543c290f04b118b5e69+dirty
created_utc: '2026-12-13T09:04:20+00:00'
command: dosoc train qr --dataset synthetic --cell params/synthetic/cell.yaml -o params/synthetic/qr.yaml
  --quiet
soc_std_calibration_fit:
  n_records: 24
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 1.0, nees: 0.2122967498612194, mean_soc_std: 0.026202760943580553}
  after: {coverage_2sigma: 0.9305092592592592, nees: 1.0587347459098033, mean_soc_std: 0.020043836564680433}
  records: {dataset: synthetic, seed: 447}
  mid_starts: 0
  dosoc_ros_version: 0.1.0
  git_revision: 3da92ce74b4c0f685db13306072dc30abcd6e288+dirty
  created_utc: '2026-12-16T08:38:55+00:00'
  command: dosoc train calibrate --dataset synthetic --cell params/synthetic/cell.yaml --qr params/synthetic/qr.yaml
    -o params/synthetic/qr.yaml
