# Written by: dosoc identify --dataset nasa --test-cell B0007 --activation-k 0 --name nasa-lobo-B0007 -o params/nasa/folds/B0007/cell.yaml
# Revision: 01639abda6e84b28628a28af4027fd489983495f+dirty  (2026-12-17T04:44:14+00:00)
# Fitted on: {'dataset': 'nasa', 'test_cell': 'B0007', 'cells': ['B0005', 'B0006', 'B0018']}
# Voltage fit RMSE: 29.6 mV, RC time constant 736.8 s, temperature coefficient not identifiable (fixed to 0), resistances constant with temperature within the fitted 22.46 to 42.01 degC, Arrhenius with B 3000 K beyond
# Validation voltage RMSE: 40.7 mV over 94 records
# SOH prior 0.9282; SOH forecast: fade -0.563 % per record, recovery 1.769 % per ln(rest / 4 h); record capacity error RMS 1.32 % -> 0.78 % over 371 records
# Note: capacity: given 2.000 Ah, the data deliver 1.856 Ah (median of 3 first record(s), -7.2 %); the profile uses capacity_ah 2.000 Ah and SOH prior 0.9282, so a cell's first record counts 1.856 Ah; --capacity-ah 1.856 takes the data's
# Warning: validation voltage RMSE 40.7 mV against 29.6 mV on training: the profile fits the validation files no better than 40 mV either; add training records like them (their temperatures and loads)
capacity_ah: 2.0
r0_ohm: 0.07897371792
r1_ohm: 0.0904401212
c1_farad: 8146.896421
temp_coeff_v_per_c: 0.0
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [3.447128, 3.447128, 3.610174752, 3.738315623, 3.791046577, 3.824137181, 3.847869538, 3.867076999,
  3.883570311, 3.898912735, 3.914514977, 3.931268937, 3.949412361, 3.968879099, 3.989286291, 4.010372477,
  4.031019375, 4.050956991, 4.075802962, 4.090702306, 4.10653862, 4.137889897, 4.190597702]
k_r0_age: 1.468477554
k_r1_age: 2.341834148
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
extrapolation_activation_k: 3000.0
soh_fade_per_record: -0.005632395949
soh_recovery_per_log_rest: 0.01768531046
soh_rest_ref_s: 14400.0
soh_prior: 0.9282437104
fit_temperature_c: [22.46, 42.01]
name: nasa-lobo-B0007
description: Identified from 374 records by dosoc identify (fit RMSE 29.6 mV).
