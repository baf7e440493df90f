"""`dosoc bench --quick` produces every figure (finite), target row and table, with real nodes over DDS.

Values are not checked: timings on a shared machine vary. This runs the node executables and
the floor's relays as processes on a private, loopback-only ROS domain, like the full bench.
"""

from __future__ import annotations

import json
import math

import pytest

from dosoc_ros.cli import main
from dosoc_ros.evaluation.bench.report import JSON_NAME, MARKDOWN_NAME, ROWS
from dosoc_ros.evaluation.bench.ros_plan import ROS_PIPELINES
from dosoc_ros.evaluation.bench.targets import PAPER, TARGETS, lookup

pytest.importorskip("rclpy")
pytestmark = [pytest.mark.slow, pytest.mark.ros, pytest.mark.timeout(300)]

SUMMARY_KEYS = ("median", "q1", "q3", "min", "max")
LATENCY_KEYS = ("p50", "p99", "q1", "q3", "max", "p99_block_min", "p99_block_max")


def _finite(figures: dict, *path: str) -> float:
    value = lookup(figures, path)
    assert value is not None and math.isfinite(value), f"{'/'.join(path)} = {value!r}"
    return value


@pytest.fixture(scope="module")
def quick_bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    code = main(["bench", "--quick", "--repeats", "2", "-o", str(out), "--quiet"])
    return code, json.loads((out / JSON_NAME).read_text()), (out / MARKDOWN_NAME).read_text()


def test_quick_bench_produces_every_figure(quick_bench):
    code, result, _ = quick_bench
    assert code == 0
    figures = result["figures"]
    for _, path, _ in ROWS:
        for key in SUMMARY_KEYS:
            _finite(figures, *path, key)
        assert lookup(figures, (*path, "repeats")) >= 1
    for n in ("1", "64"):
        assert figures["residual_ms_per_step"][n]["repeats"] == 2
    ros = figures["ros"]
    assert set(ros["latency_10hz_ms"]) == set(ros["pipelines"]) == {p.name for p in ROS_PIPELINES}
    for pipeline in ros["pipelines"]:
        for key in LATENCY_KEYS:
            _finite(figures, "ros", "latency_10hz_ms", pipeline, key)
        run = ros["latency_10hz_ms"][pipeline]
        assert run["samples"] == run["sent"] > 0 and run["lost"] == 0  # 10 Hz: nothing lost
        for when in ("before", "after", "pooled"):
            for key in ("p50", "p99"):
                _finite(figures, "ros", "floor_10hz_ms", pipeline, when, key)
        floor = ros["floor_10hz_ms"][pipeline]
        assert floor["pooled"]["samples"] == floor["before"]["samples"] + floor["after"]["samples"] > 0
        under = {"p50": floor["pooled"]["p50"], "p99": floor["p99"]}  # p99: the floor's median block p99
        for key in ("p50", "p99"):
            ratio = _finite(figures, "ros", "ratio_to_floor", pipeline, key)
            assert ratio == pytest.approx(run[key] / under[key])
    assert set(ros["relay_rss_mb"]) == {
        f"floor_{p}/{r}" for p in ("cell", "pack") for r in ("relay_in", "relay_out")
    }
    assert _finite(figures, "ros", "cell_max_rate_hz", "value") > 0
    rss = ros["peak_rss_mb"]
    processes = {
        f"{p.name}/{n}"
        for p in ROS_PIPELINES
        for n in (("estimator_node",) if p.kind == "one" else ("ekf_node", "residual_node"))
    }
    assert set(rss) == processes | {"max"}
    assert all(0 < v < 1e5 for v in rss.values())
    assert result["machine"]["cpu_count"] >= 1 and result["machine"]["torch_threads"] >= 1
    assert all(code == 0 for code in result["details"]["ros"]["node_exit_codes"].values())


def test_quick_bench_checks_every_target_and_paper_figure(quick_bench):
    _, result, markdown = quick_bench
    assert [t["target"] for t in result["targets"]] == [t.name for t in TARGETS]
    assert all(t["status"] in ("pass", "miss") and math.isfinite(t["ratio"]) for t in result["targets"])
    # every ratio is positive but the RMSE difference's, which is negative where the streaming network wins
    assert all(t["ratio"] > 0 for t in result["targets"] if "minus" not in t["target"])
    assert all(p["speedup"] > 0 for p in result["paper"]) and len(result["paper"]) == len(PAPER)
    for name in [t.name for t in TARGETS] + [p.name for p in PAPER] + [label for label, _, _ in ROWS]:
        assert name in markdown
    assert "floor, 1 cell (1)" in markdown and "floor, 96-cell pack (4)" in markdown
    for p in ROS_PIPELINES:
        assert f"| {p.label} (ms) |" in markdown and f"| {p.label} | " in markdown
    assert "quick run" in markdown
