# Written by: dosoc identify --train out/flat_ocv_fit/ocv-test.csv.gz out/flat_ocv_fit/fit.csv.gz --val out/flat_ocv_fit/val.csv.gz --capacity-ah 2.5 --name flat-ocv-lfp-no-hysteresis -o params/flat_ocv/cell_no_hysteresis.yaml
# Revision: 3d8b048265c6f2deaa872df16229b2b7fb2fec5e+dirty  (2026-12-17T02:44:18+00:00)
# Fitted on: {'dataset': 'csv', 'train': ['out/flat_ocv_fit/ocv-test.csv.gz', 'out/flat_ocv_fit/fit.csv.gz'], 'val': ['out/flat_ocv_fit/val.csv.gz']}
# Voltage fit RMSE: 7.1 mV, RC time constant 60.7 s, temperature coefficient fitted, resistances Arrhenius with B 1000 K (E_a 8 kJ/mol, fitted)
# Validation voltage RMSE: 6.0 mV over 6 records
# SOH forecast: none (0 record(s) with a known rest and a discharge over 80 % of reference SOC, fewer than the 10 a fit needs); SOH prior 1.0 (no first records (every record's SOH was measured or given))
capacity_ah: 2.5
r0_ohm: 0.01114094795
r1_ohm: 0.010422633
c1_farad: 5823.501903
temp_coeff_v_per_c: 4.153502953e-05
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [2.601306224, 2.945131797, 3.132681543, 3.207640712, 3.2210925, 3.248734348, 3.26059603, 3.271652795,
  3.279175381, 3.287208151, 3.290696622, 3.29528764, 3.29528764, 3.300601333, 3.308407618, 3.317082633,
  3.323238332, 3.335049513, 3.337941572, 3.339062509, 3.359607693, 3.404353721, 3.560363303]
k_r0_age: 0.0
k_r1_age: 0.0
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
fit_temperature_c: [18.43, 37.27]
name: flat-ocv-lfp-no-hysteresis
description: Identified from 10 records by dosoc identify (fit RMSE 7.1 mV).
