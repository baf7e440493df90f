# Written by: dosoc identify --train out/panasonic_fit/train_full --val out/panasonic_fit/val_full --capacity-ah 2.9 --name panasonic-18650pf -o params/panasonic_18650pf/cell.yaml
# Revision: 5d37cffc6c092bdd920e754caa23d7dac408e9dd+dirty  (2026-12-16T06:38:52+00:00)
# Fitted on: {'dataset': 'csv', 'train': ['out/panasonic_fit/train_full/Cycle_1.csv.gz', 'out/panasonic_fit/train_full/Cycle_2.csv.gz', 'out/panasonic_fit/train_full/Cycle_3.csv.gz', 'out/panasonic_fit/train_full/Cycle_4.csv.gz'], 'val': ['out/panasonic_fit/val_full/NN.csv.gz']}
# Voltage fit RMSE: 95.3 mV, RC time constant 36.8 s, temperature coefficient fitted
# Validation voltage RMSE: 88.1 mV over 5 records
# SOH forecast: none (0 record(s) with a known rest and a discharge over 80 % of reference SOC, fewer than the 10 a fit needs); SOH prior 1.0 (no first records (every record's SOH was measured or given))
# Warning: voltage fit RMSE 95.3 mV (worst at -15 degC) is above 40 mV: the one-RC model does not explain these records; add an OCV test (a C/20 discharge, or rests of an hour at SOC steps) and HPPC pulses (current steps with rests after them), or fit one profile per temperature
# Warning: validation voltage RMSE 88.1 mV against 95.3 mV on training: the profile does not carry over to the validation files; add training records like them (their temperatures and loads)
# Warning: temperature coefficient +7.84 mV/degC is outside the +-2 mV/degC a cell has: it stands for a resistance that changes with temperature, which the fit does not model, or for SOC or load confounded with temperature in these records; add records at more temperatures, each over the same SOC range, or fit one profile per temperature
capacity_ah: 2.9
r0_ohm: 0.0534323702
r1_ohm: 0.05461903969
c1_farad: 674.4958387
temp_coeff_v_per_c: 0.007838253855
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [2.92070205, 2.995063506, 3.10660569, 3.10660569, 3.314584844, 3.48210387, 3.549695282, 3.611669639,
  3.626242669, 3.670799769, 3.688115392, 3.744265287, 3.790113846, 3.851270753, 3.902979858, 3.947516775,
  3.976637595, 4.027429478, 4.084368025, 4.125312694, 4.169700092, 4.183761815, 4.236481709]
k_r0_age: 0.0
k_r1_age: 0.0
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
name: panasonic-18650pf
description: Identified from 20 records by dosoc identify (fit RMSE 95.3 mV).
