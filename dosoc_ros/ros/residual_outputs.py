"""What the residual node publishes for one EKF output: the pack state and every cell's SOC.

``battery/state`` is the pack view, the lowest corrected SOC of the cells the EKF accepted
(a series string is empty when its weakest cell is), with health from SOH and temperature;
``battery/cell_soc`` is the labelled per-cell table (:data:`~dosoc_ros.ros.messages.CELL_SOC_COLUMNS`)
with the same stamp, because BatteryState has no per-cell SOC.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.ros import messages


@dataclass(frozen=True)
class HealthLimits:
    """``power_supply_health`` limits: OVERHEAT, COLD, then DEAD below the end-of-life SOH."""

    overheat_c: float
    cold_c: float
    end_of_life_soh: float

    def health(self, soh: float, temperature_c: float) -> int:
        if temperature_c > self.overheat_c:
            return BatteryState.POWER_SUPPLY_HEALTH_OVERHEAT
        if temperature_c < self.cold_c:
            return BatteryState.POWER_SUPPLY_HEALTH_COLD
        if soh < self.end_of_life_soh:
            return BatteryState.POWER_SUPPLY_HEALTH_DEAD
        return BatteryState.POWER_SUPPLY_HEALTH_GOOD


def state_msg(
    cols: dict[str, np.ndarray], soc: np.ndarray, active: np.ndarray, limits: HealthLimits, frame_id: str
) -> BatteryState:
    """``battery/state``: the lowest SOC of the accepted cells; per-cell values in cell_voltage[]."""
    idx = np.flatnonzero(active) if active.any() else np.arange(len(soc))
    cell = int(idx[np.argmin(soc[idx])])
    hottest = float(np.max(cols["temperature_c"]))
    msg = messages.state_msg(
        messages.stamp_from_columns(cols, cell),
        float(soc[cell]),
        float(cols["current_a"][cell]),
        float(np.sum(cols["voltage_v"])),
        hottest,
        float(cols["capacity_ah"][cell]),
        float(cols["design_capacity_ah"][cell]),
        limits.health(float(np.min(cols["soh"])), hottest),
        frame_id=frame_id,
    )
    if len(soc) > 1:
        msg.cell_voltage = [float(v) for v in cols["voltage_v"]]
        msg.cell_temperature = [float(t) for t in cols["temperature_c"]]
    return msg


def cell_soc_msg(
    cols: dict[str, np.ndarray], soc: np.ndarray, correction: np.ndarray, full: np.ndarray
) -> Float64MultiArray:
    """``battery/cell_soc``: every cell's SOC and what it is made of, stamped like ``battery/state``."""
    columns = {
        "stamp_sec": cols["stamp_sec"],
        "stamp_nanosec": cols["stamp_nanosec"],
        "record_index": cols["record_index"],
        "accepted": cols["accepted"],
        "soc": soc,
        "soc_ekf": cols["soc"],
        "correction": correction,
        "window_full": full.astype(np.float64),
        "soh": cols["soh"],
        "capacity_ah": cols["capacity_ah"],
    }
    return messages.table_msg(columns, messages.CELL_SOC_COLUMNS)
