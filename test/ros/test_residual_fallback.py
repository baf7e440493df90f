"""A residual model that passes the load check but gives NaN or out-of-bound corrections on real
windows: residual_node and ``dosoc estimate`` both publish the DO-EKF SOC for those samples, count
them, and say so (ERROR past ``fallback_error_count`` in the node, a warning from the CLI)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from faulty_residual import write_faulty_model
from node_helpers import Collector, collect_diagnostics, overrides, spin_until
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray
from test_residual_node import ekf_rows

from dosoc_ros.cli import main
from dosoc_ros.data import synthetic
from dosoc_ros.estimation.residual import load_residual
from dosoc_ros.estimation.residual_loading import load_checked_residual
from dosoc_ros.paths import params_dir
from dosoc_ros.ros import qos, topics
from dosoc_ros.ros.residual_node import ResidualNode

BAD = {"nan": math.nan, "beyond_clip": 0.5}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_model_passes_the_load_check(tmp_path, kind):
    path = write_faulty_model(tmp_path / "m.pt", BAD[kind])
    model, error = load_checked_residual(str(path))
    assert error is None and model is not None


@pytest.mark.parametrize("kind", sorted(BAD))
def test_residual_node_falls_back_counts_and_reports_error(ros_context, tmp_path, kind):
    path = write_faulty_model(tmp_path / "m.pt", BAD[kind], window=3)
    node = ResidualNode(
        context=ros_context,
        parameter_overrides=overrides(model_file=str(path), fallback_error_count=4, diagnostics_period_s=0.2),
    )
    probe = rclpy.create_node("probe", context=ros_context)
    pub = probe.create_publisher(Float64MultiArray, topics.EKF_OUTPUT, qos.stream_qos())
    got = Collector(probe, {topics.STATE: BatteryState})
    diags: list[DiagnosticStatus] = []
    collect_diagnostics(probe, [node], diags)
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (node, probe):
        executor.add_node(n)
    assert spin_until(
        executor, lambda: pub.get_subscription_count() and node.state_pub.get_subscription_count()
    )
    for row in ekf_rows(8):  # windows full from the 3rd sample: 6 fallbacks
        pub.publish(row)
    assert spin_until(executor, lambda: got.count(topics.STATE) == 8)
    n_diags = len(diags)
    assert spin_until(executor, lambda: len(diags) > n_diags)
    soc = [m.percentage for m in got.messages[topics.STATE]]
    np.testing.assert_allclose(soc, [0.9 - 0.001 * k for k in range(8)], atol=1e-7)
    status = diags[-1]
    values = {kv.key: kv.value for kv in status.values}
    assert values["fallback_corrections"] == "6"
    assert status.level == DiagnosticStatus.ERROR
    assert "non-finite or beyond the model's clip" in status.message and str(path) in status.message
    for n in (node, probe):
        executor.remove_node(n)
        n.destroy_node()


@pytest.mark.parametrize("kind", sorted(BAD))
def test_estimate_falls_back_and_warns(tmp_path, capsys, kind):
    from test_estimate_cli import read_csv, scenario_columns, write_csv

    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", cols)
    model = write_faulty_model(tmp_path / "m.pt", BAD[kind], window=3)
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    out_path = tmp_path / "out.csv"
    assert main(["estimate", str(src), "-o", str(out_path), "--cell", cell, "--residual", str(model)]) == 0
    out = read_csv(out_path)
    assert np.all(np.isfinite(out["soc"]))
    np.testing.assert_array_equal(out["soc"], out["soc_ekf"])
    n_windows = len(synthetic.make_scenarios([0])[0]) - 2
    assert f"residual model gave {n_windows} non-finite or out-of-bound" in capsys.readouterr().err
    assert load_residual(model).fallbacks == 0  # counts belong to the model object that ran
