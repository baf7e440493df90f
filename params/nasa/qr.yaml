# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.382305196962452, -9.685532815303864, -8.339620015057847]
adaptive: false
q_at_soh_1:
- [2.5757244284132332e-11, 0.0]
- [0.0, 6.217653903501608e-05]
r_at_soh_1: 0.00023886309007206338
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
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
