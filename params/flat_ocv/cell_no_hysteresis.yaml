# Written by: dosoc identify --train out/flat_ocv_fit/ocv-test.csv.gz out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --capacity-ah 2.5 --name flat-ocv-lfp-no-hysteresis -o params/flat_ocv/cell_no_hysteresis.yaml
# Revision: d35d35cf25bce8e522bc7828cd4def3fd660b6fc+dirty  (2026-12-16T12:08:21+00:00)
# Fitted on: {'dataset': 'csv', 'train': ['out/flat_ocv_fit/ocv-test.csv.gz', 'out/flat_ocv_fit/fit.csv.gz'], 'val': ['out/flat_ocv_fit/val.csv.gz']}
# Voltage fit RMSE: 7.3 mV, RC time constant 60.7 s, temperature coefficient fitted
# Validation voltage RMSE: 7.4 mV over 6 records
# SOH forecast: none (0 record(s) with a known rest and a discharge over 80 % of reference SOC, fewer than the 10 a fit needs); SOH prior 1.0 (no first records (every record's SOH was measured or given))
capacity_ah: 2.5
r0_ohm: 0.0108309744
r1_ohm: 0.01012849286
c1_farad: 5992.621404
temp_coeff_v_per_c: 0.0002301994521
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [2.601257233, 2.945087078, 3.132640766, 3.207609086, 3.220724527, 3.248984174, 3.260527575, 3.271460032,
  3.27918345, 3.287153061, 3.290553521, 3.295199523, 3.295199523, 3.300195441, 3.307916645, 3.316864634,
  3.323139936, 3.334454269, 3.337794764, 3.33929399, 3.360599467, 3.404164113, 3.560314272]
k_r0_age: 0.07005989545
k_r1_age: 0.1585064148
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
name: flat-ocv-lfp-no-hysteresis
description: Identified from 10 records by dosoc identify (fit RMSE 7.3 mV).
