# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.49898750970354, -9.620097443952137, -8.419875870138638]
adaptive: false
q_at_soh_1:
- [2.2920543539999363e-11, 0.0]
- [0.0, 6.638114889641646e-05]
r_at_soh_1: 0.0002204420145686144
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
fitted_on:
  dataset: nasa
  test_cell: B0018
  cells: [B0005, B0006, B0007]
cell_profile: params/nasa/folds/B0018/cell.yaml
grad: fd
init: grid
n_train: 402
n_val: 102
validation_rmse: 0.002108985482356707
training_rmse: 0.002535315991523115
best_epoch: 17
epochs_run: 42
seconds: 9.6
dosoc_ros_version: 0.1.0
git_revision: 229d691fbed55633af32ace6fdcca68a79f0d381+dirty
created_utc: '2026-12-13T11:27:57+00:00'
command: dosoc train qr --dataset nasa --test-cell B0018 --cell params/nasa/folds/B0018/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0018/qr.yaml
