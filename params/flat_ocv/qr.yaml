# DO-EKF noise covariances, written by dosoc train qr.
theta: [-9.791697182287551, -18.500114611366627, -11.997865838658633]
adaptive: false
q_at_soh_1:
- [5.591392058233528e-05, 0.0]
- [0.0, 9.23639100590886e-09]
r_at_soh_1: 6.157339096117026e-06
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
voltage_error_v: 0.0
innovation_noise_gain: 64.0
resolution_gate_v: 0.0
soc_std_calibration: {white_scale: 0.25, voltage_error_v: 0.0, innovation_weight: 0.5, capacity_error_rel: 0.0,
  innovation_window_s: 300.0}
fitted_on:
  dataset: csv
  train: [out/flat_ocv_fit/fit.csv.gz]
  val: [out/flat_ocv_fit/val.csv.gz]
cell_profile: params/flat_ocv/cell.yaml
grad: fd
init: grid
mid_starts: 2
mid_start_seed: 0
n_train: 27
n_val: 18
validation_rmse: 0.026313765284336776
training_rmse: 0.019232952155362765
theta0_validation_rmse: 0.0265913481934357
best_epoch: 16
epochs_run: 41
seconds: 148.64
innovation_noise_gain_validation_rmse: {'0': 0.02631376528433678, '4': 0.0261613267443683, '16': 0.026010726737300736,
  '64': 0.02587105725344662, '256': 0.02657695303883088}
soc_std_calibration_fit:
  n_records: 18
  target_coverage_2sigma: 0.95
  choice: sharpest
  before: {coverage_2sigma: 0.9797722796786427, nees: 0.5513656506019794, mean_soc_std: 0.02828569193630812,
    worst_record_coverage_2sigma: 0.8879753340184995}
  after: {coverage_2sigma: 0.9349427925072413, nees: 1.641099169340733, mean_soc_std: 0.017429323961256297,
    worst_record_coverage_2sigma: 0.8462603878116344}
dosoc_ros_version: 0.1.0
git_revision: 3d8b048265c6f2deaa872df16229b2b7fb2fec5e+dirty
created_utc: '2026-12-17T02:47:00+00:00'
command: dosoc train qr --train out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --cell params/flat_ocv/cell.yaml
  --init grid --mid-starts 2 --innovation-noise-gain auto -o params/flat_ocv/qr.yaml
