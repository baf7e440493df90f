# Node parameters for the synthetic benchmark cell, simulated live (ROS params-file format).
# Sections are keyed /**/<node> so they reach the node in any namespace (-r __ns:=/pack2).
# The simulator steps the true cell; the EKF is given the deliberately wrong estimator cell.
/**/cell_sim_node:
  ros__parameters:
    source: synthetic
    cell_file: params/synthetic/cell_reference.yaml
    current_source: drive_cycle   # or csv (current_file) or command (battery/current_command)
    current_file: ""
    sample_period_s: 1.0
    rate_factor: 10.0
    timer_rate_hz: 50.0
    soc0: 0.9
    soh: 0.9
    ambient_c: 25.0
    soc_floor: 0.05
    record_gap_s: 3600.0
    seed: 447
    voltage_noise_v: 0.002
    current_noise_a: 0.010
    temperature_noise_c: 0.2
    voltage_bias_max_v: 0.003
    current_bias_max_a: 0.020
    temperature_bias_max_c: 0.5
    frame_id: battery

/**/ekf_node:
  ros__parameters:
    cell_file: params/synthetic/cell.yaml
    qr_file: params/synthetic/qr.yaml
    reinit_gap_s: 600.0
    soh: 0.9                 # partial discharges: the causal rule does not apply, SOH is given
    voltage_margin_v: 1.0
    current_max_abs_a: 20.0

/**/residual_node:
  ros__parameters:
    model_file: params/synthetic/residual.pt
