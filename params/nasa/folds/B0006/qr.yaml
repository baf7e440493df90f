# DO-EKF noise covariances, written by dosoc train qr.
theta: [-25.670881895397027, -14.018024599083267, -6.078493623168505]
adaptive: false
q_at_soh_1:
- [7.100315506048121e-12, 0.0]
- [0.0, 8.166750154865345e-07]
r_at_soh_1: 0.0022916261066548075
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
validation_rmse: 0.0021485689465573824
training_rmse: 0.002414403687106989
best_epoch: 79
epochs_run: 104
seconds: 17.57
dosoc_ros_version: 0.1.0
git_revision: db252ded12d8e1ae62d7b632c5e42c2e2b0e3d95+dirty
created_utc: '2026-12-13T11:27:19+00:00'
command: dosoc train qr --dataset nasa --test-cell B0006 --cell params/nasa/folds/B0006/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0006/qr.yaml
