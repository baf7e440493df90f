"""ekf_node runs any registered estimator by name, and publishes what the offline loop computes."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from node_helpers import Collector, offline_soc, overrides, spin_until, table_from_measurements
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation.filter_files import load_filter_files
from dosoc_ros.ros import messages, topics
from dosoc_ros.ros.cell_sim_node import CellSimNode
from dosoc_ros.ros.ekf_node import EkfNode

pytestmark = [pytest.mark.ros]


@pytest.mark.parametrize("name", ["coulomb", "sage_husa"])
def test_ekf_node_runs_the_named_estimator_like_the_offline_loop(ros_context, name):
    ctx = ros_context
    ekf = EkfNode(context=ctx, parameter_overrides=overrides(estimator=name))
    probe = rclpy.create_node("probe", context=ctx)
    got = Collector(probe, {topics.MEASUREMENT: BatteryState, topics.EKF_OUTPUT: Float64MultiArray})
    executor = SingleThreadedExecutor(context=ctx)
    for node in (ekf, probe):
        executor.add_node(node)
    assert spin_until(executor, lambda: ekf.output_pub.get_subscription_count() >= 1)
    sim = CellSimNode(
        context=ctx,
        parameter_overrides=overrides(
            source="nasa", nasa_cell="B0006", first_cycle=1, last_cycle=2, rate_factor=2000.0,
            timer_rate_hz=100.0, wait_for_subscribers=2,
        ),
    )  # fmt: skip
    executor.add_node(sim)
    n_total = len(sim.source)
    assert spin_until(executor, lambda: got.count(topics.EKF_OUTPUT) >= n_total, timeout_s=60.0)
    outputs = [messages.ekf_output_from_msg(m) for m in got.messages[topics.EKF_OUTPUT]]
    record_index = np.array([o["record_index"][0] for o in outputs])
    pipeline = load_filter_files("params/nasa/cell.yaml", "params/nasa/qr.yaml", name)
    surface = pipeline.profile.ocv_surface
    limits = ScreenLimits.around_ocv(surface.v_min, surface.v_max, 1.6, 10.0)
    table = table_from_measurements(got.messages[topics.MEASUREMENT], record_index)
    expected, _, _ = offline_soc(pipeline, table, limits)
    np.testing.assert_allclose(np.array([o["soc"][0] for o in outputs]), expected, atol=1e-9)
    for node in (sim, ekf, probe):
        executor.remove_node(node)
        node.destroy_node()


def test_an_unknown_estimator_is_refused_with_the_choices(ros_context):
    with pytest.raises(InvalidParameterValueException, match="do_ekf"):
        EkfNode(context=ros_context, parameter_overrides=overrides(estimator="kalman"))
