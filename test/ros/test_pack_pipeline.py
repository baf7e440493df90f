"""A simulated 16-cell pack through the sim, EKF and residual nodes equals 16 offline single-cell runs."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
import yaml
from node_helpers import Collector, overrides, spin_until, table_from_measurements
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.csv_table import MeasurementTable, split_records
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.residual import ResidualNet, load_residual, save_residual
from dosoc_ros.files import FileFormatError
from dosoc_ros.ros import messages, topics
from dosoc_ros.ros.cell_sim_node import CellSimNode
from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.residual_node import ResidualNode

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ESTIMATOR_CELL = "params/synthetic/cell.yaml"
TRUE_CELL = "params/synthetic/cell_reference.yaml"
VOLTAGE_MARGIN_V, CURRENT_MAX_A = 1.0, 20.0
N_SAMPLES = 130  # > the 100-sample window, so the residual corrects the last 31 samples


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    """A small, untrained (random, seeded) residual network with the paper's 100-sample window."""
    import torch

    torch.manual_seed(1)
    net = ResidualNet(np.zeros(14), np.ones(14), window=100, clip=0.03, hidden=4, layers=1, head=(8,))
    path = tmp_path_factory.mktemp("model") / "residual.pt"
    save_residual(path, net, {"purpose": "pack test"})
    return path


def write_pack_file(path, n_cells: int) -> list[dict]:
    """Cells 0..7 get their own capacity and R0, the rest share the file's
    profile; every cell its own SOH; even cells a known initial SOC, odd ones start from the OCV."""
    cells = []
    for i in range(n_cells):
        cell: dict = {"id": f"c{i:02d}", "soh": round(0.86 + 0.01 * i, 3)}
        if i < n_cells // 2:
            cell["profile"] = {"capacity_ah": 2.0 * (0.96 + 0.01 * i), "r0_ohm": 0.015 + 0.001 * i}
        if i % 2 == 0:
            cell["soc0"] = round(0.58 + 0.005 * i, 3)
        cells.append(cell)
    path.write_text(yaml.safe_dump({"cell_file": ESTIMATOR_CELL, "cells": cells}))
    return cells


def cell_profile(cell: dict) -> CellProfile:
    base = CellProfile.load(ESTIMATOR_CELL)
    return base.replace(**cell["profile"]) if "profile" in cell else base


def offline_cell(pipeline: Pipeline, table: MeasurementTable):
    """DO-EKF and DO-EKFRes SOC of one cell's samples by the offline pipeline."""
    profile = pipeline.profile
    limits = ScreenLimits.around_ocv(profile.ocv.v_min, profile.ocv.v_max, VOLTAGE_MARGIN_V, CURRENT_MAX_A)
    recs = split_records(table, profile.capacity_ah, limits)
    batch = SequenceBatch.from_records(recs.records)
    out = pipeline.run(batch)
    return np.concatenate(batch.unpad(out.ekf.soc)), np.concatenate(batch.unpad(out.soc))


def cell_table(msgs: list, record_index: np.ndarray, cell: int, spec: dict, topic_cell: int | None = None):
    """One cell's samples as the CSV table, with the pack file's SOH and (first record) soc0."""
    table = table_from_measurements(msgs, record_index, cell if topic_cell is None else topic_cell)
    columns = dict(table.columns)
    columns["soh"] = np.full(len(record_index), spec["soh"])
    if "soc0" in spec:
        columns["soc0"] = columns["soc0"].copy()
        columns["soc0"][0] = spec["soc0"]
    return MeasurementTable(table.path, columns)


def sim_parameters(n_cells: int, mode: str) -> list:
    return overrides(
        source="synthetic", cell_file=TRUE_CELL, n_cells=n_cells, measurement_mode=mode,
        capacity_spread=0.03, resistance_spread=0.05, soc0_spread=0.03, soc0=0.6, soh=0.9,
        sample_period_s=1.0, seed=5,
    )  # fmt: skip


def ekf_parameters(pack_file, mode: str) -> list:
    return overrides(
        cell_file=ESTIMATOR_CELL, qr_file="", pack_file=str(pack_file), measurement_mode=mode,
        voltage_margin_v=VOLTAGE_MARGIN_V, current_max_abs_a=CURRENT_MAX_A,
    )  # fmt: skip


def run_lockstep(executor, sim, n_samples: int, answered, subscribers: int) -> None:
    """Publish ``n_samples`` of the sim node's samples one at a time, each once the last is answered.

    Lock-step keeps the test exact on a loaded machine: a free-running timer can outpace the
    consumers sharing its executor and overflow their queues, which is a test of speed, not
    of equality.
    """
    sim.timer.cancel()
    pubs = sim.cell_pubs or [sim.measurement_pub]
    assert spin_until(executor, lambda: min(p.get_subscription_count() for p in pubs) >= subscribers)
    sim.start_ns = sim.get_clock().now().nanoseconds
    for k in range(n_samples):
        sim.publish_sample(sim.source.take())
        assert spin_until(executor, lambda k=k: answered() > k, timeout_s=20.0), f"sample {k} not answered"
    spin_until(executor, lambda: False, timeout_s=0.3)  # nothing more may arrive


def test_sixteen_cell_pack_matches_sixteen_offline_runs(ros_context, small_model, tmp_path):
    ctx, n = ros_context, 16
    specs = write_pack_file(tmp_path / "pack.yaml", n)
    ekf = EkfNode(context=ctx, parameter_overrides=ekf_parameters(tmp_path / "pack.yaml", "pack"))
    residual = ResidualNode(context=ctx, parameter_overrides=overrides(model_file=str(small_model)))
    probe = rclpy.create_node("probe", context=ctx)
    got = Collector(
        probe,
        {
            topics.MEASUREMENT: BatteryState,
            topics.EKF_OUTPUT: Float64MultiArray,
            topics.STATE: BatteryState,
            topics.CELL_SOC: Float64MultiArray,
        },
    )
    executor = SingleThreadedExecutor(context=ctx)
    for node in (ekf, residual, probe):
        executor.add_node(node)
    assert len(ekf.stream.groups) == 1  # nine distinct profiles, one OCV table: one vectorised filter
    assert spin_until(
        executor,
        lambda: (
            ekf.output_pub.get_subscription_count() >= 2 and residual.cell_soc_pub.get_subscription_count()
        ),
    )
    sim = CellSimNode(context=ctx, parameter_overrides=sim_parameters(n, "pack"))
    executor.add_node(sim)
    run_lockstep(executor, sim, N_SAMPLES, lambda: got.count(topics.CELL_SOC), subscribers=2)
    meas = got.messages[topics.MEASUREMENT]
    assert got.count(topics.STATE) == got.count(topics.CELL_SOC) == len(meas)
    assert all(len(m.cell_voltage) == n and len(m.cell_temperature) == n for m in meas)
    outputs = [messages.ekf_output_from_msg(m) for m in got.messages[topics.EKF_OUTPUT]]
    cells = [messages.table_from_msg(m, messages.CELL_SOC_COLUMNS) for m in got.messages[topics.CELL_SOC]]
    record_index = np.array([o["record_index"][0] for o in outputs])
    node_ekf = np.array([o["soc"] for o in outputs])  # (samples, cells)
    node_soc = np.array([c["soc"] for c in cells])
    assert np.all(np.array([o["accepted"] for o in outputs]) == 1.0)
    np.testing.assert_allclose(outputs[0]["soh"], [s["soh"] for s in specs])

    config = FilterConfig()
    model = load_residual(small_model)
    for i, spec in enumerate(specs):
        pipeline = Pipeline(cell_profile(spec), config, model)
        soc_ekf, soc_res = offline_cell(pipeline, cell_table(meas, record_index, i, spec))
        np.testing.assert_allclose(node_ekf[:, i], soc_ekf, atol=1e-9, err_msg=f"cell {i} DO-EKF")
        np.testing.assert_allclose(node_soc[:, i], soc_res, atol=2e-7, err_msg=f"cell {i} DO-EKFRes")
        assert np.max(np.abs(soc_res - soc_ekf)) > 1e-3  # the residual really corrects this cell
    # Cells given a soc0 start there (known); the others from their OCV.
    np.testing.assert_allclose(node_ekf[0, ::2], [s["soc0"] for s in specs[::2]], atol=0.02)
    # The pack SOC is the lowest cell's, in battery/state, with the cells' voltages kept.
    pack = np.array([m.percentage for m in got.messages[topics.STATE]])
    np.testing.assert_array_equal(pack, node_soc.min(axis=1).astype(np.float32))
    state0, meas0 = got.messages[topics.STATE][0], meas[0]
    assert list(state0.cell_voltage) == list(meas0.cell_voltage)
    stamps = [messages.stamp_to_ns(m.header.stamp) for m in meas]
    assert [messages.stamp_to_ns(m.header.stamp) for m in got.messages[topics.STATE]] == stamps
    assert [int(c["stamp_sec"][0]) * 10**9 + int(c["stamp_nanosec"][0]) for c in cells] == stamps
    for node in (sim, ekf, residual, probe):
        executor.remove_node(node)
        node.destroy_node()


def test_per_cell_topics_are_joined_by_stamp(ros_context, tmp_path):
    ctx, n = ros_context, 4
    specs = write_pack_file(tmp_path / "pack.yaml", n)
    ekf = EkfNode(context=ctx, parameter_overrides=ekf_parameters(tmp_path / "pack.yaml", "cell_topics"))
    probe = rclpy.create_node("probe", context=ctx)
    cell_topics = {topics.cell_measurement(i): BatteryState for i in range(n)}
    got = Collector(
        probe, {**cell_topics, topics.EKF_OUTPUT: Float64MultiArray, topics.EKF_STATE: BatteryState}
    )
    executor = SingleThreadedExecutor(context=ctx)
    for node in (ekf, probe):
        executor.add_node(node)
    sim = CellSimNode(context=ctx, parameter_overrides=sim_parameters(n, "cell_topics"))
    executor.add_node(sim)
    assert ekf.subscriptions_by_cell[3].topic_name == "/battery/cell_3/measurement"
    run_lockstep(executor, sim, 40, lambda: got.count(topics.EKF_OUTPUT), subscribers=2)
    per_cell = [got.messages[topics.cell_measurement(i)] for i in range(n)]
    assert {len(m) for m in per_cell} == {got.count(topics.EKF_OUTPUT)}
    assert ekf.sync.incomplete == 0 and not ekf.sync.pending
    outputs = [messages.ekf_output_from_msg(m) for m in got.messages[topics.EKF_OUTPUT]]
    record_index = np.array([o["record_index"][0] for o in outputs])
    node_ekf = np.array([o["soc"] for o in outputs])
    for i, spec in enumerate(specs):
        pipeline = Pipeline(cell_profile(spec), FilterConfig())
        soc_ekf, _ = offline_cell(pipeline, cell_table(per_cell[i], record_index, i, spec, topic_cell=0))
        np.testing.assert_allclose(node_ekf[:, i], soc_ekf, atol=1e-9, err_msg=f"cell {i}")
    pack = np.array([m.percentage for m in got.messages[topics.EKF_STATE]])
    np.testing.assert_array_equal(pack, node_ekf.min(axis=1).astype(np.float32))
    voltages = np.array([[m[k].voltage for m in per_cell] for k in range(len(outputs))])
    np.testing.assert_array_equal(np.array([o["voltage_v"] for o in outputs]), voltages)
    for node in (sim, ekf, probe):
        executor.remove_node(node)
        node.destroy_node()


def test_ekf_node_refuses_a_bad_pack_file_naming_file_and_field(ros_context, tmp_path):
    bad = tmp_path / "pack.yaml"
    bad.write_text(yaml.safe_dump({"cells": [{"soh": 0.9}, {"soh": "high"}]}))
    with pytest.raises(FileFormatError, match=r"pack file .*pack\.yaml: field cells\[1\]\.soh"):
        EkfNode(context=ros_context, parameter_overrides=ekf_parameters(bad, "pack"))
    good = tmp_path / "two.yaml"
    good.write_text(yaml.safe_dump({"cells": [{}, {}]}))
    params = ekf_parameters(good, "pack") + overrides(n_cells=3)
    with pytest.raises(
        FileFormatError, match=r"two\.yaml: field cells lists 2 cells, parameter n_cells is 3"
    ):
        EkfNode(context=ros_context, parameter_overrides=params)
