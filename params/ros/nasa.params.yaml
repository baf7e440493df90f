# Node parameters for the NASA PCoE pipeline (ROS params-file format).
# Sections are keyed /**/<node> so they reach the node in any namespace (-r __ns:=/pack2).
#   ros2 run dosoc_ros ekf_node --ros-args --params-file params/ros/nasa.params.yaml
# Relative file paths resolve in the working directory first, then in the package share.
/**/cell_sim_node:
  ros__parameters:
    source: nasa
    nasa_cell: B0005
    first_cycle: 1
    last_cycle: 0            # 0: up to the last cycle
    rate_factor: 1000.0      # NASA samples are ~19 s apart: about 53 samples/s, a cycle in ~4 s
    timer_rate_hz: 50.0
    max_burst: 20
    record_gap_s: 3600.0     # rest between cycles, in the stamps (longer than reinit_gap_s)
    frame_id: battery
    wait_for_subscribers: 0
    diagnostics_period_s: 1.0

/**/ekf_node:
  ros__parameters:
    cell_file: params/nasa/cell.yaml
    qr_file: params/nasa/qr.yaml
    n_cells: 1
    reinit_gap_s: 600.0      # a longer stamp gap starts a new record (new cycle, causal SOH)
    soh: 0.0                 # 0: causal SOH from the previous record's discharged Ah
    voltage_margin_v: 1.75   # NASA cycles run down to 1.74 V under load; the OCV table starts at 3.41 V
    current_max_abs_a: 10.0
    measurement_qos: reliable
    state_file: ""
    state_save_period_s: 1.0
    diagnostics_period_s: 1.0
    nis_warn: 25.0
    frame_id: ""

/**/residual_node:
  ros__parameters:
    model_file: params/nasa/residual.pt
    end_of_life_soh: 0.7
    overheat_c: 60.0
    cold_c: -20.0
    diagnostics_period_s: 1.0
    frame_id: battery
