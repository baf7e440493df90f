# DO-EKF noise covariances, written by dosoc train qr.
theta: [-25.93808464280218, -8.437852757007658, -9.826225740005892]
adaptive: false
q_at_soh_1:
- [5.435418253219231e-12, 0.0]
- [0.0, 0.00021651456087542608]
r_at_soh_1: 5.401624409803936e-05
soc_bounds: [0.0, 1.0]
p0: [0.001, 0.0001]
p0_known_soc: 1.0e-06
fitted_on:
  dataset: csv
  train: [out/panasonic_fit/train_full/Cycle_1.csv.gz, out/panasonic_fit/train_full/Cycle_2.csv.gz, out/panasonic_fit/train_full/Cycle_3.csv.gz,
    out/panasonic_fit/train_full/Cycle_4.csv.gz, out/panasonic_fit/train_mid/Cycle_1.csv.gz, out/panasonic_fit/train_mid/Cycle_2.csv.gz,
    out/panasonic_fit/train_mid/Cycle_3.csv.gz, out/panasonic_fit/train_mid/Cycle_4.csv.gz]
  val: [out/panasonic_fit/val_full/NN.csv.gz, out/panasonic_fit/val_mid/NN.csv.gz]
cell_profile: params/panasonic_18650pf/cell.yaml
grad: fd
init: grid
n_train: 40
n_val: 10
validation_rmse: 0.0249207772927552
training_rmse: 0.024627651996296056
theta0_validation_rmse: 0.0727691951742802
best_epoch: 78
epochs_run: 103
seconds: 461.58
dosoc_ros_version: 0.1.0
git_revision: ec6df3c5b554bb981dbafae2351bd481480f92ea+dirty
created_utc: '2026-12-16T06:47:04+00:00'
command: dosoc train qr --train out/panasonic_fit/train_full out/panasonic_fit/train_mid --val out/panasonic_fit/val_full
  out/panasonic_fit/val_mid --cell params/panasonic_18650pf/cell.yaml --soc-bounds 0 1 --init grid -o
  params/panasonic_18650pf/qr.yaml
