# Written by: dosoc identify --train out/flat_ocv_fit/ocv-test.csv.gz out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --capacity-ah 2.5 --hysteresis --name flat-ocv-lfp -o params/flat_ocv/cell.yaml
# Revision: d35d35cf25bce8e522bc7828cd4def3fd660b6fc+dirty  (2026-12-16T12:07:58+00:00)
# Fitted on: {'dataset': 'csv', 'train': ['out/flat_ocv_fit/ocv-test.csv.gz', 'out/flat_ocv_fit/fit.csv.gz'], 'val': ['out/flat_ocv_fit/val.csv.gz']}
# Voltage fit RMSE: 3.4 mV, RC time constant 28.7 s, temperature coefficient fitted
# Validation voltage RMSE: 5.6 mV over 6 records
# SOH forecast: none (0 record(s) with a known rest and a discharge over 80 % of reference SOC, fewer than the 10 a fit needs); SOH prior 1.0 (no first records (every record's SOH was measured or given))
capacity_ah: 2.5
r0_ohm: 0.009859881706
r1_ohm: 0.005607392906
c1_farad: 5118.505574
temp_coeff_v_per_c: 0.0001659615147
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [2.612811255, 2.94904444, 3.133250254, 3.206397876, 3.228286953, 3.246302791, 3.259887035, 3.27070975,
  3.27926839, 3.285880444, 3.291182175, 3.295951812, 3.297522446, 3.300161748, 3.306538322, 3.315455683,
  3.322687158, 3.33013574, 3.335914758, 3.338281309, 3.355628671, 3.402893785, 3.55462618]
k_r0_age: 0.1162231623
k_r1_age: 0.8107132725
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
soh_fade_per_record: 0.0
soh_recovery_per_log_rest: 0.0
soh_rest_ref_s: 14400.0
soh_prior: 1.0
hysteresis_v: 0.01233497826
hysteresis_rate: 54.77225575
name: flat-ocv-lfp
description: Identified from 10 records by dosoc identify (fit RMSE 3.4 mV).
