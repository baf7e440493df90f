"""When a sample says its cell is full: the rest after a completed charge, before the load starts.

A BMS knows when its charger terminated (CC-CV cut-off) and reports
``BatteryState.POWER_SUPPLY_STATUS_FULL`` until the cell is loaded again. The EKF node
starts a record whose first sample reports FULL at the upper SOC bound with a known SOC
(small variance), as the offline pipeline starts a record whose ``soc0`` is 1. This module
holds the rule the sources use to decide which samples report FULL, free of ROS.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.nasa import FULL_SOC

#: Below this magnitude the current counts as idle (neither charging nor discharging), A.
IDLE_CURRENT_A = 0.02


def full_rest_mask(current_a: np.ndarray, soc0: float | None) -> np.ndarray:
    """True on the leading idle samples of a record that starts full (``soc0`` = 1).

    Those are the rest samples after the charge, before the discharge current starts; every
    other sample (and every sample of a record whose start is not known full) is False.
    """
    current_a = np.asarray(current_a, dtype=np.float64)
    mask = np.zeros(current_a.shape, dtype=bool)
    if soc0 is None or soc0 < FULL_SOC:
        return mask
    loaded = np.abs(current_a) > IDLE_CURRENT_A
    first_loaded = int(np.argmax(loaded)) if loaded.any() else len(current_a)
    mask[:first_loaded] = True
    return mask


def full_start_mask(current_a: np.ndarray, soc0: float | None) -> np.ndarray:
    """:func:`full_rest_mask`, or for a record known full whose load starts at once (no rest
    before it, as the Panasonic drive cycles) its first sample alone, so it still says FULL."""
    mask = full_rest_mask(current_a, soc0)
    if soc0 is not None and soc0 >= FULL_SOC and len(mask) and not mask.any():
        mask[0] = True
    return mask
