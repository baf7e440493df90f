"""The bringup end to end on two NASA cycles: every node in one process, recorded run, RMSE table, plot."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from dosoc_ros.cli import main as dosoc

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]


def bringup(domain: int, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    cmd = [sys.executable, "-m", "dosoc_ros.ros.bringup", "--quiet", *args]
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def two_cycles(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bags") / "nasa_B0007_c1-2"
    assert dosoc(["bag", "from-nasa", "--cell", "B0007", "--cycles", "1-2", "-o", str(path)]) == 0
    return path


def test_bringup_reports_rmse_plots_and_records_every_estimate(ros_domain, two_cycles, tmp_path):
    record, plot = tmp_path / "run", tmp_path / "soc.png"
    result = bringup(ros_domain, "--bag", str(two_cycles), "--record", str(record), "--plot", str(plot))
    assert result.returncode == 0, result.stderr[-3000:]
    rows = dict(re.findall(r"^(EKF \(theta0\)|DO-EKF|DO-EKFRes)\s+([\d.]+)", result.stdout, re.MULTILINE))
    assert set(rows) == {"EKF (theta0)", "DO-EKF", "DO-EKFRes"}, result.stdout
    assert float(rows["DO-EKF"]) < float(rows["EKF (theta0)"])  # the optimised Q/R beats theta0
    assert "in 2 cycle(s)" in result.stdout
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Reader(two_cycles) as reader:
        n = {c.topic: c.msgcount for c in reader.connections}["/battery/measurement"]
    with Reader(record) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    expected = [
        "/battery/measurement",
        "/battery/soc_truth",
        "/battery/ekf/state",
        "/theta0/battery/ekf/state",
    ]
    assert {t: counts[t] for t in [*expected, "/battery/state"]} == dict.fromkeys(
        [*expected, "/battery/state"], n
    )
    assert counts["/diagnostics"] > 0


def test_bringup_refuses_a_missing_filter_file(ros_domain, two_cycles, tmp_path):
    result = bringup(ros_domain, "--bag", str(two_cycles), "--qr", str(tmp_path / "no_qr.yaml"))
    assert result.returncode == 2
    assert "no_qr.yaml" in result.stderr


def test_one_thread_is_a_single_threaded_executor_and_zero_is_refused(ros_context):
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

    from dosoc_ros.ros.bringup import make_executor

    assert isinstance(make_executor(1, ros_context), SingleThreadedExecutor)
    assert isinstance(make_executor(3, ros_context), MultiThreadedExecutor)
    with pytest.raises(ValueError, match="--threads: 0"):
        make_executor(0, ros_context)


def test_the_shipped_panasonic_bag_through_the_nodes_gives_the_benchmark_figures(ros_domain, tmp_path):
    """One door: the US06 drive at 25 degC played through the nodes with the shipped Panasonic files
    scores what `dosoc benchmark panasonic` committed for that file (FULL start)."""
    import json

    params = "params/panasonic_18650pf"
    args = [
        "--bag",
        "bags/panasonic_25C_US06",
        "--record",
        str(tmp_path / "run"),
        "--plot",
        str(tmp_path / "p.png"),
    ]
    files = ["--cell", f"{params}/cell.yaml", "--qr", f"{params}/qr.yaml", "--model", f"{params}/residual.pt"]
    result = bringup(ros_domain, *args, *files)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "4812 samples in 1 cycle(s)" in result.stdout
    rows = dict(re.findall(r"^(EKF \(theta0\)|DO-EKF|DO-EKFRes)\s+([\d.]+)", result.stdout, re.MULTILINE))
    bench = json.loads((REPO / "results/panasonic/benchmark.json").read_text())
    methods = bench["records"]["pan18650pf_25C_US06"]["methods"]
    for name in ("DO-EKF", "DO-EKFRes"):
        assert float(rows[name]) == pytest.approx(methods[name]["rmse_pct"], abs=1e-3), name


def test_bringup_refuses_a_bag_that_is_not_there_before_starting_anything(ros_domain, tmp_path):
    record = tmp_path / "run"
    result = bringup(ros_domain, "--bag", str(tmp_path / "nasa_B005"), "--record", str(record))
    assert result.returncode == 2
    assert "nasa_B005: no such directory" in result.stderr
    assert not record.exists()
