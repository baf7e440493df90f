"""The nodes' per-message shortcuts give exactly what the long way gives.

The counters of a whole pack counted at once equal a count per cell (the NIS summed in cell
order, bit for bit), and the table the EKF node hands to the in-process residual stage is,
column for column, what a subscriber unpacks from the published ``battery/ekf/output``.
"""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from dosoc_ros.ros import messages
from dosoc_ros.ros.diagnostics import StreamCounters

pytestmark = pytest.mark.ros


def test_counting_every_cell_at_once_equals_counting_each():
    rng = np.random.default_rng(3)
    one, each = StreamCounters(), StreamCounters()
    for _ in range(20):
        accepted = rng.random(96) > 0.1
        nis = rng.exponential(size=96)
        nis[rng.integers(96)] = np.nan
        one.count_cells(accepted, "why", nis)
        for ok, v in zip(accepted, nis, strict=True):
            each.count(bool(ok), "why", float(v) if ok else None)
    assert one == each and one.nis_mean == each.nis_mean
    all_in = StreamCounters()
    all_in.count_cells(np.ones(3, dtype=bool), "unused")
    assert all_in.rejected == {} and all_in.accepted == 3 and all_in.period_values(1.0)["rejected"] == 0


def test_in_memory_columns_are_what_a_subscriber_unpacks():
    rng = np.random.default_rng(4)
    columns = {name: rng.normal(size=5) for name in messages.EKF_COLUMNS}
    columns["stamp_sec"] = np.full(5, 1_700_000_000)
    table = messages.table_array(columns, messages.EKF_COLUMNS)
    in_memory = messages.table_columns(table, messages.EKF_COLUMNS)
    wire = serialize_message(messages.array_msg(table, messages.EKF_COLUMNS))
    received = messages.ekf_output_from_msg(deserialize_message(wire, Float64MultiArray))
    assert list(in_memory) == list(received)
    for name in messages.EKF_COLUMNS:
        assert in_memory[name].dtype == received[name].dtype == np.float64
        assert in_memory[name].strides == received[name].strides
        assert np.array_equal(in_memory[name], received[name])
    assert serialize_message(messages.ekf_output_msg(columns)) == wire
