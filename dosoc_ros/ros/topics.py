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
