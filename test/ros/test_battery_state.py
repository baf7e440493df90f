"""battery/state as a client reads it: health from the coldest and hottest cells, the battery's
identity from parameters, hardware_id in every status, and the SOC's standard deviation."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from node_helpers import Collector, collect_diagnostics, overrides, spin_until
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.ros import messages, qos, topics
from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.residual_node import ResidualNode

pytestmark = pytest.mark.ros


def pack_row(temperatures_c: list[float], k: int = 0) -> Float64MultiArray:
    """One EKF output of a pack whose cells have these temperatures; cell 1 holds the lowest SOC."""
    n = len(temperatures_c)
    cols = {name: np.zeros(n) for name in messages.EKF_COLUMNS}
    cols.update(
        stamp_sec=np.full(n, 1000.0 + k), accepted=np.ones(n), soc=np.linspace(0.8, 0.7, n),
        soc_std=np.linspace(0.01, 0.02, n), soh=np.full(n, 0.95), voltage_v=np.full(n, 3.8),
        current_a=np.full(n, 1.0), temperature_c=np.asarray(temperatures_c, dtype=float),
        capacity_ah=np.full(n, 1.9), design_capacity_ah=np.full(n, 2.0), soc_max=np.ones(n),
    )  # fmt: skip
    return messages.ekf_output_msg(cols)


def test_battery_state_health_identity_hardware_id_and_soc_std(ros_context):
    params = overrides(
        model_file="",
        location="rack 3, slot 2",
        serial_number="SN-0042",
        power_supply_technology="LIFE",
        hardware_id="pack-A7",
        diagnostics_period_s=0.2,
    )
    residual = ResidualNode(context=ros_context, parameter_overrides=params)
    ekf = EkfNode(
        context=ros_context, parameter_overrides=overrides(hardware_id="pack-A7", diagnostics_period_s=0.2)
    )
    probe = rclpy.create_node("probe", context=ros_context)
    pub = probe.create_publisher(Float64MultiArray, topics.EKF_OUTPUT, qos.stream_qos())
    got = Collector(probe, {topics.STATE: BatteryState, topics.CELL_SOC: Float64MultiArray})
    diags: list[DiagnosticStatus] = []
    collect_diagnostics(probe, [residual, ekf], diags)
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (residual, ekf, probe):
        executor.add_node(n)
    assert spin_until(
        executor, lambda: pub.get_subscription_count() and residual.state_pub.get_subscription_count()
    )
    pub.publish(pack_row([30.0, -25.0]))  # cold cell, warm pack maximum
    pub.publish(pack_row([65.0, 20.0], k=1))  # one hot cell
    assert spin_until(executor, lambda: got.count(topics.STATE) == 2 and got.count(topics.CELL_SOC) == 2)
    cold, hot = got.messages[topics.STATE]
    assert cold.power_supply_health == BatteryState.POWER_SUPPLY_HEALTH_COLD
    assert hot.power_supply_health == BatteryState.POWER_SUPPLY_HEALTH_OVERHEAT
    assert cold.temperature == pytest.approx(30.0)
    assert cold.location == "rack 3, slot 2" and cold.serial_number == "SN-0042"
    assert cold.power_supply_technology == BatteryState.POWER_SUPPLY_TECHNOLOGY_LIFE
    table = messages.table_from_msg(got.messages[topics.CELL_SOC][0], messages.CELL_SOC_COLUMNS)
    np.testing.assert_allclose(table["soc_std"], [0.01, 0.02])
    n_seen = len(diags)
    names = {"/ekf_node", "/residual_node"}
    assert spin_until(
        executor, lambda: {s.name.split(":")[0] for s in diags[n_seen:]} >= names, timeout_s=5.0
    )
    for status in diags:
        assert status.hardware_id == "pack-A7", status.name
    latest = [s for s in diags if s.name.startswith("/residual_node")][-1]
    values = {kv.key: kv.value for kv in latest.values}
    assert float(values["soc_std"]) == pytest.approx(0.02)  # the pack cell's (lowest SOC)
    assert float(values["soc"]) == pytest.approx(0.7, abs=1e-6)
    for n in (residual, ekf, probe):
        executor.remove_node(n)
        n.destroy_node()
