"""``bag_player_node``: plays a rosbag2 MCAP bag back, publishing the recorded CDR bytes unchanged.

Pacing (parameter ``pace``):

- ``timed``: the recorded log-time spacing divided by ``rate`` (``rate: 10.0`` is ten
  times faster than real time), measured on the monotonic clock from the first message.
- ``keep_up``: as fast as the subscribers keep up. Every topic is published reliable with a
  queue of ``max_in_flight`` messages. If ``pace_topic`` is set (the bringup uses the
  corrected state, ``/battery/state``), at most ``max_in_flight`` messages of
  ``pace_source_topic`` are ahead of the answers seen on ``pace_topic``: the whole chain
  downstream has processed all but that many, so a subscriber whose queue holds
  ``max_in_flight`` messages loses none. When both types open with a Header (BatteryState
  does), an answer stamped t answers every message stamped up to t, so a sample dropped
  downstream costs nothing; otherwise answers are counted. If no answer comes for
  ``pace_timeout_s``, one more message is let go, so a stalled chain slows the player but
  never hangs it. Without a ``pace_topic``, each batch of ``max_in_flight`` messages waits
  until every matched reliable subscription has acknowledged it (DDS delivery into the
  subscriber's queue, not yet processed).

The player waits until ``pace_source_topic`` has ``wait_for_subscribers`` matched
subscriptions and every other played topic at least one (``wait_timeout_s`` at most)
before the first message; it publishes progress on
``/diagnostics`` every ``diagnostics_period_s`` and, at the end, exits or idles (``at_end``).
Header stamps stay as recorded, so estimators see the original sample times.
"""

from __future__ import annotations

import sys
import time
from collections import Counter

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosbags.interfaces import Qos

from dosoc_ros import bag
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import resolve
from dosoc_ros.ros import diagnostics, topics
from dosoc_ros.ros.qos import diagnostics_qos
from dosoc_ros.ros.recorder_node import message_class

PACES = ("timed", "keep_up")
AT_END = ("exit", "idle")
#: Queue depth of a replayed topic whose recorded history was unknown (as publishers report it).
DEFAULT_DEPTH = 100


def _real(lo: float, hi: float) -> dict:
    return {"floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi)]}


def _int(lo: int, hi: int) -> dict:
    return {"integer_range": [IntegerRange(from_value=lo, to_value=hi)]}


#: name: (default, description, descriptor extras).
PARAMETERS = {
    "bag": ("", "bag directory (relative paths also resolve under the package share)", {}),
    "topics": (Parameter.Type.STRING_ARRAY, "topics to play (unset or empty: all)", {}),
    "pace": ("timed", "timed (recorded spacing / rate) or keep_up (as fast as consumers keep up)", {}),
    "rate": (1.0, "speed factor for timed pacing", _real(0.01, 10000.0)),
    "max_gap_s": (0.0, "timed: log-time gaps longer than this are shortened to it; 0: keep", _real(0.0, 1e9)),
    "max_in_flight": (
        20,
        "keep_up: messages ahead of the answers (or per acknowledged batch)",
        _int(1, 10000),
    ),
    "pace_topic": ("", "keep_up: topic whose messages answer pace_source_topic (empty: DDS acks)", {}),
    "pace_msgtype": ("sensor_msgs/msg/BatteryState", "keep_up: message type of pace_topic", {}),
    "pace_source_topic": ("/battery/measurement", "the played topic answered (keep_up) and waited for", {}),
    "pace_timeout_s": (1.0, "keep_up: go on after this long without an answer", _real(0.01, 600.0)),
    "wait_for_subscribers": (
        0,
        "matched subscriptions pace_source_topic needs (other topics: 1) before playing starts",
        _int(0, 100),
    ),
    "wait_timeout_s": (10.0, "longest wait for subscribers, then play anyway", _real(0.0, 3600.0)),
    "at_end": ("exit", "exit or idle when the bag is played", {}),
    "tick_s": (0.002, "playback timer period", _real(0.0001, 1.0)),
    "diagnostics_period_s": (1.0, "progress on /diagnostics every this long", _real(0.05, 60.0)),
}


def replay_qos(offered: tuple[Qos, ...], depth: int, reliable: bool) -> QoSProfile:
    """The recorded publisher QoS (reliability, durability), or reliable when keeping up."""
    recorded_reliable = all(q.reliability.name == "RELIABLE" for q in offered) if offered else True
    latched = bool(offered) and all(q.durability.name == "TRANSIENT_LOCAL" for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE
        if reliable or recorded_reliable
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def playback_offsets_ns(log_times_ns: list[int], max_gap_s: float) -> np.ndarray:
    """When each message is due, in bag time from the first; gaps above ``max_gap_s`` (> 0) shortened."""
    gaps = np.diff(np.asarray(log_times_ns, dtype=np.int64), prepend=log_times_ns[:1])
    if max_gap_s > 0:
        gaps = np.minimum(gaps, round(max_gap_s * 1e9))
    return np.cumsum(gaps)


class BagPlayerNode(Node):
    """Publishes a bag's messages with the chosen pacing; ``finished`` completes at the end."""

    def __init__(self, name: str = "bag_player", **kwargs):
        super().__init__(name, **kwargs)
        self._declare()
        self.add_on_set_parameters_callback(self._check_change)
        p = {name: self._value(name) for name in PARAMETERS}
        self.bag_path = resolve(p["bag"]) if p["bag"] else None
        if self.bag_path is None:
            raise FileFormatError("parameter bag: a bag directory is required")
        self.pace = p["pace"]
        self.rate = p["rate"]
        self.max_in_flight = p["max_in_flight"]
        self.pace_timeout_s = p["pace_timeout_s"]
        self.at_end = p["at_end"]
        self.max_gap_s = p["max_gap_s"]
        info = bag.bag_info(self.bag_path)
        wanted = set(p["topics"]) if p["topics"] else None
        self.topics = {t.name: t for t in info.topics if wanted is None or t.name in wanted}
        self.messages = list(bag.read_messages(self.bag_path, self.topics))
        self.offsets_ns = playback_offsets_ns([m.log_time_ns for m in self.messages], self.max_gap_s)
        depth = max(DEFAULT_DEPTH, self.max_in_flight)
        self.publishers_by_topic = {
            name: self.create_publisher(
                message_class(t.msgtype),
                name,
                replay_qos(t.offered_qos, depth, reliable=self.pace == "keep_up"),
            )
            for name, t in self.topics.items()
        }
        self.pace_source = self.resolve_topic_name(p["pace_source_topic"])
        self.answered = 0
        self.source_stamps_ns: np.ndarray | None = None
        if self.pace == "keep_up" and p["pace_topic"]:
            source = self.topics.get(p["pace_source_topic"])
            if source is None:
                raise FileFormatError(f"parameter pace_source_topic: {p['pace_source_topic']} is not played")
            self._pace_sub = self.create_subscription(
                message_class(p["pace_msgtype"]),
                p["pace_topic"],
                self._on_answer,
                QoSProfile(
                    depth=max(DEFAULT_DEPTH, self.max_in_flight), reliability=ReliabilityPolicy.RELIABLE
                ),
                raw=True,
            )
            self.source_stamps_ns = self._stamps_to_match(source.msgtype, p["pace_msgtype"])
        self.use_answers = self.pace == "keep_up" and bool(p["pace_topic"])
        self.wait_for = p["wait_for_subscribers"]
        self.wait_deadline = time.monotonic() + p["wait_timeout_s"]
        self.next_index = 0
        self.sent = Counter()
        self.started_at: float | None = None
        self.last_progress = time.monotonic()
        self.finished = Future()
        self.diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, diagnostics_qos())
        self.create_timer(p["tick_s"], self.tick)
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)
        self.get_logger().info(
            f"playing {len(self.messages)} messages on {len(self.topics)} topic(s) from {self.bag_path} "
            f"({self.pace}{f', rate {self.rate:g}' if self.pace == 'timed' else ''})"
        )

    def _declare(self) -> None:
        for name, (default, text, extra) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=text, **extra))
        self._validate([self.get_parameter_or(n) for n in PARAMETERS])

    def _value(self, name: str):
        """A parameter's value; a typed parameter left unset (``topics``) reads as empty."""
        return self.get_parameter_or(name, Parameter(name, Parameter.Type.STRING_ARRAY, [])).value

    def _validate(self, params) -> None:
        result = self._check(params)
        if not result.successful:
            raise FileFormatError(result.reason)

    def _check(self, params) -> SetParametersResult:
        for param in params:
            if param.name == "pace" and param.value not in PACES:
                return SetParametersResult(successful=False, reason=f"pace: {param.value!r} not in {PACES}")
            if param.name == "at_end" and param.value not in AT_END:
                return SetParametersResult(
                    successful=False, reason=f"at_end: {param.value!r} not in {AT_END}"
                )
        return SetParametersResult(successful=True)

    def _check_change(self, params) -> SetParametersResult:
        fixed = [p.name for p in params if p.name not in ("rate", "at_end")]
        if fixed:
            return SetParametersResult(successful=False, reason=f"{', '.join(fixed)}: fixed while playing")
        result = self._check(params)
        if result.successful:
            for p in params:
                setattr(self, p.name, p.value)
        return result

    def _stamps_to_match(self, source_msgtype: str, answer_msgtype: str) -> np.ndarray | None:
        """The played source messages' stamps, if answers can be matched to them by stamp."""
        if not (bag.starts_with_header(source_msgtype) and bag.starts_with_header(answer_msgtype)):
            return None
        source = [m for m in self.messages if self.resolve_topic_name(m.topic) == self.pace_source]
        stamps = np.array([bag.header_stamp_ns(m.data) for m in source], dtype=np.int64)
        return stamps if np.all(np.diff(stamps) >= 0) else None

    def _on_answer(self, data: bytes) -> None:
        sent = self.sent[self.pace_source]
        if self.source_stamps_ns is None:
            self.answered = min(sent, self.answered + 1)
        else:
            try:
                stamp_ns = bag.header_stamp_ns(data)
            except FileFormatError:
                return
            covered = int(np.searchsorted(self.source_stamps_ns[:sent], stamp_ns, side="right"))
            self.answered = max(self.answered, covered)
        self.last_progress = time.monotonic()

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
            self.last_progress = now
        if not self.done and self.pace == "timed":
            self._play_timed(now)
        elif not self.done:
            self._play_keep_up()
        if self.done and self._answered(now):
            self._finish()

    def _answered(self, now: float) -> bool:
        """Every paced message has its answer (or none came for ``pace_timeout_s``)."""
        if not self.use_answers:
            return True
        return self.answered >= self.sent[self.pace_source] or now - self.last_progress > self.pace_timeout_s

    def _play_timed(self, now: float) -> None:
        elapsed_ns = (now - self.started_at) * self.rate * 1e9
        while not self.done and self.offsets_ns[self.next_index] <= elapsed_ns:
            self._publish_next()

    def _play_keep_up(self) -> None:
        if not self.use_answers:
            for _ in range(self.max_in_flight):
                if self.done:
                    break
                self._publish_next()
            for pub in self.publishers_by_topic.values():
                pub.wait_for_all_acked(Duration(seconds=self.pace_timeout_s))
            return
        if time.monotonic() - self.last_progress > self.pace_timeout_s:
            self.answered = min(self.sent[self.pace_source], self.answered + 1)
            self.last_progress = time.monotonic()
        while not self.done and self.sent[self.pace_source] - self.answered < self.max_in_flight:
            self._publish_next()

    def _publish_next(self) -> None:
        message = self.messages[self.next_index]
        self.publishers_by_topic[message.topic].publish(message.data)
        self.sent[self.publishers_by_topic[message.topic].topic_name] += 1
        self.next_index += 1

    def _finish(self) -> None:
        self.publish_diagnostics()
        self.get_logger().info(f"played {self.next_index} messages from {self.bag_path}")
        if not self.finished.done():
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


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    try:
        node = BagPlayerNode()
    except (OSError, ValueError) as exc:
        print(f"bag_player_node: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if node.at_end == "exit":
            executor.spin_until_future_complete(node.finished)
            time.sleep(0.2)  # let reliable writers hand the last samples over before the node goes
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
