# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.527295882379672, -9.549647169698465, -7.9566051635509725]
adaptive: false
q_at_soh_1:
- [2.2280798050244978e-11, 0.0]
- [0.0, 7.122638946243652e-05]
r_at_soh_1: 0.00035034044944790097
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
fitted_on:
  dataset: nasa
  test_cell: B0005
  cells: [B0006, B0007, B0018]
cell_profile: params/nasa/folds/B0005/cell.yaml
grad: fd
init: grid
n_train: 374
n_val: 94
validation_rmse: 0.002502248772912291
training_rmse: 0.0028040698579046984
best_epoch: 19
epochs_run: 44
seconds: 8.55
dosoc_ros_version: 0.1.0
git_revision: db252ded12d8e1ae62d7b632c5e42c2e2b0e3d95+dirty
created_utc: '2026-12-13T11:26:54+00:00'
command: dosoc train qr --dataset nasa --test-cell B0005 --cell params/nasa/folds/B0005/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0005/qr.yaml
