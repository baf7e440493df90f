# Written by: dosoc identify --dataset nasa --test-cell B0006 --activation-k 0 --name nasa-lobo-B0006 -o params/nasa/folds/B0006/cell.yaml
# Revision: 01639abda6e84b28628a28af4027fd489983495f+dirty  (2026-12-17T04:44:07+00:00)
# Fitted on: {'dataset': 'nasa', 'test_cell': 'B0006', 'cells': ['B0005', 'B0007', 'B0018']}
# Voltage fit RMSE: 12.4 mV, RC time constant 2000.0 s, temperature coefficient not identifiable (fixed to 0), resistances constant with temperature within the fitted 22.46 to 42.33 degC, Arrhenius with B 3000 K beyond
# Validation voltage RMSE: 18.9 mV over 94 records
# SOH prior 0.9282; SOH forecast: fade -0.443 % per record, recovery 1.359 % per ln(rest / 4 h); record capacity error RMS 1.06 % -> 0.66 % over 371 records
# Note: capacity: given 2.000 Ah, the data deliver 1.856 Ah (median of 3 first record(s), -7.2 %); the profile uses capacity_ah 2.000 Ah and SOH prior 0.9282, so a cell's first record counts 1.856 Ah; --capacity-ah 1.856 takes the data's
# Warning: RC time constant 2000 s is at the edge of the searched range: the records do not show the relaxation; add HPPC pulses (current steps with rests after them)
capacity_ah: 2.0
r0_ohm: 0.09057530617
r1_ohm: 0.0352425031
c1_farad: 56749.65805
temp_coeff_v_per_c: 0.0
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [3.345396, 3.345396, 3.520295224, 3.653230764, 3.70313825, 3.732413666, 3.752608115, 3.768724505,
  3.782574269, 3.7957116, 3.809679578, 3.825604272, 3.844063379, 3.86516042, 3.888771541, 3.914930246,
  3.9429013, 3.973632194, 4.012940449, 4.046912342, 4.089181264, 4.138549807, 4.198645765]
k_r0_age: 0.4923273869
k_r1_age: 10.03865387
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
extrapolation_activation_k: 3000.0
soh_fade_per_record: -0.004433913781
soh_recovery_per_log_rest: 0.01359377489
soh_rest_ref_s: 14400.0
soh_prior: 0.9282437104
fit_temperature_c: [22.46, 42.33]
name: nasa-lobo-B0006
description: Identified from 374 records by dosoc identify (fit RMSE 12.4 mV).
