"""Samples lost in DDS queues show up in /diagnostics, from the stamps of what did arrive.

The EKF node's measurement reader holds KEEP_LAST 200: a burst of 1000 published while the
node does not spin overflows it for real, and the node, though it never sees the dropped
samples, counts exactly the ones missing between its first and last stamp and WARNs. The
residual node counts holes in ``battery/ekf/output``; ``loss_warn_fraction`` sets the share
that WARNs; the recorder writes its counts into the bag's ``metadata.yaml``.
"""

from __future__ import annotations

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from node_helpers import Collector, collect_diagnostics, overrides, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray
from test_ekf_node_faults import nasa_msgs
from test_residual_node import ekf_rows

from dosoc_ros import bag
from dosoc_ros.ros import messages, qos, topics
from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.recorder_node import RecorderNode
from dosoc_ros.ros.residual_node import ResidualNode

pytestmark = pytest.mark.ros
T0_NS = 1_207_149_941_593_000_000


def measurements(n: int, period_ns: int = 10_000_000) -> list[BatteryState]:
    """``n`` samples of NASA B0005 cycle 1's first sample, stamped ``period_ns`` apart."""
    first = nasa_msgs(1)[0]
    current = messages.current_from_ros(first.current)
    return [
        messages.measurement_to_msg(T0_NS + k * period_ns, current, first.voltage, first.temperature)
        for k in range(n)
    ]


class Watch:
    """A probe node: publishes measurements or EKF rows, collects /diagnostics."""

    def __init__(self, ctx, node) -> None:
        self.node = node
        self.probe = rclpy.create_node("probe", context=ctx)
        self.diags: list[DiagnosticStatus] = []
        collect_diagnostics(self.probe, [node], self.diags)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(node)
        self.executor.add_node(self.probe)

    def last_values(self) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.diags[-1].values}

    def close(self) -> None:
        for n in (self.node, self.probe):
            self.executor.remove_node(n)
            n.destroy_node()


def test_a_real_queue_overflow_is_counted_and_warned(ros_context):
    ekf = EkfNode(
        context=ros_context,
        parameter_overrides=overrides(diagnostics_period_s=0.2, current_max_abs_a=1e3, voltage_margin_v=10.0),
    )
    watch = Watch(ros_context, ekf)
    pub = watch.probe.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
    assert spin_until(watch.executor, lambda: pub.get_subscription_count() == 1)
    msgs = measurements(1040)
    for msg in msgs[:20]:  # delivered one by one: the period is learned
        pub.publish(msg)
        watch.executor.spin_once(timeout_sec=0.05)
    assert spin_until(watch.executor, lambda: ekf.counters.received == 20)
    for msg in msgs[20:1020]:  # a burst the node does not take: its reader keeps the last 200
        pub.publish(msg)
    for msg in msgs[1020:]:
        pub.publish(msg)
        watch.executor.spin_once(timeout_sec=0.05)
    last = messages.stamp_to_ns(msgs[-1].header.stamp)
    assert spin_until(watch.executor, lambda: ekf.gaps[0].newest_ns == last, timeout_s=20)
    received = ekf.counters.received
    assert received < 1040 - 500, "the burst did not overflow the reader queue"
    assert ekf.gaps[0].lost == 1040 - received and ekf.gaps[0].late == 0
    assert ekf.gaps[0].period_ns == 10_000_000
    n_before = len(watch.diags)
    assert spin_until(watch.executor, lambda: len(watch.diags) > n_before)
    warned = [s for s in watch.diags if s.level == DiagnosticStatus.WARN and "lost" in s.message]
    assert warned, [s.message for s in watch.diags]
    assert int(watch.last_values()["lost_samples"]) == 1040 - received
    assert watch.last_values()["expected_period_s"] == "0.01"
    watch.close()


def test_a_complete_stream_stays_ok(ros_context):
    ekf = EkfNode(context=ros_context, parameter_overrides=overrides(diagnostics_period_s=0.1))
    watch = Watch(ros_context, ekf)
    pub = watch.probe.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
    assert spin_until(watch.executor, lambda: pub.get_subscription_count() == 1)
    for msg in nasa_msgs(40):
        pub.publish(msg)
    assert spin_until(watch.executor, lambda: ekf.counters.received == 40)
    n_before = len(watch.diags)
    assert spin_until(watch.executor, lambda: len(watch.diags) > n_before + 1)
    assert watch.last_values()["lost_samples"] == "0" and watch.diags[-1].level == DiagnosticStatus.OK
    watch.close()


@pytest.mark.parametrize(("warn_fraction", "warns"), [(0.0, True), (0.5, False)])
def test_residual_node_counts_holes_in_the_ekf_output(ros_context, warn_fraction, warns):
    """2 of 30 rows missing (7 %): named in the status with loss_warn_fraction 0, not with 0.5
    (the status is WARN either way here: no model is configured)."""
    residual = ResidualNode(
        context=ros_context,
        parameter_overrides=overrides(
            model_file="", diagnostics_period_s=5.0, loss_warn_fraction=warn_fraction
        ),
    )
    watch = Watch(ros_context, residual)
    pub = watch.probe.create_publisher(Float64MultiArray, topics.EKF_OUTPUT, qos.stream_qos())
    got = Collector(watch.probe, {topics.STATE: BatteryState})
    assert spin_until(
        watch.executor, lambda: pub.get_subscription_count() and residual.state_pub.get_subscription_count()
    )
    rows = ekf_rows(30)
    for k, row in enumerate(rows):
        if k not in (12, 13):
            pub.publish(row)
    assert spin_until(watch.executor, lambda: got.count(topics.STATE) == 28)
    status = residual.diagnostic_status()
    values = {kv.key: kv.value for kv in status.values}
    assert values["lost_samples"] == "2" and values["expected_period_s"] == "1"
    assert status.level == DiagnosticStatus.WARN
    assert ("2 sample(s) missing from battery/ekf/output" in status.message) == warns
    watch.close()


def test_recorder_writes_the_counts_into_the_bag_metadata(ros_context, tmp_path):
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("topics", value=["battery/measurement"]),
            Parameter("output", value=str(tmp_path / "run")),
        ],
    )
    watch = Watch(ros_context, recorder)
    pub = watch.probe.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
    assert spin_until(watch.executor, lambda: pub.get_subscription_count() == 1)
    msgs = measurements(40)
    sent = [m for k, m in enumerate(msgs) if not 20 <= k < 25]
    for msg in sent:
        pub.publish(msg)
    assert spin_until(watch.executor, lambda: recorder.counts.get("/battery/measurement") == len(sent))
    watch.close()  # closes the bag
    meta = yaml.safe_load((tmp_path / "run" / "metadata.yaml").read_text())
    custom = meta["rosbag2_bagfile_information"]["custom_data"]
    assert custom["lost_samples: /battery/measurement"] == "5"
    assert custom["late_samples: /battery/measurement"] == "0"
    assert custom["expected_period_s: /battery/measurement"] == "0.01"
    assert bag.bag_info(tmp_path / "run").counts == {"/battery/measurement": 35}
