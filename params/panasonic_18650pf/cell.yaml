# Written by: dosoc identify --train out/panasonic_fit/train_Cycle_1.csv.gz out/panasonic_fit/train_Cycle_2.csv.gz out/panasonic_fit/train_Cycle_3.csv.gz out/panasonic_fit/train_Cycle_4.csv.gz --val out/panasonic_fit/val_NN.csv.gz --capacity-ah 2.9 --by-temperature drive --name panasonic-18650pf -o params/panasonic_18650pf/cell.yaml
# Revision: 01639abda6e84b28628a28af4027fd489983495f+dirty  (2026-12-17T04:44:39+00:00)
# Fitted on: {'dataset': 'csv', 'train': ['out/panasonic_fit/train_Cycle_1.csv.gz', 'out/panasonic_fit/train_Cycle_2.csv.gz', 'out/panasonic_fit/train_Cycle_3.csv.gz', 'out/panasonic_fit/train_Cycle_4.csv.gz'], 'val': ['out/panasonic_fit/val_NN.csv.gz']}
#  -14.99 degC: R0 102.2 mOhm, R1 68.6 mOhm, RC time constant 13.6 s, OCV 3.389-3.877 V, fit RMSE 73.8 mV
#   -6.25 degC: R0 79.7 mOhm, R1 55.7 mOhm, RC time constant 22.4 s, OCV 3.388-4.015 V, fit RMSE 39.6 mV
#    2.83 degC: R0 59.9 mOhm, R1 47.9 mOhm, RC time constant 13.6 s, OCV 1.992-4.103 V, fit RMSE 79.8 mV
#   12.06 degC: R0 41.0 mOhm, R1 35.7 mOhm, RC time constant 36.8 s, OCV 3.253-4.120 V, fit RMSE 27.5 mV
#   26.49 degC: R0 32.2 mOhm, R1 26.4 mOhm, RC time constant 28.7 s, OCV 2.767-4.163 V, fit RMSE 30.6 mV
# Resistances: the tables within the fitted -20.4 to 30.02 degC, Arrhenius with B 3000 K beyond
# Validation voltage RMSE: 46.3 mV
# Warning: voltage fit RMSE 54.7 mV (84.6 mV at 5 degC) is above 40 mV: the one-RC model does not explain these records; add an OCV test (a C/20 discharge, or rests of an hour at SOC steps) and HPPC pulses (current steps with rests after them), or fit one profile per temperature
# Warning: validation voltage RMSE 46.3 mV against 54.7 mV on training: the profile fits the validation files no better than 40 mV either; add training records like them (their temperatures and loads)
# Warning: at -14.99 degC: the OCV is flat over 10 segments between 5 % and 95 % SOC (the fit wanted it to fall with SOC): the records do not pin the OCV down; add an OCV test (a C/20 discharge, or rests of an hour at SOC steps)
# Warning: at -6.25 degC: the OCV is flat over 6 segments between 5 % and 95 % SOC (the fit wanted it to fall with SOC): the records do not pin the OCV down; add an OCV test (a C/20 discharge, or rests of an hour at SOC steps)
capacity_ah: 2.9
r0_ohm: 0.03222667928
r1_ohm: 0.02635984128
c1_farad: 1088.833258
temp_coeff_v_per_c: 0.0
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [2.767374772, 2.925261336, 3.162091182, 3.279920315, 3.370990493, 3.438127137, 3.499123064, 3.533426569,
  3.569505826, 3.599277681, 3.633156518, 3.666607726, 3.708305471, 3.758943324, 3.807995425, 3.852477918,
  3.89850087, 3.943582324, 4.000519382, 4.05967706, 4.103683772, 4.135809505, 4.162852318]
k_r0_age: 0.0
k_r1_age: 0.0
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
extrapolation_activation_k: 3000.0
soh_fade_per_record: 0.0
soh_recovery_per_log_rest: 0.0
soh_rest_ref_s: 14400.0
soh_prior: 1.0
table_temperature_c: [-14.99, -6.25, 2.83, 12.06, 26.49]
r0_ohm_at_t: [0.1021634156, 0.07965544193, 0.05993916199, 0.04099013894, 0.03222667928]
r1_ohm_at_t: [0.06863871153, 0.05568930404, 0.04789089857, 0.03574341635, 0.02635984128]
c1_farad_at_t: [197.7322677, 401.5255741, 283.395979, 1030.688131, 1088.833258]
ocv_v_at_t:
- [3.388989067, 3.388989067, 3.388989067, 3.388989067, 3.388989067, 3.388989067, 3.388989067, 3.388989067,
  3.388989067, 3.388989067, 3.388989067, 3.448410427, 3.551285516, 3.570802706, 3.634316222, 3.701314022,
  3.768562782, 3.768562782, 3.810255131, 3.84586486, 3.84586486, 3.84586486, 3.876673577]
- [3.388319552, 3.388319552, 3.388319552, 3.388319552, 3.388319552, 3.388319552, 3.388319552, 3.388319552,
  3.388319552, 3.434579984, 3.51224854, 3.560876328, 3.620074466, 3.669615184, 3.715542669, 3.763471297,
  3.824905344, 3.851711108, 3.884588542, 3.929506352, 3.95047627, 3.950921266, 4.014649304]
- [1.991712819, 2.125515275, 2.326218959, 2.660725098, 2.995231238, 3.317819999, 3.388797134, 3.456844977,
  3.50480045, 3.545775971, 3.587596641, 3.626162614, 3.674951944, 3.722837877, 3.775359271, 3.816715114,
  3.86983838, 3.91249025, 3.944042946, 3.995695302, 4.031726352, 4.050737757, 4.10318705]
- [3.252874525, 3.252874525, 3.252874525, 3.252874525, 3.252874525, 3.375066756, 3.459178082, 3.510897963,
  3.551587036, 3.580637498, 3.612871557, 3.649136457, 3.688872855, 3.741331513, 3.786803792, 3.838252612,
  3.886585312, 3.927223452, 3.981051377, 4.038060149, 4.081618358, 4.105464121, 4.120425012]
- [2.767374772, 2.925261336, 3.162091182, 3.279920315, 3.370990493, 3.438127137, 3.499123064, 3.533426569,
  3.569505826, 3.599277681, 3.633156518, 3.666607726, 3.708305471, 3.758943324, 3.807995425, 3.852477918,
  3.89850087, 3.943582324, 4.000519382, 4.05967706, 4.103683772, 4.135809505, 4.162852318]
fit_temperature_c: [-20.4, 30.02]
name: panasonic-18650pf
description: Identified per temperature (-14.99, -6.25, 2.83, 12.06, 26.49 degC) from 20 records by dosoc
  identify.
