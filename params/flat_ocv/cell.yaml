# Written by: dosoc identify --train out/flat_ocv_fit/ocv-test.csv.gz out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --capacity-ah 2.5 --hysteresis --name flat-ocv-lfp -o params/flat_ocv/cell.yaml
# Revision: 3d8b048265c6f2deaa872df16229b2b7fb2fec5e  (2026-12-17T02:43:41+00:00)
# Fitted on: {'dataset': 'csv', 'train': ['out/flat_ocv_fit/ocv-test.csv.gz', 'out/flat_ocv_fit/fit.csv.gz'], 'val': ['out/flat_ocv_fit/val.csv.gz']}
# Voltage fit RMSE: 3.1 mV, RC time constant 28.7 s, temperature coefficient fitted, resistances Arrhenius with B 1000 K (E_a 8 kJ/mol, fitted)
# Validation voltage RMSE: 3.8 mV over 6 records
# SOH forecast: none (0 record(s) with a known rest and a discharge over 80 % of reference SOC, fewer than the 10 a fit needs); SOH prior 1.0 (no first records (every record's SOH was measured or given))
capacity_ah: 2.5
r0_ohm: 0.01018216244
r1_ohm: 0.005976945705
c1_farad: 4802.029877
temp_coeff_v_per_c: 2.580652228e-05
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [2.612758484, 2.9490471, 3.133274631, 3.206432236, 3.228542562, 3.24612268, 3.259963094, 3.270840462,
  3.279338361, 3.285871635, 3.29144832, 3.295629636, 3.29788766, 3.300387311, 3.307019302, 3.315561923,
  3.322737123, 3.33054767, 3.336060645, 3.338206067, 3.355007579, 3.403027465, 3.55470637]
k_r0_age: 0.0
k_r1_age: 0.3012518052
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
resistance_activation_k: 1000.0
soh_fade_per_record: 0.0
soh_recovery_per_log_rest: 0.0
soh_rest_ref_s: 14400.0
soh_prior: 1.0
hysteresis_v: 0.01223991957
hysteresis_rate: 54.77225575
fit_temperature_c: [18.43, 37.27]
name: flat-ocv-lfp
description: Identified from 10 records by dosoc identify (fit RMSE 3.1 mV).
