# DO-EKF noise covariances, written by dosoc train qr.
theta: [-15.733311437678896, -13.419317675154346, -3.657088510444464]
adaptive: false
q_at_soh_1:
- [1.469297232399241e-07, 0.0]
- [0.0, 1.4861559438422983e-06]
r_at_soh_1: 0.025807541838638443
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
fitted_on:
  dataset: nasa
  test_cell: B0006
  cells: [B0005, B0007, B0018]
cell_profile: params/nasa/folds/B0006/cell.yaml
grad: fd
init: grid
n_train: 374
n_val: 94
validation_rmse: 0.0031529946281545315
training_rmse: 0.003195164198653155
best_epoch: 23
epochs_run: 48
seconds: 22.27
dosoc_ros_version: 0.1.0
git_revision: 7f6be28541e9387b572368e906d1755dde6883e1+dirty
created_utc: '2026-12-13T09:11:07+00:00'
command: dosoc train qr --dataset nasa --test-cell B0006 --cell params/nasa/folds/B0006/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0006/qr.yaml
