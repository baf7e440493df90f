"""``recorder_node``: records chosen topics to a rosbag2 MCAP bag (``metadata.yaml`` + ``.mcap``).

Each topic is subscribed once its first publisher appears, with ``raw=True``: the CDR bytes
go to the bag unchanged, stamped with the DDS receive time (log time) and source time
(publish time), as ``ros2 bag record`` does. The publishers' real offered QoS profiles
(``get_publishers_info_by_topic``) are recorded per topic, and the subscription adapts to
them (reliable only if every publisher is reliable, transient-local only if every
publisher is). Chunks are flushed at least every ``flush_interval_s``, so a SIGKILL loses
at most about that much (``dosoc bag recover`` restores the rest); SIGINT or SIGTERM close
the bag cleanly.
"""

from __future__ import annotations

import datetime as _dt
import importlib
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from dosoc_ros import bag
from dosoc_ros.ros import diagnostics, topics
from dosoc_ros.ros.parameters import run_node
from dosoc_ros.ros.qos import diagnostics_qos

#: What the recorder records unless told otherwise: the measurement, truth, every estimate, diagnostics.
DEFAULT_TOPICS = [
    topics.MEASUREMENT,
    topics.SOC_TRUTH,
    topics.EKF_STATE,
    topics.EKF_OUTPUT,
    topics.STATE,
    topics.DIAGNOSTICS,
]
#: Subscription queue depth: deep enough that a burst from a fast player is not dropped.
RECORD_DEPTH = 1000


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name`` (the packages are installed with rclpy)."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _qos_time(duration) -> QosTime:
    ns = duration.nanoseconds
    return QosTime(ns // 10**9, ns % 10**9)


def offered_qos(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile in the form rosbag2 metadata stores."""
    return Qos(
        QosHistory(int(profile.history)),
        profile.depth,
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        _qos_time(profile.liveliness_lease_duration),
        profile.avoid_ros_namespace_conventions,
    )


def adapted_qos(offered: list[QoSProfile]) -> QoSProfile:
    """A subscription profile that matches every offered profile without losing what it can keep."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def default_bag_path() -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the working directory, as ``ros2 bag record`` names bags."""
    return _dt.datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class RecorderNode(Node):
    """Subscribes to the chosen topics as they appear and writes what arrives to one bag."""

    def __init__(self, name: str = "recorder", **kwargs):
        super().__init__(name, **kwargs)
        self._declare()
        self.add_on_set_parameters_callback(self._refuse_changes)
        output = self.get_parameter("output").value or default_bag_path()
        self.wanted = [self.resolve_topic_name(t) for t in self.get_parameter("topics").value]
        self.writer = bag.BagWriter(
            Path(output),
            flush_interval_s=self.get_parameter("flush_interval_s").value,
            chunk_size_bytes=self.get_parameter("chunk_size_bytes").value,
        )
        self.subscriptions_by_topic: dict[str, object] = {}
        period = self.get_parameter("discovery_period_s").value
        self.create_timer(period, self.discover)
        self.create_timer(self.writer.flush_interval_s / 2, self.writer.flush_if_due)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, diagnostics_qos())
        self.create_timer(self.get_parameter("diagnostics_period_s").value, self.publish_diagnostics)
        self.discover()
        self.get_logger().info(f"recording {', '.join(self.wanted)} to {self.writer.path}")

    def _declare(self) -> None:
        self.declare_parameter(
            "topics",
            DEFAULT_TOPICS,
            ParameterDescriptor(description="topics to record (relative names resolve in the namespace)"),
        )
        self.declare_parameter(
            "output",
            "",
            ParameterDescriptor(description="bag directory to create (default rosbag2_<date>-<time>)"),
        )
        self.declare_parameter(
            "flush_interval_s",
            bag.FLUSH_INTERVAL_S,
            ParameterDescriptor(
                description="longest time data waits in memory; bounds what a SIGKILL loses",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=10.0)],
            ),
        )
        self.declare_parameter(
            "chunk_size_bytes",
            bag.CHUNK_SIZE_BYTES,
            ParameterDescriptor(
                description="MCAP chunk size before compression",
                integer_range=[IntegerRange(from_value=1024, to_value=64 * 1024 * 1024)],
            ),
        )
        self.declare_parameter(
            "discovery_period_s",
            0.1,
            ParameterDescriptor(
                description="how often to look for publishers of topics not yet subscribed",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=10.0)],
            ),
        )

        self.declare_parameter(
            "diagnostics_period_s",
            1.0,
            ParameterDescriptor(
                description="period of the recorder's status on /diagnostics",
                floating_point_range=[FloatingPointRange(from_value=0.05, to_value=60.0)],
            ),
        )

    def _refuse_changes(self, params) -> SetParametersResult:
        names = ", ".join(p.name for p in params)
        return SetParametersResult(successful=False, reason=f"{names}: fixed while recording; restart")

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        for topic in self.wanted:
            if topic not in self.subscriptions_by_topic:
                self._try_subscribe(topic)

    def _try_subscribe(self, topic: str) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return
        msgtype = infos[0].topic_type
        if any(i.topic_type != msgtype for i in infos):
            self.get_logger().error(f"{topic}: publishers disagree on the type; not recorded")
            self.subscriptions_by_topic[topic] = None
            return
        profiles = [i.qos_profile for i in infos]
        try:
            self.writer.add_topic(bag.BagTopic.of_type(topic, msgtype, [offered_qos(p) for p in profiles]))
            cls = message_class(msgtype)
        except (ValueError, ImportError, AttributeError) as exc:
            self.get_logger().error(f"{topic}: cannot record {msgtype} ({exc})")
            self.subscriptions_by_topic[topic] = None
            return
        self.subscriptions_by_topic[topic] = self.create_subscription(
            cls,
            topic,
            lambda data, info, t=topic: self._store(t, data, info),
            adapted_qos(profiles),
            raw=True,
        )
        self.get_logger().info(f"{topic}: recording {msgtype} from {len(infos)} publisher(s)")

    def _store(self, topic: str, data: bytes, info: dict) -> None:
        received = info.get("received_timestamp") or time.time_ns()
        self.writer.write(topic, received, data, info.get("source_timestamp") or received)

    def publish_diagnostics(self) -> None:
        """Messages recorded per topic; WARN while a wanted topic has no publisher yet."""
        waiting = [t for t in self.wanted if t not in self.subscriptions_by_topic]
        failed = [t for t, sub in self.subscriptions_by_topic.items() if sub is None]
        level = diagnostics.ERROR if failed else (diagnostics.WARN if waiting else diagnostics.OK)
        message = (
            f"cannot record {', '.join(failed)}"
            if failed
            else (f"waiting for {', '.join(waiting)}" if waiting else "recording")
        )
        values = {"bag": self.writer.path, "messages": self.writer.stats.message_count}
        values.update({f"messages: {t}": n for t, n in sorted(self.writer.stats.counts.items())})
        status = diagnostics.make_status(
            f"{self.get_fully_qualified_name()}: recording", level, message, values
        )
        self.diagnostics_pub.publish(diagnostics.make_array(self.get_clock().now().to_msg(), [status]))

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.stats.counts)

    def close(self) -> Path:
        """Finish the bag (idempotent); it is then complete and readable."""
        path = self.writer.close()
        self.get_logger().info(f"bag {path}: {self.writer.stats.message_count} messages, complete")
        return path

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
