"""Several processes over loopback DDS: player -> ekf_node -> residual_node, all recorded by recorder_node.

Each node runs as its own ``python -m dosoc_ros.ros.<module>`` process on the test's domain;
the recorded bag must read back with rosbags holding every topic with the expected counts.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rosbags.rosbag2 import Reader

from dosoc_ros.cli import main as dosoc

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
ESTIMATES = ["/battery/ekf/state", "/battery/ekf/output", "/battery/state"]


def node(module: str, domain: int, *params: str) -> subprocess.Popen:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    cmd = [sys.executable, "-m", f"dosoc_ros.ros.{module}", "--ros-args"]
    for p in params:
        cmd += ["-p", p]
    return subprocess.Popen(
        cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def wait_for_subscriptions(ctx, wanted: dict[str, int], timeout_s: float = 60.0) -> None:
    """Until the graph shows ``wanted[topic]`` subscriptions on each topic (seen from this process)."""
    probe = rclpy.create_node("probe", context=ctx)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            if all(probe.count_subscribers(t) >= n for t, n in wanted.items()):
                time.sleep(0.5)  # the publishers in the other processes match them about now too
                return
            time.sleep(0.05)
        counts = {t: probe.count_subscribers(t) for t in wanted}
        pytest.fail(f"subscriptions did not appear: {counts}, wanted {wanted}")
    finally:
        probe.destroy_node()


def test_pipeline_processes_recorded_to_a_complete_bag(ros_context, ros_domain, tmp_path):
    source = tmp_path / "nasa"
    assert dosoc(["bag", "from-nasa", "--cell", "B0006", "--cycles", "1-2", "-o", str(source)]) == 0
    with Reader(source) as reader:
        n_samples = {c.topic: c.msgcount for c in reader.connections}["/battery/measurement"]
    record = tmp_path / "run"
    topics = "topics:=[/battery/measurement,/battery/soc_truth," + ",".join(ESTIMATES) + ",/diagnostics]"
    procs = {
        "ekf": node("ekf_node", ros_domain),
        "residual": node("residual_node", ros_domain, "model_file:=''"),
        "recorder": node("recorder_node", ros_domain, f"output:={record}", topics),
    }
    try:
        # The recorder must hold its subscriptions to the estimates before any sample flows.
        wait_for_subscriptions(
            ros_context, {"/battery/ekf/output": 2, "/battery/ekf/state": 1, "/battery/state": 1}
        )
        player = node(
            "bag_player_node",
            ros_domain,
            f"bag:={source}",
            "pace:=keep_up",
            "pace_topic:=/battery/state",
            "wait_for_subscribers:=2",
            "wait_timeout_s:=60.0",
        )
        out = player.communicate(timeout=240)[0]
        assert player.returncode == 0, out
        time.sleep(3.0)  # the player saw the last answer; let the recorder take it from its queue too
        logs = {name: stop(procs[name]) for name in ("ekf", "residual", "recorder")}
    finally:
        for proc in procs.values():
            proc.kill()
    assert procs["recorder"].returncode == 0, logs["recorder"]
    with Reader(record) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
    assert counts["/battery/measurement"] == counts["/battery/soc_truth"] == n_samples
    assert {t: counts.get(t) for t in ESTIMATES} == dict.fromkeys(ESTIMATES, n_samples)
    assert counts["/diagnostics"] > 0
    assert types["/battery/ekf/output"] == "std_msgs/msg/Float64MultiArray"
    assert types["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
