"""Topic names, relative so a node's namespace moves a whole pipeline (``/ns/battery/...``).

``/diagnostics`` is absolute because diagnostic aggregators listen there; the status names
carry the node's fully qualified name, so pipelines in different namespaces stay apart.
"""

MEASUREMENT = "battery/measurement"
SOC_TRUTH = "battery/soc_truth"
CURRENT_COMMAND = "battery/current_command"
EKF_STATE = "battery/ekf/state"
EKF_OUTPUT = "battery/ekf/output"
STATE = "battery/state"
DIAGNOSTICS = "/diagnostics"
#: Per-cell SOC of a pack (companion of ``battery/state``, Float64MultiArray, one row per cell).
CELL_SOC = "battery/cell_soc"


def cell_measurement(cell: int) -> str:
    """Measurement topic of one cell in ``measurement_mode: cell_topics`` (cells counted from 0)."""
    return f"battery/cell_{cell}/measurement"
