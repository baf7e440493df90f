"""residual_node: DO-EKF fallback with an ERROR diagnostic for a missing or corrupt model file."""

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
from dosoc_ros.ros.residual_node import ResidualNode

pytestmark = pytest.mark.ros


def ekf_rows(n: int) -> list[Float64MultiArray]:
    """EKF outputs of a made-up record: SOC falling from 0.9."""
    rows = []
    for k in range(n):
        cols = {name: np.zeros(1) for name in messages.EKF_COLUMNS}
        cols.update(
            stamp_sec=np.array([1000.0 + k]), stamp_nanosec=np.array([5.0]), accepted=np.ones(1),
            soc=np.array([0.9 - 0.001 * k]), soc_std=np.array([0.01]), innovation_var_v2=np.array([1e-3]),
            soh=np.array([0.95]), voltage_v=np.array([3.9]), current_a=np.array([2.0]),
            temperature_c=np.array([25.0]), dt_s=np.array([0.0 if k == 0 else 1.0]),
            capacity_ah=np.array([1.9]), design_capacity_ah=np.array([2.0]), soc_max=np.ones(1),
        )  # fmt: skip
        rows.append(messages.ekf_output_msg(cols))
    return rows


@pytest.mark.parametrize("model", ["missing", "corrupt"])
def test_bad_model_falls_back_to_do_ekf_with_error(ros_context, tmp_path, model):
    path = tmp_path / "residual.pt"
    if model == "corrupt":
        path.write_bytes(b"PK\x03\x04 this is not a TorchScript archive")
    node = ResidualNode(context=ros_context, parameter_overrides=overrides(model_file=str(path)))
    probe = rclpy.create_node("probe", context=ros_context)
    pub = probe.create_publisher(Float64MultiArray, topics.EKF_OUTPUT, qos.stream_qos())
    got = Collector(probe, {topics.STATE: BatteryState})
    diags: list[DiagnosticStatus] = []
    collect_diagnostics(probe, [node], diags)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    assert spin_until(
        executor, lambda: pub.get_subscription_count() and node.state_pub.get_subscription_count()
    )
    rows = ekf_rows(5)
    for row in rows:
        pub.publish(row)
    assert spin_until(executor, lambda: got.count(topics.STATE) == 5 and diags)
    states = got.messages[topics.STATE]
    np.testing.assert_allclose([m.percentage for m in states], [0.9 - 0.001 * k for k in range(5)], atol=1e-7)
    assert states[2].header.stamp.sec == 1002 and states[2].header.stamp.nanosec == 5
    assert states[0].power_supply_status == BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    assert states[0].current < 0  # ROS sign
    assert states[0].capacity == pytest.approx(1.9) and states[0].charge == pytest.approx(0.9 * 1.9, rel=1e-6)
    assert states[0].power_supply_health == BatteryState.POWER_SUPPLY_HEALTH_GOOD
    status = diags[-1]
    assert status.level == DiagnosticStatus.ERROR
    assert str(path) in status.message
    # A message with another layout is counted, not fatal.
    bad = Float64MultiArray(data=[1.0, 2.0])
    pub.publish(bad)
    assert spin_until(executor, lambda: node.counters.rejected)
    for n in (node, probe):
        executor.remove_node(n)
        n.destroy_node()
