# DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.
theta: [-24.0, -20.0, -4.0]
adaptive: false
q_at_soh_1:
- [3.775134544279098e-11, 0.0]
- [0.0, 2.061153622438558e-09]
r_at_soh_1: 0.01831563888873418
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-08
p0_unrested_soc: 0.04
load_noise_rel: 1.0
voltage_error_v: 0.0
innovation_noise_gain: 16.0
resolution_gate_v: 0.002
soc_std_calibration: {white_scale: 1.0, voltage_error_v: 0.04, innovation_weight: 4.0, capacity_error_rel: 0.0,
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
validation_rmse: 0.012843008609878423
training_rmse: 0.02756483287473228
theta0_validation_rmse: 0.036540386340850946
best_epoch: 1
epochs_run: 26
seconds: 208.33
innovation_noise_gain_validation_rmse: {'0': 0.01284300860987842, '4': 0.012057353235589667, '16': 0.010400501416501798,
  '64': 0.010465761980169673, '256': 0.012626996406592686}
soc_std_calibration_fit:
  n_records: 50
  target_coverage_2sigma: 0.95
  choice: worst-record
  before: {coverage_2sigma: 0.7474624817761487, nees: 13.830876814366798, mean_soc_std: 0.003903670020877592,
    worst_record_coverage_2sigma: 0.0}
  after: {coverage_2sigma: 0.9698440540710825, nees: 0.6738674347089316, mean_soc_std: 0.045213795930322584,
    worst_record_coverage_2sigma: 0.3752969121140142}
  records:
    dataset: csv
    train: [out/panasonic_fit/train_Cycle_1.csv.gz, out/panasonic_fit/train_Cycle_2.csv.gz, out/panasonic_fit/train_Cycle_3.csv.gz,
      out/panasonic_fit/train_Cycle_4.csv.gz]
    val: [out/panasonic_fit/val_NN.csv.gz]
  mid_starts: 1
  include_train: true
  dosoc_ros_version: 0.1.0
  git_revision: 44cd6b893f314ec41a641711d84016f57ea15834+dirty
  created_utc: '2026-12-16T20:07:20+00:00'
  command: dosoc train calibrate --train out/panasonic_fit/train_Cycle_1.csv.gz out/panasonic_fit/train_Cycle_2.csv.gz
    out/panasonic_fit/train_Cycle_3.csv.gz out/panasonic_fit/train_Cycle_4.csv.gz --val out/panasonic_fit/val_NN.csv.gz
    --include-train --mid-starts 1 --choose worst-record --cell params/panasonic_18650pf/cell.yaml --qr
    params/panasonic_18650pf/qr.yaml -o /tmp/pana/qr_worst.yaml
dosoc_ros_version: 0.1.0
git_revision: 456bb9f52c29ca2e2badce49dc41454f948bd879+dirty
created_utc: '2026-12-16T18:59:57+00:00'
command: dosoc train qr --train out/panasonic_fit/train_Cycle_1.csv.gz out/panasonic_fit/train_Cycle_2.csv.gz
  out/panasonic_fit/train_Cycle_3.csv.gz out/panasonic_fit/train_Cycle_4.csv.gz --val out/panasonic_fit/val_NN.csv.gz
  --cell params/panasonic_18650pf/cell.yaml --soc-bounds 0 1 --init grid --epochs 30 --mid-starts 1 --load-noise
  1.0 --innovation-noise-gain auto --p0-known-soc 1e-8 --resolution-gate-v 0.002 -o /tmp/pana/qr.yaml
