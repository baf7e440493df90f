"""The node executables as separate processes, and two pipelines in namespaces on one domain."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from node_helpers import REPO, Collector, overrides, spin_until
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState

from dosoc_ros.data.simulation import NasaSource
from dosoc_ros.ros import messages, topics
from dosoc_ros.ros.cell_sim_node import CellSimNode
from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.residual_node import ResidualNode

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PARAMS = str(REPO / "params/ros/nasa.params.yaml")


def start(module: str, domain: int, *ros_args: str) -> subprocess.Popen:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    return subprocess.Popen(
        [sys.executable, "-m", f"dosoc_ros.ros.{module}", "--ros-args", "--params-file", PARAMS, *ros_args],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out


def test_executables_in_separate_processes_lose_no_sample(ros_context, ros_domain, tmp_path):
    """Default rate of params/ros/nasa.params.yaml, two NASA cycles, every sample through."""
    probe = rclpy.create_node("probe", context=ros_context)
    got = Collector(probe, {topics.MEASUREMENT: BatteryState, topics.STATE: BatteryState})
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    state_file = tmp_path / "ekf_state.yaml"
    procs = {
        "ekf": start("ekf_node", ros_domain, "-p", f"state_file:={state_file}"),
        "residual": start("residual_node", ros_domain, "-p", "model_file:=''"),
    }
    try:
        assert spin_until(
            executor,
            lambda: (
                probe.count_subscribers("/battery/ekf/output") >= 1
                and probe.count_publishers("/battery/state") >= 1
                and probe.count_subscribers("/battery/measurement") >= 2
            ),
            timeout_s=30,
        ), "ekf_node / residual_node did not come up"
        spin_until(executor, lambda: False, timeout_s=1.0)  # let ekf_node and residual_node match
        procs["sim"] = start(
            "cell_sim_node", ros_domain, "-p", "last_cycle:=2", "-p", "wait_for_subscribers:=2"
        )
        n_total = len(NasaSource("B0005", 1, 2, 3600.0))
        assert spin_until(executor, lambda: got.count(topics.STATE) >= n_total, timeout_s=60)
        spin_until(executor, lambda: False, timeout_s=0.5)
    finally:
        results = {name: stop(proc) for name, proc in procs.items()}
    for name, (code, out) in results.items():
        assert code == 0, f"{name} exited {code}:\n{out}"
    assert got.count(topics.MEASUREMENT) == n_total
    assert got.count(topics.STATE) == n_total
    stamps_in = [messages.stamp_to_ns(m.header.stamp) for m in got.messages[topics.MEASUREMENT]]
    stamps_out = [messages.stamp_to_ns(m.header.stamp) for m in got.messages[topics.STATE]]
    assert stamps_out == stamps_in
    soc = np.array([m.percentage for m in got.messages[topics.STATE]])
    assert np.all((soc >= 0.0) & (soc <= 1.0)) and soc[0] > 0.9 and soc[196] < 0.2  # a full discharge
    assert state_file.is_file()  # saved on SIGINT
    probe.destroy_node()


def test_two_pipelines_in_namespaces_do_not_interfere(ros_context):
    ctx = ros_context
    cells = {"left": "B0005", "right": "B0006"}
    probe = rclpy.create_node("probe", context=ctx)
    got = Collector(
        probe,
        {f"/{ns}/{t}": BatteryState for ns in cells for t in (topics.MEASUREMENT, topics.STATE)}
        | {f"/{topics.STATE}": BatteryState},
    )
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(probe)
    nodes = []
    for ns in cells:
        nodes += [
            EkfNode(context=ctx, namespace=ns),
            ResidualNode(context=ctx, namespace=ns, parameter_overrides=overrides(model_file="")),
        ]
    for node in nodes:
        executor.add_node(node)
    ekfs, residuals = nodes[0::2], nodes[1::2]
    assert spin_until(
        executor,
        lambda: (
            all(e.output_pub.get_subscription_count() == 1 for e in ekfs)
            and all(r.state_pub.get_subscription_count() == 1 for r in residuals)
        ),
    )
    spin_until(executor, lambda: False, timeout_s=0.5)
    sims = {
        ns: CellSimNode(
            context=ctx,
            namespace=ns,
            parameter_overrides=overrides(
                nasa_cell=cell, last_cycle=1, rate_factor=1000.0, timer_rate_hz=100.0, wait_for_subscribers=2
            ),
        )
        for ns, cell in cells.items()
    }
    for sim in sims.values():
        executor.add_node(sim)
    totals = {ns: len(sim.source) for ns, sim in sims.items()}
    assert spin_until(
        executor, lambda: all(got.count(f"/{ns}/{topics.STATE}") >= totals[ns] for ns in cells), timeout_s=20
    ), {t: len(m) for t, m in got.messages.items()}
    spin_until(executor, lambda: False, timeout_s=0.3)
    for ns in cells:
        meas, state = got.messages[f"/{ns}/{topics.MEASUREMENT}"], got.messages[f"/{ns}/{topics.STATE}"]
        assert len(meas) == len(state) == totals[ns]
        assert [messages.stamp_to_ns(m.header.stamp) for m in state] == [
            messages.stamp_to_ns(m.header.stamp) for m in meas
        ]
    assert got.count(f"/{topics.STATE}") == 0  # nothing leaks into the root namespace
    left = np.array([m.percentage for m in got.messages[f"/left/{topics.STATE}"]])
    right = np.array([m.percentage for m in got.messages[f"/right/{topics.STATE}"]])
    assert not np.allclose(left[: len(right)], right[: len(left)])
    for node in [*nodes, *sims.values(), probe]:
        executor.remove_node(node)
        node.destroy_node()
