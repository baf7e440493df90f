# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.73903259422853, -9.137798048477979, -6.894393107485259]
adaptive: false
q_at_soh_1:
- [1.8029125286479575e-11, 0.0]
- [0.0, 0.00010752383129739506]
r_at_soh_1: 0.001013451844272963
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
validation_rmse: 0.002979822300613093
training_rmse: 0.0037128911655752157
best_epoch: 47
epochs_run: 72
seconds: 37.63
dosoc_ros_version: 0.1.0
git_revision: 7f6be28541e9387b572368e906d1755dde6883e1+dirty
created_utc: '2026-12-13T09:14:05+00:00'
command: dosoc train qr --dataset nasa --test-cell B0018 --cell params/nasa/folds/B0018/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0018/qr.yaml
