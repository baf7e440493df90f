# DO-EKF noise covariances, written by dosoc train qr.
theta: [-24.89758721238272, -9.151393969238578, -12.965075237103386]
adaptive: false
q_at_soh_1:
- [1.538562917892946e-11, 0.0]
- [0.0, 0.00010607183876148382]
r_at_soh_1: 2.3406655707264296e-06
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
validation_rmse: 0.0033092038594201775
training_rmse: 0.004056173235907693
best_epoch: 39
epochs_run: 64
seconds: 43.7
dosoc_ros_version: 0.1.0
git_revision: 7f6be28541e9387b572368e906d1755dde6883e1+dirty
created_utc: '2026-12-13T09:12:19+00:00'
command: dosoc train qr --dataset nasa --cell params/nasa/cell.yaml --soc-bounds 0 1 --init grid -o params/nasa/qr.yaml
