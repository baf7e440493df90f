# Written by: dosoc identify --dataset nasa --activation-k 0 --name nasa-18650 -o params/nasa/cell.yaml
# Revision: 01639abda6e84b28628a28af4027fd489983495f+dirty  (2026-12-17T04:44:31+00:00)
# Fitted on: {'dataset': 'nasa', 'cells': ['B0005', 'B0006', 'B0007', 'B0018']}
# Voltage fit RMSE: 27.2 mV, RC time constant 574.0 s, temperature coefficient not identifiable (fixed to 0), resistances constant with temperature within the fitted 22.46 to 42.33 degC, Arrhenius with B 3000 K beyond
# Validation voltage RMSE: 37.5 mV over 128 records
# SOH prior 0.9369; SOH forecast: fade -0.498 % per record, recovery 1.542 % per ln(rest / 4 h); record capacity error RMS 1.20 % -> 0.78 % over 504 records
# Note: capacity: given 2.000 Ah, the data deliver 1.874 Ah (median of 4 first record(s), -6.3 %); the profile uses capacity_ah 2.000 Ah and SOH prior 0.9369, so a cell's first record counts 1.874 Ah; --capacity-ah 1.874 takes the data's
capacity_ah: 2.0
r0_ohm: 0.07863486809
r1_ohm: 0.1347349575
c1_farad: 4260.43432
temp_coeff_v_per_c: 0.0
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [3.409617595, 3.525080631, 3.698275186, 3.828028673, 3.881300949, 3.914324013, 3.938230843, 3.957750655,
  3.974656911, 3.990408527, 4.006362118, 4.023385046, 4.041652482, 4.060873128, 4.080364089, 4.099446439,
  4.116508368, 4.130791081, 4.147296975, 4.147296975, 4.147296975, 4.159912713, 4.195849756]
k_r0_age: 1.638334759
k_r1_age: 1.295496579
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
extrapolation_activation_k: 3000.0
soh_fade_per_record: -0.00497987908
soh_recovery_per_log_rest: 0.01541577208
soh_rest_ref_s: 14400.0
soh_prior: 0.936884929
fit_temperature_c: [22.46, 42.33]
name: nasa-18650
description: Identified from 508 records by dosoc identify (fit RMSE 27.2 mV).
