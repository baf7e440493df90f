# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.848798627028433, -9.17085510827588, -12.954267346221064]
adaptive: false
q_at_soh_1:
- [1.61548851322785e-11, 0.0]
- [0.0, 0.00010402751689653473]
r_at_soh_1: 2.366100429809894e-06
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
validation_rmse: 0.0035027781304880928
training_rmse: 0.004329619916049828
best_epoch: 37
epochs_run: 62
seconds: 48.2
dosoc_ros_version: 0.1.0
git_revision: c5fbe8082453e5a43d3fa62d61a7ec88d6161938+dirty
created_utc: '2026-12-13T09:09:52+00:00'
command: dosoc train qr --dataset nasa --test-cell B0005 --cell params/nasa/folds/B0005/cell.yaml --soc-bounds
  0 1 --init grid -o params/nasa/folds/B0005/qr.yaml
