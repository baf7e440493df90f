# Written by: dosoc identify --dataset nasa --test-cell B0005 --activation-k 0 --name nasa-lobo-B0005 -o params/nasa/folds/B0005/cell.yaml
# Revision: 01639abda6e84b28628a28af4027fd489983495f+dirty  (2026-12-17T04:44:01+00:00)
# Fitted on: {'dataset': 'nasa', 'test_cell': 'B0005', 'cells': ['B0006', 'B0007', 'B0018']}
# Voltage fit RMSE: 27.9 mV, RC time constant 447.2 s, temperature coefficient not identifiable (fixed to 0), resistances constant with temperature within the fitted 22.46 to 42.33 degC, Arrhenius with B 3000 K beyond
# Validation voltage RMSE: 38.2 mV over 94 records
# SOH prior 0.9455; SOH forecast: fade -0.532 % per record, recovery 1.681 % per ln(rest / 4 h); record capacity error RMS 1.31 % -> 0.82 % over 371 records
# Note: capacity: given 2.000 Ah, the data deliver 1.891 Ah (median of 3 first record(s), -5.4 %); the profile uses capacity_ah 2.000 Ah and SOH prior 0.9455, so a cell's first record counts 1.891 Ah; --capacity-ah 1.891 takes the data's
capacity_ah: 2.0
r0_ohm: 0.08422211698
r1_ohm: 0.1294061599
c1_farad: 3455.891093
temp_coeff_v_per_c: 0.0
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [3.411187108, 3.525635072, 3.697307017, 3.824121093, 3.876724879, 3.910287009, 3.935133173, 3.955887349,
  3.974338455, 3.991988184, 4.010219374, 4.029935544, 4.051299309, 4.074012829, 4.097302743, 4.12040178,
  4.141213564, 4.159353485, 4.175996043, 4.175996043, 4.175996043, 4.178082573, 4.199680672]
k_r0_age: 1.676345863
k_r1_age: 1.22706058
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
extrapolation_activation_k: 3000.0
soh_fade_per_record: -0.005320604905
soh_recovery_per_log_rest: 0.01681476596
soh_rest_ref_s: 14400.0
soh_prior: 0.9455261477
fit_temperature_c: [22.46, 42.33]
name: nasa-lobo-B0005
description: Identified from 374 records by dosoc identify (fit RMSE 27.9 mV).
