"""``recorder_node``: records chosen topics to a rosbag2 MCAP bag (``metadata.yaml`` + ``.mcap``).

Each topic is subscribed once its first publisher appears, with ``raw=True``: the CDR bytes
go to the bag unchanged, stamped with the DDS receive time (log time) and source time
(publish time), as ``ros2 bag record`` does. The publishers' real offered QoS profiles
(``get_publishers_info_by_topic``) are recorded per topic, and the subscription adapts to
them (:mod:`dosoc_ros.ros.bag_qos`). Chunks are flushed at least every ``flush_interval_s``,
so a SIGKILL loses at most about that much (``dosoc bag recover`` restores the rest); SIGINT
or SIGTERM close the bag cleanly.

Topics whose messages open with a ``std_msgs/Header`` and that have one publisher are watched
for holes in their stamps (:mod:`dosoc_ros.data.stamp_gaps`): the lost and late samples the
recorder saw go to its ``/diagnostics`` status and into the bag's ``metadata.yaml``
(``custom_data``). A topic with several publishers (``/diagnostics``) is recorded, not watched.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from dosoc_ros import bag
from dosoc_ros.data.stamp_gaps import StampGapMonitor
from dosoc_ros.files import FileFormatError
from dosoc_ros.ros import diagnostics, messages, node_parameters, topics
from dosoc_ros.ros.bag_qos import adapted_qos, message_class, offered_qos
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.parameters import declare_parameters
from dosoc_ros.ros.qos import diagnostics_qos

#: Subscription queue depth: deep enough that a burst from a fast player is not dropped.
RECORD_DEPTH = 1000

PARAMETERS = node_parameters.RECORDER_NODE


def default_bag_path() -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the working directory, as ``ros2 bag record`` names bags."""
    return _dt.datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class RecorderNode(Node):
    """Subscribes to the chosen topics as they appear and writes what arrives to one bag."""

    def __init__(self, name: str = "recorder", **kwargs):
        super().__init__(name, **kwargs)
        p = declare_parameters(self, PARAMETERS)
        self.wanted = [self.resolve_topic_name(t) for t in p["topics"]]
        self.writer = bag.BagWriter(
            Path(p["output"] or default_bag_path()),
            flush_interval_s=p["flush_interval_s"],
            chunk_size_bytes=p["chunk_size_bytes"],
        )
        self.subscriptions_by_topic: dict[str, object] = {}
        #: Stamp-gap monitor of every recorded topic whose messages carry a header stamp.
        self.gaps: dict[str, StampGapMonitor] = {}
        self.gap_settings = (
            messages.seconds_to_ns(p["expected_period_s"]),
            messages.seconds_to_ns(p["reinit_gap_s"]),
        )
        self.loss_warn_fraction = p["loss_warn_fraction"]
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, diagnostics_qos())
        self.create_timer(p["discovery_period_s"], self.discover)
        self.create_timer(self.writer.flush_interval_s / 2, self.writer.flush_if_due)
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)
        self.discover()
        self.get_logger().info(f"recording {', '.join(self.wanted)} to {self.writer.path}")

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher; stop counting lost samples
        on a topic that has gained a second one (:meth:`_unwatch_shared`)."""
        for topic in self.wanted:
            if topic not in self.subscriptions_by_topic:
                self._try_subscribe(topic)
        for topic in list(self.gaps):
            self._unwatch_shared(topic, self.count_publishers(topic))

    def _unwatch_shared(self, topic: str, n_publishers: int) -> None:
        """Several publishers' stamps interleave on one topic (``/diagnostics``: every node's), so
        holes in them are no lost samples: such a topic is recorded but not watched."""
        if n_publishers > 1 and self.gaps.pop(topic, None) is not None:
            self.get_logger().info(
                f"{topic}: {n_publishers} publishers, whose stamps interleave; lost samples are not "
                "counted on it"
            )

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
        if bag.starts_with_header(msgtype):
            self.gaps[topic] = StampGapMonitor(*self.gap_settings)
            self._unwatch_shared(topic, len(infos))
        self.subscriptions_by_topic[topic] = self.create_subscription(
            cls,
            topic,
            lambda data, info, t=topic: self._store(t, data, info),
            adapted_qos(profiles, RECORD_DEPTH),
            raw=True,
        )
        self.get_logger().info(f"{topic}: recording {msgtype} from {len(infos)} publisher(s)")

    def _store(self, topic: str, data: bytes, info: dict) -> None:
        received = info.get("received_timestamp") or time.time_ns()
        self.writer.write(topic, received, data, info.get("source_timestamp") or received)
        if (monitor := self.gaps.get(topic)) is not None:
            with contextlib.suppress(FileFormatError):  # too short for a stamp: recorded, not counted
                monitor.add(bag.header_stamp_ns(data))

    def publish_diagnostics(self) -> None:
        """Messages recorded per topic; WARN while a wanted topic has no publisher yet."""
        waiting = [t for t in self.wanted if t not in self.subscriptions_by_topic]
        failed = [t for t, sub in self.subscriptions_by_topic.items() if sub is None]
        if failed:
            level, message = diagnostics.ERROR, f"cannot record {', '.join(failed)}"
        elif waiting:
            level, message = diagnostics.WARN, f"waiting for {', '.join(waiting)}"
        else:
            level, message = diagnostics.OK, "recording"
        monitors = [self.gaps[t] for t in sorted(self.gaps)]
        level, message = diagnostics.with_warning(
            level, message, diagnostics.loss_warning(monitors, self.loss_warn_fraction)
        )
        values = {"bag": self.writer.path, "messages": self.writer.stats.message_count}
        values.update({f"messages: {t}": n for t, n in sorted(self.writer.stats.counts.items())})
        values.update(self.loss_counts())
        status = diagnostics.make_status(
            f"{self.get_fully_qualified_name()}: recording", level, message, values
        )
        self.diagnostics_pub.publish(diagnostics.make_array(self.get_clock().now().to_msg(), [status]))
        diagnostics.next_loss_period(monitors)

    def loss_counts(self) -> dict[str, str]:
        """Lost and late samples per watched topic, and the period they were measured in."""
        counts: dict[str, str] = {}
        for topic, monitor in sorted(self.gaps.items()):
            period = monitor.period_ns
            counts[f"lost_samples: {topic}"] = str(monitor.lost)
            counts[f"late_samples: {topic}"] = str(monitor.late)
            counts[f"expected_period_s: {topic}"] = f"{period * 1e-9:.9g}" if period else "unknown"
        return counts

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.stats.counts)

    def close(self) -> Path:
        """Finish the bag (idempotent), the loss counts in its metadata; it is then complete and readable."""
        if not self.writer.closed:
            self.writer.custom_data.update(self.loss_counts())
        path = self.writer.close()
        self.get_logger().info(f"bag {path}: {self.writer.stats.message_count} messages, complete")
        return path

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node("recorder_node", RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
