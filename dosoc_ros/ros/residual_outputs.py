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

    def health(self, soh: float, hottest_c: float, coldest_c: float) -> int:
        """OVERHEAT from the hottest cell, COLD from the coldest, DEAD from the lowest SOH."""
        if hottest_c > self.overheat_c:
            return BatteryState.POWER_SUPPLY_HEALTH_OVERHEAT
        if coldest_c < self.cold_c:
            return BatteryState.POWER_SUPPLY_HEALTH_COLD
        if soh < self.end_of_life_soh:
            return BatteryState.POWER_SUPPLY_HEALTH_DEAD
        return BatteryState.POWER_SUPPLY_HEALTH_GOOD


@dataclass(frozen=True)
class BatteryIdentity:
    """What battery/state says about the battery itself (the node's parameters)."""

    location: str = ""
    serial_number: str = ""
    technology: str = "LION"

    def apply(self, msg: BatteryState) -> None:
        msg.location = self.location
        msg.serial_number = self.serial_number
        msg.power_supply_technology = getattr(BatteryState, f"POWER_SUPPLY_TECHNOLOGY_{self.technology}")


def pack_cell(soc: np.ndarray, active: np.ndarray) -> int:
    """The cell whose SOC is the pack's: the lowest of the accepted cells (of all if none is)."""
    if len(soc) == 1:
        return 0
    idx = np.flatnonzero(active) if active.any() else np.arange(len(soc))
    return int(idx[np.argmin(soc[idx])])


def pack_soc_std(cols: dict[str, np.ndarray], soc: np.ndarray, active: np.ndarray) -> float:
    """Standard deviation of the pack SOC: the DO-EKF's of the pack cell (the residual has none)."""
    return float(cols["soc_std"][pack_cell(soc, active)])


def state_msg(
    cols: dict[str, np.ndarray],
    soc: np.ndarray,
    active: np.ndarray,
    limits: HealthLimits,
    frame_id: str,
    identity: BatteryIdentity | None = None,
    cell: int | None = None,
    msg: BatteryState | None = None,
) -> BatteryState:
    """``battery/state``: the lowest SOC of the accepted cells; per-cell values in cell_voltage[].

    ``cell``: that cell's index when the caller has it already (:func:`pack_cell`); ``msg``: the
    message to fill again (the node's own, :func:`~dosoc_ros.ros.messages.state_msg`) instead of
    a new one; every field is set, the cell arrays emptied for one cell."""
    cell = pack_cell(soc, active) if cell is None else cell
    hottest, coldest, voltage, soh = _pack_values(cols)
    msg = messages.state_msg(
        messages.stamp_from_columns(cols, cell),
        float(soc[cell]),
        float(cols["current_a"][cell]),
        voltage,
        hottest,
        float(cols["capacity_ah"][cell]),
        float(cols["design_capacity_ah"][cell]),
        limits.health(soh, hottest, coldest),
        frame_id=frame_id,
        msg=msg,
    )
    (identity or BatteryIdentity()).apply(msg)
    if len(soc) > 1:
        msg.cell_voltage = messages.float32_field(cols["voltage_v"])
        msg.cell_temperature = messages.float32_field(cols["temperature_c"])
    elif len(msg.cell_voltage) or len(msg.cell_temperature):  # a reused message of a pack before
        msg.cell_voltage, msg.cell_temperature = [], []
    return msg


def _pack_values(cols: dict[str, np.ndarray]) -> tuple[float, float, float, float]:
    """The hottest and coldest temperature, the string voltage and the lowest SOH of the cells;
    for one cell its own values, as the reductions give them (a sum starts from 0.0, which
    turns -0.0 into 0.0), without four numpy calls."""
    temperature, voltage, soh = cols["temperature_c"], cols["voltage_v"], cols["soh"]
    if len(temperature) == 1:
        t = float(temperature[0])
        return t, t, 0.0 + float(voltage[0]), float(soh[0])
    return (
        float(np.max(temperature)),
        float(np.min(temperature)),
        float(np.sum(voltage)),
        float(np.min(soh)),
    )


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
        "soc_std": cols["soc_std"],
    }
    return messages.table_msg(columns, messages.CELL_SOC_COLUMNS)
