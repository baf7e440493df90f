# DO-EKF noise covariances, written by dosoc train qr.
theta: [-15.628122541820849, -7.7264501441292674, -3.524502131369428]
adaptive: false
q_at_soh_1:
- [1.632272326154478e-07, 0.0]
- [0.0, 0.000441006852482417]
r_at_soh_1: 0.02946647415087234
soc_bounds: [0.01, 0.99]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
fitted_on: {dataset: synthetic, seed: 447}
cell_profile: params/synthetic/cell.yaml
grad: fd
init: theta0
n_train: 96
n_val: 24
validation_rmse: 0.010908706607808627
training_rmse: 0.010781417887310964
best_epoch: 160
epochs_run: 160
seconds: 55.37
dosoc_ros_version: 0.1.0
git_revision: 2a416dde31b8fc3de5603543c290f04b118b5e69+dirty
created_utc: '2026-12-13T09:04:20+00:00'
command: dosoc train qr --dataset synthetic --cell params/synthetic/cell.yaml -o params/synthetic/qr.yaml
  --quiet
