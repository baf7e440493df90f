# Written by: dosoc identify --dataset nasa --test-cell B0018 --activation-k 0 --name nasa-lobo-B0018 -o params/nasa/folds/B0018/cell.yaml
# Revision: 01639abda6e84b28628a28af4027fd489983495f+dirty  (2026-12-17T04:44:21+00:00)
# Fitted on: {'dataset': 'nasa', 'test_cell': 'B0018', 'cells': ['B0005', 'B0006', 'B0007']}
# Voltage fit RMSE: 28.5 mV, RC time constant 574.0 s, temperature coefficient not identifiable (fixed to 0), resistances constant with temperature within the fitted 22.97 to 42.33 degC, Arrhenius with B 3000 K beyond
# Validation voltage RMSE: 38.5 mV over 102 records
# SOH prior 0.9455; SOH forecast: fade -0.455 % per record, recovery 1.350 % per ln(rest / 4 h); record capacity error RMS 1.12 % -> 0.79 % over 399 records
# Note: capacity: given 2.000 Ah, the data deliver 1.891 Ah (median of 3 first record(s), -5.4 %); the profile uses capacity_ah 2.000 Ah and SOH prior 0.9455, so a cell's first record counts 1.891 Ah; --capacity-ah 1.891 takes the data's
capacity_ah: 2.0
r0_ohm: 0.07835978676
r1_ohm: 0.1387463662
c1_farad: 4137.257449
temp_coeff_v_per_c: 0.0
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [3.41706502, 3.531984842, 3.704364575, 3.835047715, 3.889230839, 3.922660642, 3.946777814, 3.966394582,
  3.983305097, 3.99895789, 4.014738342, 4.031555408, 4.049613098, 4.068619783, 4.087892636, 4.106755602,
  4.123610073, 4.137901755, 4.153478652, 4.153478652, 4.153478652, 4.164348786, 4.198382172]
k_r0_age: 1.835427099
k_r1_age: 1.226864712
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
extrapolation_activation_k: 3000.0
soh_fade_per_record: -0.00455076008
soh_recovery_per_log_rest: 0.01349609548
soh_rest_ref_s: 14400.0
soh_prior: 0.9455261477
fit_temperature_c: [22.97, 42.33]
name: nasa-lobo-B0018
description: Identified from 402 records by dosoc identify (fit RMSE 28.5 mV).
