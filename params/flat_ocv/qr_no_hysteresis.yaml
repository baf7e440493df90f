# DO-EKF noise covariances, written by dosoc train qr.
theta: [-19.98991073820351, -19.976321093493308, -12.116948404750525]
adaptive: false
q_at_soh_1:
- [2.0820544003520584e-09, 0.0]
- [0.0, 2.110541909063473e-09]
r_at_soh_1: 5.466082349779558e-06
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
voltage_error_v: 0.0
innovation_noise_gain: 0.0
resolution_gate_v: 0.0
soc_std_calibration: {white_scale: 0.015625, voltage_error_v: 0.005, innovation_weight: 2.0, capacity_error_rel: 0.0,
  innovation_window_s: 300.0}
fitted_on:
  dataset: csv
  train: [out/flat_ocv_fit/fit.csv.gz]
  val: [out/flat_ocv_fit/val.csv.gz]
cell_profile: params/flat_ocv/cell_no_hysteresis.yaml
grad: fd
init: grid
mid_starts: 2
mid_start_seed: 0
n_train: 27
n_val: 18
validation_rmse: 0.032536130091278974
training_rmse: 0.028331760940917005
theta0_validation_rmse: 0.04259877728909413
best_epoch: 23
epochs_run: 48
seconds: 172.43
innovation_noise_gain_validation_rmse: {'0': 0.032536130091278974, '4': 0.04231940239422125, '16': 0.05094135291812083,
  '64': 0.05858489713431166, '256': 0.06923290795721895}
soc_std_calibration_fit:
  n_records: 18
  target_coverage_2sigma: 0.95
  choice: sharpest
  before: {coverage_2sigma: 0.0758729967618805, nees: 645.2334506238332, mean_soc_std: 0.0014246587974691741,
    worst_record_coverage_2sigma: 0.005960945529290853}
  after: {coverage_2sigma: 0.9306831355009706, nees: 1264.7903537221343, mean_soc_std: 0.034413301753459184,
    worst_record_coverage_2sigma: 0.6848899012908124}
dosoc_ros_version: 0.1.0
git_revision: 3d8b048265c6f2deaa872df16229b2b7fb2fec5e+dirty
created_utc: '2026-12-17T02:50:08+00:00'
command: dosoc train qr --train out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --cell params/flat_ocv/cell_no_hysteresis.yaml
  --init grid --mid-starts 2 --innovation-noise-gain auto -o params/flat_ocv/qr_no_hysteresis.yaml
