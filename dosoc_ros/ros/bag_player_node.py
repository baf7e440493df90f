"""``bag_player_node``: plays a rosbag2 MCAP bag back, publishing the recorded CDR bytes unchanged.

Pacing (parameter ``pace``, schedules in :mod:`dosoc_ros.data.playback`):

- ``timed``: the recorded log-time spacing divided by ``rate``, on the monotonic clock.
- ``keep_up``: as fast as the subscribers keep up; every topic is published reliable with a
  queue of ``max_in_flight``. With ``pace_topic`` (the bringup uses ``/battery/state``), at
  most ``max_in_flight`` messages of ``pace_source_topic`` are ahead of the answers on
  ``pace_topic``, so a subscriber whose queue holds that many loses none. Without it, each
  batch of ``max_in_flight`` waits until every matched reliable subscription acknowledged it,
  which across processes takes Fast DDS's heartbeat (up to ``pace_timeout_s``): slow, so give
  ``pace_topic`` where a node answers (docs/bags.md).

Playing starts once ``pace_source_topic`` has ``wait_for_subscribers`` matched subscriptions
and every other topic one (``wait_timeout_s`` at most). Header stamps stay as recorded.
"""

from __future__ import annotations

import sys
import time
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from dosoc_ros import bag
from dosoc_ros.data.playback import AnswerPacing, due_until, matchable_stamps, playback_offsets_ns
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import resolve
from dosoc_ros.ros import diagnostics, node_parameters, topics
from dosoc_ros.ros.bag_qos import message_class, replay_qos
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.parameters import declare_parameters
from dosoc_ros.ros.qos import diagnostics_qos

#: Queue depth of a replayed topic whose recorded history was unknown (as publishers report it).
DEFAULT_DEPTH = 100


PARAMETERS = node_parameters.BAG_PLAYER_NODE


class BagPlayerNode(Node):
    """Publishes a bag's messages with the chosen pacing; ``finished`` completes at the end."""

    def __init__(self, name: str = "bag_player", **kwargs):
        super().__init__(name, **kwargs)
        p = declare_parameters(self, PARAMETERS)
        self.add_post_set_parameters_callback(self._apply_live)
        self.pace, self.rate, self.at_end = p["pace"], p["rate"], p["at_end"]
        self.bag_path = resolve(p["bag"])
        info = bag.bag_info(self.bag_path)
        self.topics = {t.name: t for t in info.topics if not p["topics"] or t.name in p["topics"]}
        self.messages = list(bag.read_messages(self.bag_path, self.topics))
        self.offsets_ns = playback_offsets_ns([m.log_time_ns for m in self.messages], p["max_gap_s"])
        self.max_in_flight = p["max_in_flight"]
        depth = max(DEFAULT_DEPTH, self.max_in_flight)
        keep_up = self.pace == "keep_up"
        self.publishers_by_topic = {
            name: self.create_publisher(
                message_class(t.msgtype), name, replay_qos(t.offered_qos, depth, keep_up)
            )
            for name, t in self.topics.items()
        }
        self.pace_source = self.resolve_topic_name(p["pace_source_topic"])
        self.pace_timeout_s = p["pace_timeout_s"]
        self.pacing: AnswerPacing | None = None
        if keep_up and p["pace_topic"]:
            source = self.topics.get(p["pace_source_topic"])
            if source is None:
                raise FileFormatError(f"parameter pace_source_topic: {p['pace_source_topic']} is not played")
            self.pacing = AnswerPacing(
                self.max_in_flight,
                self.pace_timeout_s,
                self._source_stamps(source.msgtype, p["pace_msgtype"]),
            )
            answers = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
            self._pace_sub = self.create_subscription(
                message_class(p["pace_msgtype"]), p["pace_topic"], self._on_answer, answers, raw=True
            )
        self.wait_for = p["wait_for_subscribers"]
        self.wait_deadline = time.monotonic() + p["wait_timeout_s"]
        self.next_index = 0
        self.sent = Counter()
        self.started_at: float | None = None
        self.finished = Future()
        self.diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, diagnostics_qos())
        self.create_timer(p["tick_s"], self.tick)
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)
        rate = f", rate {self.rate:g}" if self.pace == "timed" else ""
        self.get_logger().info(
            f"playing {len(self.messages)} messages on {len(self.topics)} topic(s) from {self.bag_path} "
            f"({self.pace}{rate})"
        )

    def _apply_live(self, params) -> None:
        for param in params:
            if param.name in ("rate", "at_end"):
                setattr(self, param.name, param.value)

    def _source_stamps(self, source_msgtype: str, answer_msgtype: str):
        """The played source messages' stamps, if answers can be matched to them by stamp."""
        if not (bag.starts_with_header(source_msgtype) and bag.starts_with_header(answer_msgtype)):
            return None
        source = [m for m in self.messages if self.resolve_topic_name(m.topic) == self.pace_source]
        return matchable_stamps([bag.header_stamp_ns(m.data) for m in source])

    def _on_answer(self, data: bytes) -> None:
        try:
            stamp_ns = bag.header_stamp_ns(data) if self.pacing.source_stamps_ns is not None else None
        except FileFormatError:
            return
        self.pacing.on_answer(stamp_ns, time.monotonic())

    @property
    def done(self) -> bool:
        return self.next_index >= len(self.messages)

    def _ready(self) -> bool:
        if self.wait_for == 0 or time.monotonic() >= self.wait_deadline:
            return True
        return all(
            pub.get_subscription_count() >= (self.wait_for if name == self.pace_source else 1)
            for name, pub in self.publishers_by_topic.items()
        )

    def tick(self) -> None:
        """Publish every message that is due now; finish once played (and answered, when pacing)."""
        if self.finished.done():
            return
        now = time.monotonic()
        if self.started_at is None:
            if not self._ready():
                return
            self.started_at = now
            if self.pacing is not None:
                self.pacing.last_progress = now
        if self.done:
            pass
        elif self.pace == "timed":
            self._publish_up_to(due_until(self.offsets_ns, self.next_index, now - self.started_at, self.rate))
        elif self.pacing is not None:
            while not self.done and self.pacing.may_send(time.monotonic()):
                self._publish_up_to(self.next_index + 1)
        else:  # keep up on DDS acknowledgements, one batch per tick
            self._publish_up_to(min(len(self.messages), self.next_index + self.max_in_flight))
            for pub in self.publishers_by_topic.values():
                if pub.get_subscription_count():  # no reader: Fast DDS waits the whole timeout
                    pub.wait_for_all_acked(Duration(seconds=self.pace_timeout_s))
        if self.done and (self.pacing is None or self.pacing.settled(now)):
            self._finish()

    def _publish_up_to(self, end: int) -> None:
        """Publish the recorded messages from ``next_index`` up to (not including) ``end``."""
        for message in self.messages[self.next_index : end]:
            publisher = self.publishers_by_topic[message.topic]
            publisher.publish(message.data)
            self.sent[publisher.topic_name] += 1
            if self.pacing is not None and publisher.topic_name == self.pace_source:
                self.pacing.sent += 1
            self.next_index += 1

    def _finish(self) -> None:
        self.publish_diagnostics()
        self.get_logger().info(f"played {self.next_index} messages from {self.bag_path}")
        self.finished.set_result(self.next_index)

    def progress(self) -> float:
        return self.next_index / max(1, len(self.messages))

    def publish_diagnostics(self) -> None:
        """Progress: messages published of the total, per topic, and the pacing."""
        message = "finished" if self.done else ("playing" if self.started_at else "waiting for subscribers")
        values = {
            "bag": self.bag_path,
            "published": self.next_index,
            "total": len(self.messages),
            "progress_percent": round(100 * self.progress(), 1),
            "pace": self.pace if self.pace == "keep_up" else f"timed x{self.rate:g}",
        }
        values.update({f"published: {t}": n for t, n in sorted(self.sent.items())})
        status = diagnostics.make_status(
            f"{self.get_fully_qualified_name()}: bag playback", diagnostics.OK, message, values
        )
        self.diagnostics.publish(diagnostics.make_array(self.get_clock().now().to_msg(), [status]))

    def exit_future(self) -> Future | None:
        """What ``main`` spins until: the end of the bag with ``at_end: exit``, else nothing."""
        return self.finished if self.at_end == "exit" else None


def main(args: list[str] | None = None) -> int:
    return run_node("bag_player_node", BagPlayerNode, args, until=BagPlayerNode.exit_future, linger_s=0.2)


if __name__ == "__main__":
    sys.exit(main())
