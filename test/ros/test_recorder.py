"""recorder_node over real DDS: raw CDR and real QoS in the bag, clean stop on signals, SIGKILL recovery."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import BatteryState

from dosoc_ros import bag
from dosoc_ros.ros.messages import current_from_ros, measurement_to_msg
from dosoc_ros.ros.recorder_node import RecorderNode

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[2]
T0_NS = 1_207_149_941_593_000_000  # 2008-04-02T15:25:41.593, the start of B0005 cycle 1


def sample(k: int) -> BatteryState:
    return measurement_to_msg(T0_NS + k * 10**9, current_a=2.0, voltage_v=4.1 - 0.001 * k, temperature_c=24.0)


def spin_until(executor, condition, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return condition()


def test_records_raw_bytes_with_the_offered_qos(ros_context, tmp_path):
    source = rclpy.create_node("source", context=ros_context)
    best_effort = source.create_publisher(BatteryState, "/battery/measurement", qos_profile_sensor_data)
    reliable = source.create_publisher(BatteryState, "/battery/state", QoSProfile(depth=50))
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("topics", value=["battery/measurement", "/battery/state", "/never/published"]),
            Parameter("output", value=str(tmp_path / "run")),
        ],
    )
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(source)
    executor.add_node(recorder)
    assert spin_until(
        executor, lambda: reliable.get_subscription_count() and best_effort.get_subscription_count()
    )
    for k in range(40):
        best_effort.publish(sample(k))
        reliable.publish(sample(k))
        executor.spin_once(timeout_sec=0.005)
    assert spin_until(executor, lambda: recorder.counts.get("/battery/state") == 40)
    spin_until(executor, lambda: recorder.counts.get("/battery/measurement") == 40, timeout_s=2.0)
    recorder.destroy_node()
    source.destroy_node()
    with Reader(tmp_path / "run") as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == {"/battery/measurement", "/battery/state"}
        assert conns["/battery/state"].msgcount == 40
        assert conns["/battery/state"].msgtype == "sensor_msgs/msg/BatteryState"
        assert conns["/battery/measurement"].ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
        assert conns["/battery/state"].ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
        msgs = [
            bag.typestore().deserialize_cdr(raw, c.msgtype)
            for c, _, raw in reader.messages([conns["/battery/state"]])
        ]
    np.testing.assert_allclose([m.voltage for m in msgs], 4.1 - 0.001 * np.arange(40), rtol=1e-6)
    assert [current_from_ros(m.current) for m in msgs] == [2.0] * 40
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs] == [
        T0_NS + k * 10**9 for k in range(40)
    ]


def start_recorder(domain: int, output: Path, *extra: str) -> subprocess.Popen:
    """The recorder as its own process, under a node name unique to this test (see Source)."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    cmd = [sys.executable, "-m", "dosoc_ros.ros.recorder_node", "--ros-args", "-p", f"output:={output}"]
    cmd += ["-p", "topics:=[/battery/measurement]", "-r", f"__node:={recorder_name(output)}", *extra]
    return subprocess.Popen(
        cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def recorder_name(output: Path) -> str:
    return f"recorder_{abs(hash(str(output))) % 10**8}"


class Source:
    """A publisher in the test process that waits for the recorder process to subscribe."""

    def __init__(self, ctx):
        self.node = rclpy.create_node("source", context=ctx)
        self.pub = self.node.create_publisher(BatteryState, "/battery/measurement", QoSProfile(depth=100))
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.sent_at: list[float] = []

    def wait_for_recorder(self, proc: subprocess.Popen, output: Path) -> None:
        """Wait for that recorder's own subscription, not just any subscriber on the topic, and for
        this publisher to have matched it (the graph can show a reader before the writer has
        matched it, and a sample published in between never reaches the recorder)."""
        name = recorder_name(output)

        def subscribed() -> bool:
            infos = self.node.get_subscriptions_info_by_topic("/battery/measurement")
            return any(info.node_name == name for info in infos) and self.pub.get_subscription_count() >= 1

        ok = spin_until(self.executor, subscribed, timeout_s=30.0)
        assert ok, proc.stdout.read() if proc.poll() is not None else "recorder did not subscribe"

    def publish(self, n: int, period_s: float) -> None:
        for _ in range(n):
            self.pub.publish(sample(len(self.sent_at)))
            self.sent_at.append(time.monotonic())
            self.executor.spin_once(timeout_sec=period_s)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_leaves_a_complete_bag(ros_context, ros_domain, tmp_path, sig):
    proc = start_recorder(ros_domain, tmp_path / "run")
    source = Source(ros_context)
    try:
        source.wait_for_recorder(proc, tmp_path / "run")
        source.publish(30, period_s=0.01)
        time.sleep(0.5)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 0, out
    info = bag.bag_info(tmp_path / "run")
    assert info.counts == {"/battery/measurement": 30}
    assert bag.recover_bag(tmp_path / "run").was_complete


def test_sigkill_loses_at_most_about_a_second(ros_context, ros_domain, tmp_path):
    proc = start_recorder(ros_domain, tmp_path / "run", "-p", "flush_interval_s:=0.25")
    source = Source(ros_context)
    try:
        source.wait_for_recorder(proc, tmp_path / "run")
        source.publish(150, period_s=0.02)  # 50 Hz for about 3 s
        killed_at = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        proc.kill()
    with pytest.raises(bag.FileFormatError, match="recover"):
        bag.bag_info(tmp_path / "run")
    report = bag.recover_bag(tmp_path / "run")
    sent_before = sum(t < killed_at - 1.0 for t in source.sent_at)
    assert sent_before <= report.messages <= len(source.sent_at)
    # The recovered bag is report.output where recover_bag writes a new bag, else the bag itself.
    recovered_bag = getattr(report, "output", None) or tmp_path / "run"
    recovered = [bag.deserialize(m) for m in bag.read_messages(recovered_bag)]
    np.testing.assert_allclose(
        [m.voltage for m in recovered], 4.1 - 0.001 * np.arange(len(recovered)), rtol=1e-6
    )  # every recovered message, in order, none twice


def test_a_topic_with_two_publishers_is_recorded_but_not_counted_for_losses(ros_context, tmp_path):
    """Two sources on one topic interleave their stamps (every node's /diagnostics does): the
    holes between one source's stamps are the other's, not lost samples."""
    sources = [rclpy.create_node(f"source_{k}", context=ros_context) for k in range(2)]
    pubs = [
        node.create_publisher(BatteryState, "/battery/measurement", QoSProfile(depth=50)) for node in sources
    ]
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("topics", value=["/battery/measurement"]),
            Parameter("output", value=str(tmp_path / "run")),
        ],
    )
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (*sources, recorder):
        executor.add_node(node)
    assert spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs))
    recorder.discover()
    for k in range(20):
        pubs[k % 2].publish(sample(3 * k))
    assert spin_until(executor, lambda: recorder.writer.stats.message_count == 20)
    assert "/battery/measurement" not in recorder.gaps
    recorder.destroy_node()
    for node in sources:
        node.destroy_node()
    executor.shutdown()
