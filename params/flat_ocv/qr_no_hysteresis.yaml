# DO-EKF noise covariances, written by dosoc train qr.
theta: [-21.895138375779357, -20.09969420468343, -12.091250074669404]
adaptive: false
q_at_soh_1:
- [3.097863109116056e-10, 0.0]
- [0.0, 1.8655793201045523e-09]
r_at_soh_1: 5.608372010957227e-06
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
voltage_error_v: 0.0
innovation_noise_gain: 0.0
soc_std_calibration: {white_scale: 1.0, voltage_error_v: 0.01, innovation_weight: 0.0, capacity_error_rel: 0.04,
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
validation_rmse: 0.039893220829796995
training_rmse: 0.02824005472900973
theta0_validation_rmse: 0.044136726408610064
best_epoch: 4
epochs_run: 29
seconds: 304.56
innovation_noise_gain_validation_rmse: {'0': 0.039893220829797016, '4': 0.05936506049225346, '16': 0.06109986999402798,
  '64': 0.06378408050134261, '256': 0.07184048881710121}
soc_std_calibration_fit:
  n_records: 18
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.05693117105465744, nees: 2810.269713245942, mean_soc_std: 0.0011289467775138034}
  after: {coverage_2sigma: 0.9300506479905576, nees: 30.823245811743895, mean_soc_std: 0.046780565714730465}
dosoc_ros_version: 0.1.0
git_revision: d35d35cf25bce8e522bc7828cd4def3fd660b6fc+dirty
created_utc: '2026-12-16T12:19:20+00:00'
command: dosoc train qr --train out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --cell params/flat_ocv/cell_no_hysteresis.yaml
  --init grid --mid-starts 2 --innovation-noise-gain auto -o params/flat_ocv/qr_no_hysteresis.yaml
