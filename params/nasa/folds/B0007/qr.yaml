# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.972984088948827, -15.043073550592073, -7.035727020875879]
adaptive: false
q_at_soh_1:
- [1.4268253394554598e-11, 0.0]
- [0.0, 2.930057655165452e-07]
r_at_soh_1: 0.0008798782424862167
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
validation_rmse: 0.002587047449968938
training_rmse: 0.0026893976183611098
best_epoch: 38
epochs_run: 63
seconds: 11.86
dosoc_ros_version: 0.1.0
git_revision: 229d691fbed55633af32ace6fdcca68a79f0d381+dirty
created_utc: '2026-12-13T11:27:40+00:00'
command: dosoc train qr --dataset nasa --test-cell B0007 --cell params/nasa/folds/B0007/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0007/qr.yaml
