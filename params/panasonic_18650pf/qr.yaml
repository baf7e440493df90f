# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-24.06993731673919, -11.93016327403428, -3.9300192632020527]
adaptive: false
q_at_soh_1:
- [3.520132764883987e-11, 0.0]
- [0.0, 6.58864217429336e-06]
r_at_soh_1: 0.01964329415667642
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 1.0
voltage_error_v: 0.0
innovation_noise_gain: 64.0
soc_std_calibration: {white_scale: 0.015625, voltage_error_v: 0.005, innovation_weight: 0.5, capacity_error_rel: 0.005,
  innovation_window_s: 300.0}
fitted_on:
  dataset: csv
  train: [out/panasonic_fit/train_Cycle_1.csv.gz, out/panasonic_fit/train_Cycle_2.csv.gz, out/panasonic_fit/train_Cycle_3.csv.gz,
    out/panasonic_fit/train_Cycle_4.csv.gz]
  val: [out/panasonic_fit/val_NN.csv.gz]
cell_profile: params/panasonic_18650pf/cell.yaml
grad: fd
init: grid
mid_starts: 1
mid_start_seed: 0
n_train: 40
n_val: 10
validation_rmse: 0.013025148905718941
training_rmse: 0.028050140721511223
theta0_validation_rmse: 0.03641161393977696
best_epoch: 3
epochs_run: 28
seconds: 325.29
innovation_noise_gain_validation_rmse: {'0': 0.01302514890571895, '4': 0.012414657562043348, '16': 0.010683600145060968,
  '64': 0.010238137762046134, '256': 0.01198086310302465}
soc_std_calibration_fit:
  n_records: 50
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.7975211129088212, nees: 8.85135440743143, mean_soc_std: 0.008352557316962706}
  after: {coverage_2sigma: 0.9307784135193131, nees: 10.521054666917303, mean_soc_std: 0.014423929805026577}
  records:
    dataset: csv
    train: [out/panasonic_fit/train_Cycle_1.csv.gz, out/panasonic_fit/train_Cycle_2.csv.gz, out/panasonic_fit/train_Cycle_3.csv.gz,
      out/panasonic_fit/train_Cycle_4.csv.gz]
    val: [out/panasonic_fit/val_NN.csv.gz]
  mid_starts: 1
  include_train: true
  dosoc_ros_version: 0.1.0
  git_revision: 3e646585509d1fafc6ce83082617f7e0368416b0+dirty
  created_utc: '2026-12-16T09:21:23+00:00'
  command: dosoc train calibrate --train out/panasonic_fit/train_Cycle_1.csv.gz out/panasonic_fit/train_Cycle_2.csv.gz
    out/panasonic_fit/train_Cycle_3.csv.gz out/panasonic_fit/train_Cycle_4.csv.gz --val out/panasonic_fit/val_NN.csv.gz
    --include-train --mid-starts 1 --cell params/panasonic_18650pf/cell.yaml --qr params/panasonic_18650pf/qr.yaml
    -o params/panasonic_18650pf/qr.yaml
dosoc_ros_version: 0.1.0
git_revision: 3e646585509d1fafc6ce83082617f7e0368416b0+dirty
created_utc: '2026-12-16T09:21:12+00:00'
command: dosoc train qr --train out/panasonic_fit/train_Cycle_1.csv.gz out/panasonic_fit/train_Cycle_2.csv.gz
  out/panasonic_fit/train_Cycle_3.csv.gz out/panasonic_fit/train_Cycle_4.csv.gz --val out/panasonic_fit/val_NN.csv.gz
  --cell params/panasonic_18650pf/cell.yaml --soc-bounds 0 1 --init grid --epochs 30 --mid-starts 1 --load-noise
  1.0 --innovation-noise-gain auto -o params/panasonic_18650pf/qr.yaml
