# DO-EKF noise covariances, written by dosoc train qr.
theta: [-12.036316718781311, -7.944609807561656, -13.140300869174894]
adaptive: false
q_at_soh_1:
- [5.925077927070929e-06, 0.0]
- [0.0, 0.00035456821393271067]
r_at_soh_1: 1.964444854848564e-06
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
fitted_on:
  dataset: nasa
  test_cell: B0007
  cells: [B0005, B0006, B0018]
cell_profile: params/nasa/folds/B0007/cell.yaml
grad: fd
init: grid
n_train: 374
n_val: 94
validation_rmse: 0.003402320964388704
training_rmse: 0.004235078338770368
best_epoch: 38
epochs_run: 63
seconds: 27.49
dosoc_ros_version: 0.1.0
git_revision: 7f6be28541e9387b572368e906d1755dde6883e1+dirty
created_utc: '2026-12-13T09:12:39+00:00'
command: dosoc train qr --dataset nasa --test-cell B0007 --cell params/nasa/folds/B0007/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0007/qr.yaml
