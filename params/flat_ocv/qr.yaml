# DO-EKF noise covariances, written by dosoc train qr.
theta: [-19.212040426152157, -20.934883785177387, -9.865386859312835]
adaptive: false
q_at_soh_1:
- [4.532281299222033e-09, 0.0]
- [0.0, 8.092738230074837e-10]
r_at_soh_1: 5.194179156702805e-05
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
p0_unrested_soc: 0.04
load_noise_rel: 0.0
voltage_error_v: 0.0
innovation_noise_gain: 0.0
soc_std_calibration: {white_scale: 4.0, voltage_error_v: 0.0, innovation_weight: 1.0, capacity_error_rel: 0.0,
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
validation_rmse: 0.03382110242372646
training_rmse: 0.0214994922620396
theta0_validation_rmse: 0.037474680724591425
best_epoch: 32
epochs_run: 57
seconds: 307.69
innovation_noise_gain_validation_rmse: {'0': 0.03382110242372644, '4': 0.03787391797078063, '16': 0.040911092651930284,
  '64': 0.044840367620462826, '256': 0.05209090384261187}
soc_std_calibration_fit:
  n_records: 18
  target_coverage_2sigma: 0.95
  before: {coverage_2sigma: 0.3351688751285373, nees: 110.90336835400089, mean_soc_std: 0.004894778178421776}
  after: {coverage_2sigma: 0.9362295208505501, nees: 2.6999116365286455, mean_soc_std: 0.02574492091595991}
dosoc_ros_version: 0.1.0
git_revision: d35d35cf25bce8e522bc7828cd4def3fd660b6fc+dirty
created_utc: '2026-12-16T12:13:53+00:00'
command: dosoc train qr --train out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --cell params/flat_ocv/cell.yaml
  --init grid --mid-starts 2 --innovation-noise-gain auto -o params/flat_ocv/qr.yaml
