# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.6000399948065, -13.679532824618022, -5.9849066600040235]
adaptive: false
q_at_soh_1:
- [2.0717549046273648e-11, 0.0]
- [0.0, 1.1456563833768466e-06]
r_at_soh_1: 0.0025164485928184446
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
validation_rmse: 0.0021497151184307678
training_rmse: 0.0021324500169092936
best_epoch: 20
epochs_run: 45
seconds: 13.0
dosoc_ros_version: 0.1.0
git_revision: 9af78b3803349363ce9eb69546a063186e656340+dirty
created_utc: '2026-12-13T11:48:09+00:00'
command: dosoc train qr --dataset nasa --test-cell B0006 --cell params/nasa/folds/B0006/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0006/qr.yaml
