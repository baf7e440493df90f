# Written by: dosoc identify --dataset nasa -o params/nasa/cell.yaml --name nasa-18650
# Revision: unknown  (2026-12-13T08:27:00+00:00)
# Fitted on: {'dataset': 'nasa', 'cells': ['B0005', 'B0006', 'B0007', 'B0018']}
# Voltage fit RMSE: 27.3 mV, RC time constant 574.0 s, temperature coefficient not identifiable (fixed to 0)
capacity_ah: 2.0
r0_ohm: 0.0783548706
r1_ohm: 0.1324532508
c1_farad: 4333.826715
temp_coeff_v_per_c: 0.0
t_ref_c: 25.0
ocv_soc: [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75,
  0.8, 0.85, 0.9, 0.95, 0.98, 1.0]
ocv_v: [3.265737051, 3.517328019, 3.69264802, 3.821448431, 3.874981326, 3.907973371, 3.931928116, 3.951488429,
  3.968451248, 3.984273753, 4.000318316, 4.017457599, 4.035873949, 4.055285464, 4.075021884, 4.094418011,
  4.111889112, 4.126672471, 4.143933218, 4.145150097, 4.145150097, 4.159499226, 4.195803288]
k_r0_age: 1.66481299
k_r1_age: 1.277720356
k_c1_age: 0.0
k_q_age: 1.0
k_r0_low_t: 0.0
k_r0_high_t: 0.0
k_r1_low_t: 0.0
k_r1_high_t: 0.0
k_q_low_t: 0.0
name: nasa-18650
description: Identified from 508 records by dosoc identify (fit RMSE 27.3 mV).
