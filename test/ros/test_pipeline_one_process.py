"""Sim, EKF and residual nodes on one executor publish what the offline pipeline computes."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from node_helpers import Collector, offline_soc, overrides, spin_until, table_from_measurements
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation.filter_files import load_filter_files
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.residual import ResidualNet, load_residual, save_residual
from dosoc_ros.estimation.residual_streaming import streaming_net
from dosoc_ros.ros import messages, topics
from dosoc_ros.ros.cell_sim_node import CellSimNode
from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.residual_node import ResidualNode

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope="module", params=["bilstm", "gru", "gru_held"])
def small_model(tmp_path_factory, request):
    """A small, untrained (random, seeded) residual network with the paper's 100-sample window:
    the paper's windowed BiLSTM, or a streaming GRU whose state the residual node carries per cell
    (``gru_held``: its correction held where the filter's SOC std is below 0.099 %, as it is on
    about half of the samples of these NASA cycles, each started known full)."""
    import torch

    torch.manual_seed(0)
    sizes = {"window": 100, "clip": 0.03, "hidden": 4, "layers": 1, "head": (8,)}
    if request.param == "bilstm":
        net = ResidualNet(np.zeros(14), np.ones(14), **sizes)
    else:
        net = streaming_net("gru", np.zeros(14), np.ones(14), **sizes)
    path = tmp_path_factory.mktemp("model") / "residual.pt"
    save_residual(
        path, net, {"purpose": "node test"}, min_filter_soc_std=0.00099 if "held" in request.param else 0.0
    )
    return path


def test_nodes_match_offline_pipeline_sample_for_sample(ros_context, small_model):
    ctx = ros_context
    ekf = EkfNode(context=ctx)
    residual = ResidualNode(context=ctx, parameter_overrides=overrides(model_file=str(small_model)))
    probe = rclpy.create_node("probe", context=ctx)
    got = Collector(
        probe,
        {topics.MEASUREMENT: BatteryState, topics.EKF_OUTPUT: Float64MultiArray, topics.STATE: BatteryState},
    )
    executor = SingleThreadedExecutor(context=ctx)
    for node in (ekf, residual, probe):
        executor.add_node(node)
    assert spin_until(
        executor,
        lambda: (
            ekf.output_pub.get_subscription_count() >= 2 and residual.state_pub.get_subscription_count() >= 1
        ),
    )
    sim = CellSimNode(
        context=ctx,
        parameter_overrides=overrides(
            source="nasa", nasa_cell="B0005", first_cycle=1, last_cycle=3, rate_factor=2000.0,
            timer_rate_hz=100.0, wait_for_subscribers=2,
        ),
    )  # fmt: skip
    executor.add_node(sim)
    n_total = len(sim.source)
    assert spin_until(executor, lambda: got.count(topics.STATE) >= n_total, timeout_s=60.0)
    spin_until(executor, lambda: False, timeout_s=0.3)  # nothing more may arrive
    assert got.count(topics.MEASUREMENT) == n_total
    assert got.count(topics.STATE) == n_total

    outputs = [messages.ekf_output_from_msg(m) for m in got.messages[topics.EKF_OUTPUT]]
    record_index = np.array([o["record_index"][0] for o in outputs])
    assert list(np.unique(record_index)) == [0, 1, 2]
    # The reference: dosoc estimate's path (split_records, same screening, causal SOH) on the
    # published samples, through the offline Pipeline with the same files and model.
    filt = load_filter_files("params/nasa/cell.yaml", "params/nasa/qr.yaml")
    pipeline = Pipeline(filt.profile, filt.config, load_residual(small_model))
    profile = pipeline.profile
    limits = ScreenLimits.around_ocv(profile.ocv_surface.v_min, profile.ocv_surface.v_max, 1.6, 10.0)
    measurements = got.messages[topics.MEASUREMENT]
    table = table_from_measurements(measurements, record_index)
    # Every NASA cycle starts with rest samples after its charge, published as FULL: the
    # node and the offline pipeline both start each record known full.
    assert np.isfinite(table.columns["soc0"]).sum() == 3
    soc_ekf, soc_res, soh = offline_soc(pipeline, table, limits)

    node_ekf = np.array([o["soc"][0] for o in outputs])
    node_soh = np.array([o["soh"][0] for o in outputs])
    node_state = np.array([m.percentage for m in got.messages[topics.STATE]])
    stamps_in = [messages.stamp_to_ns(m.header.stamp) for m in got.messages[topics.MEASUREMENT]]
    stamps_out = [messages.stamp_to_ns(m.header.stamp) for m in got.messages[topics.STATE]]
    assert stamps_out == stamps_in
    np.testing.assert_allclose(node_soh[np.r_[True, np.diff(record_index) != 0]], soh, rtol=1e-12)
    np.testing.assert_allclose(node_ekf, soc_ekf, atol=1e-9)
    first = np.r_[True, np.diff(record_index) != 0]
    upper = pipeline.config.soc_bounds[1]
    node_std = np.array([o["soc_std"][0] for o in outputs])
    assert np.all(node_std[first] < 2e-3)  # known full: sqrt(p0_known_soc) plus one step's q
    np.testing.assert_allclose(node_ekf[first], upper, atol=5e-3)
    floor = pipeline.residual.min_filter_soc_std
    if floor > 0.0:  # the node reads the filter's std off the wire and holds where offline holds
        node_filter_std = np.array([o["filter_soc_std"][0] for o in outputs])
        assert np.any(node_filter_std < floor) and np.any(node_filter_std >= floor)
    # The residual really corrects (after the 100-sample window of each record) ...
    assert np.max(np.abs(soc_res - soc_ekf)) > 1e-3
    # ... and the published SOC is the offline DO-EKFRes SOC within float32 rounding.
    np.testing.assert_allclose(node_state, soc_res.astype(np.float32), atol=2e-7)
    for node in (sim, ekf, residual, probe):
        executor.remove_node(node)
        node.destroy_node()
