"""What the cell simulator publishes for one sample: measurement message(s) and the truth.

A single cell is one plain BatteryState; a pack is one message with ``cell_voltage[]`` /
``cell_temperature[]``, or one message per cell for ``measurement_mode: cell_topics``. The
truth is the lowest true cell SOC, because a series string is empty when its weakest cell is.
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import BatteryState

from dosoc_ros.data.simulation import SimSample
from dosoc_ros.ros import messages


def measurement_msgs(sample: SimSample, stamp_ns: int, frame_id: str, per_cell: bool) -> list[BatteryState]:
    """One message per cell when ``per_cell``, else one message for the cell or the pack."""
    if per_cell:
        return [
            messages.measurement_to_msg(stamp_ns, sample.current_a, v, t, frame_id, sample.full)
            for v, t in zip(sample.voltage_v, sample.temperature_c, strict=True)
        ]
    if sample.n_cells == 1:
        return [
            messages.measurement_to_msg(
                stamp_ns,
                sample.current_a,
                sample.voltage_v[0],
                sample.temperature_c[0],
                frame_id,
                sample.full,
            )
        ]
    return [
        messages.pack_measurement_to_msg(
            stamp_ns, sample.current_a, sample.voltage_v, sample.temperature_c, frame_id, sample.full
        )
    ]


def truth_msg(sample: SimSample, stamp_ns: int, design_capacity_ah: float, frame_id: str) -> BatteryState:
    """The true SOC (of a pack: its lowest cell), with the true cell voltages of a pack."""
    low = int(np.argmin(sample.soc_true))
    truth = messages.state_msg(
        messages.ns_to_stamp(stamp_ns),
        float(sample.soc_true[low]),
        sample.true_current_a,
        float(np.sum(sample.true_voltage_v)),
        float(np.max(sample.true_temperature_c)),
        float(sample.capacity_ah[low]),
        design_capacity_ah,
        frame_id=frame_id,
    )
    if sample.n_cells > 1:
        truth.cell_voltage = messages.float32_field(sample.true_voltage_v)
        truth.cell_temperature = messages.float32_field(sample.true_temperature_c)
    return truth
