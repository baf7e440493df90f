"""The bench's ROS-free parts: summaries, the rate search, target checks, the pack stream."""

from __future__ import annotations

import numpy as np
import pytest

from dosoc_ros.data.synthetic import reference_profile
from dosoc_ros.evaluation.bench import ros_pipeline
from dosoc_ros.evaluation.bench.rate_search import SearchSettings, search_rate
from dosoc_ros.evaluation.bench.report import markdown, targets_table
from dosoc_ros.evaluation.bench.ros_plan import (
    RATE_PIPELINE,
    ROS_PIPELINES,
    floor_figures,
    latency_figure,
    ratio_to_floor,
    ros_figures,
    ros_plan,
)
from dosoc_ros.evaluation.bench.stream_data import load_stream, pack_stream, save_stream
from dosoc_ros.evaluation.bench.suite import BenchSettings
from dosoc_ros.evaluation.bench.targets import Target, check_all, lookup
from dosoc_ros.evaluation.timing import scaled, summary


def test_summary_is_median_quartiles_and_range():
    s = summary([5.0, 1.0, 3.0, 2.0, 4.0])
    assert s == {"median": 3.0, "q1": 2.0, "q3": 4.0, "min": 1.0, "max": 5.0, "repeats": 5}
    assert scaled(s, 1e3)["max"] == 5000.0 and scaled(s, 1e3)["repeats"] == 5
    with pytest.raises(ValueError):
        summary([])


@pytest.mark.parametrize("limit_hz", [130.0, 480.0, 777.0, 2500.0])
def test_rate_search_brackets_the_limit(limit_hz):
    settings = SearchSettings(start_hz=100.0, max_hz=4000.0, refine_steps=6, duration_s=1.0)
    best, trials = search_rate(lambda rate: rate <= limit_hz, settings)
    assert best <= limit_hz
    assert limit_hz - best < 0.1 * limit_hz + settings.resolution_hz
    assert all(ok == (rate <= limit_hz) for rate, ok in trials)


def test_rate_search_goes_down_when_the_start_fails_and_stops_at_the_ceiling():
    down = SearchSettings(start_hz=400.0, max_hz=4000.0, refine_steps=2, duration_s=1.0)
    best, trials = search_rate(lambda rate: rate <= 120.0, down)
    assert trials[0] == (400.0, False) and 100.0 <= best <= 120.0
    assert search_rate(lambda rate: False, down)[0] is None
    ceiling = SearchSettings(start_hz=100.0, max_hz=300.0, refine_steps=3, duration_s=1.0)
    best, trials = search_rate(lambda rate: True, ceiling)
    assert best == 300.0 and [r for r, _ in trials] == [100.0, 200.0, 300.0]
    with pytest.raises(ValueError):
        SearchSettings(start_hz=500.0, max_hz=100.0, refine_steps=1, duration_s=1.0)


def test_targets_pass_miss_and_missing_with_the_ratio():
    at_most = Target("t", ("a", "median"), 10.0, "us")
    at_least = Target("r", ("rate",), 500.0, "Hz", at_least=True)
    assert at_most.check({"a": {"median": 5.0}})["status"] == "pass"
    row = at_most.check({"a": {"median": 25.0}})
    assert row["status"] == "miss" and row["ratio"] == pytest.approx(2.5)
    assert at_most.check({"a": {"error": "x"}})["status"] == "missing"
    assert at_most.check({"a": {"median": float("nan")}})["status"] == "missing"
    row = at_least.check({"rate": 250.0})
    assert row["status"] == "miss" and row["ratio"] == pytest.approx(2.0)
    assert lookup({"a": {"b": True}}, ("a", "b")) is None
    assert "miss" in "\n".join(targets_table([row]))


def test_missing_ros_figures_are_reported_not_hidden():
    figures = {"ros": {"error": "ROS bench failed: probe exited 1"}}
    targets, paper = check_all(figures)
    assert {t["status"] for t in targets} == {"missing"}
    assert all(p["speedup"] is None for p in paper)
    machine = {"cpu_count": 2, "torch": "x", "torch_threads": 1, "torch_threads_all_cores": 2}
    machine |= {"load_average_1min": 1.0, "platform": "p", "python": "3"}
    text = markdown(
        {"quick": False, "machine": machine, "figures": figures, "targets": targets, "paper": paper}
    )
    assert "not measured" in text and "probe exited 1" in text


def test_latency_figure_percentiles_and_blocks():
    lat = list(np.arange(1.0, 101.0))
    fig = latency_figure({"latency_ms": lat, "sent": 102, "lost": 2, "achieved_rate_hz": 10.0}, blocks=4)
    assert fig["p50"] == pytest.approx(50.5) and fig["max"] == 100.0 and fig["samples"] == 100
    assert fig["blocks"] == 4 and fig["p99_block_min"] < fig["p99_block_max"] <= 100.0
    assert fig["lost"] == 2


def test_pack_stream_shares_the_current_stays_in_the_ocv_range_and_round_trips(tmp_path):
    stream = pack_stream(8, 1800)
    assert stream["current_a"].shape == (1800,) and stream["voltage_v"].shape == (1800, 8)
    assert abs(stream["current_a"].mean()) < 0.02  # charge-neutral up to sensor noise
    ocv = reference_profile().ocv
    assert ocv.v_min < stream["voltage_v"].min() and stream["voltage_v"].max() < ocv.v_max
    assert np.ptp(stream["voltage_v"][0]) > 0.005  # cells differ
    back = load_stream(save_stream(tmp_path / "s.npz", stream))
    assert all(np.array_equal(back[k], stream[k]) for k in stream)


def _run(latency_ms):
    return {
        "latency_10hz": {
            "latency_ms": latency_ms,
            "sent": len(latency_ms),
            "lost": 0,
            "achieved_rate_hz": 10.0,
        }
    }


def test_the_floor_pools_its_runs_before_and_after_and_the_ratio_divides_by_it():
    runs = {"floor_cell_0": _run([1.0, 2.0, 3.0]), "floor_cell_1": _run([4.0, 5.0, 6.0])}
    floor = floor_figures(runs, "floor_cell_0", "floor_cell_1", blocks=2)
    assert floor["before"]["p50"] == 2.0 and floor["after"]["p50"] == 5.0
    assert floor["pooled"]["samples"] == 6 and floor["pooled"]["p50"] == pytest.approx(3.5)
    pipeline = latency_figure(_run([7.0, 7.0, 7.0])["latency_10hz"], blocks=1)
    ratio = ratio_to_floor(pipeline, floor)
    assert ratio["p50"] == pytest.approx(7.0 / 3.5)
    assert floor["p99"] == pytest.approx(
        np.median(floor["before"]["p99_blocks"] + floor["after"]["p99_blocks"])
    )
    assert ratio["p99"] == pytest.approx(7.0 / floor["p99"])


def test_a_burst_in_one_floor_block_cannot_make_a_pipeline_pass():
    quiet = [5.0] * 60
    burst = quiet[:48] + [400.0] * 12  # the last of five blocks of the run before
    runs = {"floor_cell_0": _run(quiet * 4 + burst), "floor_cell_1": _run(quiet * 5)}
    floor = floor_figures(runs, "floor_cell_0", "floor_cell_1", blocks=5)
    assert floor["pooled"]["p99"] > 100.0 and floor["p99"] == 5.0
    pipeline = latency_figure(_run([10.0] * 300)["latency_10hz"], blocks=5)
    assert ratio_to_floor(pipeline, floor)["p99"] == pytest.approx(2.0)


def test_every_kind_and_network_is_timed_between_two_floor_runs_of_its_size():
    pipelines, runs = ros_plan(BenchSettings.quick_run(), window=100)
    specs = {p.name: p for p in pipelines}
    assert (specs["floor_cell"].kind, specs["floor_cell"].n_cells) == ("relay", 1)
    assert (specs["floor_pack"].kind, specs["floor_pack"].n_cells) == ("relay", 96)
    kinds = {(specs[p.name].kind, specs[p.name].n_cells, specs[p.name].model) for p in ROS_PIPELINES}
    for n in (1, 96):  # the two nodes with either network, and the one-process estimator with the GRU
        assert {("nodes", n, "bilstm"), ("nodes", n, "gru"), ("one", n, "gru")} <= kinds
    assert ("one", 1, "bilstm") in kinds
    assert specs["cell_one_gru"].middle_topic == "battery/measurement"  # no DDS hop inside it
    order = [r.name for r in runs]
    for p in ROS_PIPELINES:
        i = order.index(p.name)
        assert order[i - 1].startswith(f"floor_{p.size}_") and order[i + 1].startswith(f"floor_{p.size}_")
    assert order[-1] == f"{RATE_PIPELINE}_rate" and specs[RATE_PIPELINE].kind == "one"
    assert specs[RATE_PIPELINE].model == "gru"


def test_one_process_pipeline_runs_estimator_node_with_its_network(tmp_path):
    one = ros_pipeline.PipelineSpec("x", 1, 10, 1, 10.0, ros_pipeline.ONE_PIPELINE, "gru")
    argvs = ros_pipeline.process_argvs(one, tmp_path, {"gru": tmp_path / "g.pt", "bilstm": tmp_path / "b.pt"})
    assert list(argvs) == ["x/estimator_node"] and "dosoc_ros.ros.estimator_node" in argvs["x/estimator_node"]
    assert "g.pt" in (tmp_path / "x.params.yaml").read_text()


def test_ros_figures_give_each_pipeline_its_neighbouring_floors():
    _, runs = ros_plan(BenchSettings.quick_run(), window=100)
    probe = {}
    for k, r in enumerate(runs):
        probe[r.name] = {"pipeline": r.pipeline} | (
            {"max_rate": {"max_rate_hz": 800.0, "duration_s": 1.0, "trials": []}}
            if r.name.endswith("_rate")
            else _run([float(k + 1)] * 3)
        )
    ros = {"runs": probe, "peak_rss_mb": {"cell/ekf_node": 100.0}, "exit_codes": {}, "domain_id": 0}
    fig = ros_figures(ros, blocks=1)
    order = [r.name for r in runs]
    for p in ROS_PIPELINES:
        i = order.index(p.name)
        assert fig["floor_10hz_ms"][p.name]["runs"] == [order[i - 1], order[i + 1]]
        assert fig["ratio_to_floor"][p.name]["p50"] == pytest.approx((i + 1) / ((i + i + 2) / 2))
    assert fig["cell_max_rate_hz"]["value"] == 800.0 and fig["cell_max_rate_hz"]["pipeline"] == RATE_PIPELINE
    assert fig["peak_rss_mb"]["max"] == 100.0


def test_offline_pipelines_are_timed_in_turn_so_load_changes_touch_them_alike():
    from types import SimpleNamespace

    from dosoc_ros.data.synthetic import make_scenarios
    from dosoc_ros.evaluation.bench.offline_pipeline import measure

    calls = []

    class Fake:
        def __init__(self, name):
            self.name = name

        def run(self, batch):
            calls.append((self.name, batch.n_sequences))
            return SimpleNamespace(soc=batch.soc_true)

    measured, what = measure({"a": Fake("a"), "b": Fake("b")}, make_scenarios([0, 1]), repeats=2)
    assert calls == [("a", 1), ("b", 1), ("a", 2), ("b", 2), ("a", 2), ("b", 2)]
    assert [len(v) for v in measured["us_per_sample"].values()] == [2, 2]
    assert measured["rmse_pct"] == {"a": 0.0, "b": 0.0} and what["samples"] == 1800
