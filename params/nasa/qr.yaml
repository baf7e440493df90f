# DO-EKF noise covariances, written by dosoc train qr.
theta: [-15.151787666056078, -10.615485702472824, -6.9096526979427715]
adaptive: false
q_at_soh_1:
- [2.628223085355603e-07, 0.0]
- [0.0, 2.453313997278201e-05]
r_at_soh_1: 0.0009981043800007473
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
fitted_on:
  dataset: nasa
  cells: [B0005, B0006, B0007, B0018]
cell_profile: params/nasa/cell.yaml
n_train: 508
n_val: 128
validation_rmse: 0.011082781950056493
training_rmse: 0.0076556129880895685
best_epoch: 160
epochs_run: 160
seconds: 37.08
dosoc_ros_version: 0.1.0
git_revision: unknown
created_utc: '2026-12-13T08:27:42+00:00'
command: dosoc train qr --dataset nasa --cell params/nasa/cell.yaml --soc-bounds 0 1 -o params/nasa/qr.yaml
