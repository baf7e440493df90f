"""The nodes' per-message shortcuts give exactly what the long way gives.

The counters of a whole pack counted at once equal a count per cell (the NIS summed in cell
order, bit for bit), and the table the EKF node hands to the in-process residual stage is,
column for column, what a subscriber unpacks from the published ``battery/ekf/output``. The
table filled column by column (numbers broadcast) is ``np.column_stack``'s; a one-cell
measurement reads as a one-cell pack message does; a reused ``battery/state`` message
serialises as a fresh one; and a measurement callback takes the messages queued behind its
own, in order, at most :data:`~dosoc_ros.ros.wait_set.TAKE_LIMIT` of them.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from node_helpers import overrides, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.ros import messages, qos, residual_outputs, topics, wait_set
from dosoc_ros.ros.diagnostics import StreamCounters
from dosoc_ros.ros.ekf_node import EkfNode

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


def on_the_wire(msg: Float64MultiArray) -> Float64MultiArray:
    """What a subscriber receives of ``msg``: compared as messages, since the serialised bytes
    hold the CDR alignment padding, which the serialiser leaves as it finds it in memory."""
    return deserialize_message(serialize_message(msg), Float64MultiArray)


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
    assert on_the_wire(messages.ekf_output_msg(columns)) == deserialize_message(wire, Float64MultiArray)


def test_a_table_filled_column_by_column_is_column_stack():
    rng = np.random.default_rng(5)
    columns = {name: rng.normal(size=4) for name in messages.EKF_COLUMNS}
    columns.update(
        stamp_sec=1_700_000_123, record_index=np.arange(4), accepted=np.array([1, 0, 1, 1] * 1) > 0
    )
    full = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), (4,)) for k, v in columns.items()}
    expected = np.column_stack([full[name] for name in messages.EKF_COLUMNS])
    table = messages.table_array(columns, messages.EKF_COLUMNS, 4)
    assert table.dtype == np.float64 and table.flags.c_contiguous and np.array_equal(table, expected)
    assert np.array_equal(messages.table_array(full, messages.EKF_COLUMNS), expected)


def test_a_one_cell_measurement_reads_as_a_one_cell_pack():
    one = messages.measurement_to_msg(1_700_000_000_123_456_789, 2.5, 3.7, 21.5, full=True)
    pack = messages.pack_measurement_to_msg(1_700_000_000_123_456_789, 2.5, [3.7], [21.5], full=True)
    one, pack = (deserialize_message(serialize_message(m), BatteryState) for m in (one, pack))  # float32
    a, b = messages.measurement_from_msg(one), messages.measurement_from_msg(pack)
    assert a.stamp_ns == b.stamp_ns and a.n_cells == b.n_cells == 1
    for name in ("current_a", "voltage_v", "temperature_c", "full"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape == (1,) and np.array_equal(x, y), name
    assert (a.pack_voltage_v, a.pack_temperature_c) == (b.pack_voltage_v, b.pack_temperature_c)


def state_columns(n: int, k: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(k)
    cols = {name: rng.uniform(0.1, 0.9, size=n) for name in messages.EKF_COLUMNS}
    cols.update(stamp_sec=np.full(n, 1000.0 + k), stamp_nanosec=np.full(n, 7.0), voltage_v=3.6 + cols["soc"])
    return cols


def test_a_reused_state_message_serialises_as_a_fresh_one():
    limits = residual_outputs.HealthLimits(60.0, -20.0, 0.7)
    identity = residual_outputs.BatteryIdentity("bay 2", "SN-1")
    reused = BatteryState()
    for k, n in enumerate((1, 3, 3, 1, 2, 1)):  # one cell after a pack empties the cell arrays
        cols = state_columns(n, k)
        soc, active = cols["soc"], np.arange(n) != 1
        args = (cols, soc, active, limits, "battery", identity)
        fresh = residual_outputs.state_msg(*args)
        again = residual_outputs.state_msg(*args, msg=reused)
        assert again is reused and on_the_wire(again) == on_the_wire(fresh), (k, n)


def test_a_reused_table_message_serialises_as_a_fresh_one():
    reused = Float64MultiArray()
    for k, n in enumerate((1, 1, 3, 3, 1)):  # a new cell count rebuilds the layout
        table = messages.table_array(state_columns(n, k), messages.EKF_COLUMNS)
        fresh = messages.array_msg(table, messages.EKF_COLUMNS)
        again = messages.array_msg(table, messages.EKF_COLUMNS, reused)
        assert again is reused and on_the_wire(again) == on_the_wire(fresh), (k, n)
    other = messages.array_msg(np.zeros((1, 11)), messages.CELL_SOC_COLUMNS, reused)  # new columns
    assert on_the_wire(other) == on_the_wire(messages.array_msg(np.zeros((1, 11)), messages.CELL_SOC_COLUMNS))


def test_a_callback_takes_the_measurements_queued_behind_its_own(ros_context):
    ekf = EkfNode(context=ros_context, parameter_overrides=overrides(diagnostics_period_s=30.0))
    probe = rclpy.create_node("probe", context=ros_context)
    pub = probe.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (ekf, probe):
        executor.add_node(node)
    assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
    t0 = 1_700_000_000 * 10**9
    n = wait_set.TAKE_LIMIT + 6
    for k in range(n):
        pub.publish(messages.measurement_to_msg(t0 + k * 10**9, 1.0, 3.7 - 1e-3 * k, 25.0))
    time.sleep(1.0)  # all of them in the reader's queue (depth 200) before the node spins
    assert spin_until(executor, lambda: ekf.counters.received > 0)
    assert ekf.counters.received == 1 + wait_set.TAKE_LIMIT  # its own, then the queued ones
    assert spin_until(executor, lambda: ekf.counters.received == n)
    assert ekf.gaps[0].lost == ekf.gaps[0].late == 0 and ekf.counters.accepted == n  # in order
    for node in (ekf, probe):
        executor.remove_node(node)
        node.destroy_node()
