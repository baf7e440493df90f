"""bag_player_node over real DDS: recorded timing with a rate factor, keep-up pacing, bad parameters."""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from mcap.writer import IndexType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import BatteryState
from unindexed_bag import rewrite_indexed

from dosoc_ros import bag
from dosoc_ros.files import FileFormatError
from dosoc_ros.ros.bag_player_node import BagPlayerNode
from dosoc_ros.ros.bag_qos import offered_qos
from dosoc_ros.ros.messages import measurement_to_msg
from dosoc_ros.ros.qos import stream_qos

pytestmark = pytest.mark.ros
T0_NS = 1_207_149_941_593_000_000


def make_bag(path, n: int, spacing_s: float):
    with bag.BagWriter(path) as writer:
        writer.add_topic(
            bag.BagTopic.of_type(
                "/battery/measurement", "sensor_msgs/msg/BatteryState", [offered_qos(stream_qos())]
            )
        )
        for k in range(n):
            stamp = T0_NS + round(k * spacing_s * 1e9)
            msg = measurement_to_msg(stamp, 2.0, 4.0 - 0.001 * k, 24.0)
            writer.write("/battery/measurement", stamp, serialize_message(msg))
    return path


def player(ctx, path, **params) -> BagPlayerNode:
    overrides = [Parameter("bag", value=str(path)), *(Parameter(k, value=v) for k, v in params.items())]
    return BagPlayerNode(context=ctx, parameter_overrides=overrides)


def answered_player(ctx, path, pace_timeout_s: float) -> BagPlayerNode:
    """Keep-up pacing on the answers on /battery/state, five measurements in flight."""
    return player(
        ctx,
        path,
        pace="keep_up",
        pace_topic="/battery/state",
        max_in_flight=5,
        wait_for_subscribers=1,
        pace_timeout_s=pace_timeout_s,
    )


class Listener:
    def __init__(
        self, ctx, depth: int = 200, delay_s: float = 0.0, answer: bool = False, answer_every: int = 1
    ):
        self.node = rclpy.create_node("listener", context=ctx)
        self.received: list[tuple[float, float]] = []
        self.delay_s = delay_s
        self.answer = self.node.create_publisher(BatteryState, "/battery/state", QoSProfile(depth=depth))
        self.answering = answer
        self.answer_every = answer_every
        self.node.create_subscription(
            BatteryState, "/battery/measurement", self.on_msg, QoSProfile(depth=depth)
        )

    def on_msg(self, msg: BatteryState) -> None:
        time.sleep(self.delay_s)
        self.received.append((time.monotonic(), msg.voltage))
        if self.answering and len(self.received) % self.answer_every == 0:
            self.answer.publish(msg)


def play(ctx, node: BagPlayerNode, listener: Listener, timeout_s: float = 30.0, executor=None) -> None:
    executor = executor or SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(listener.node)
    executor.spin_until_future_complete(node.finished, timeout_sec=timeout_s)
    deadline = time.monotonic() + 2.0
    while len(listener.received) < len(node.messages) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert node.finished.done()


def test_timed_playback_follows_the_recorded_spacing_over_the_rate(ros_context, tmp_path):
    path = make_bag(tmp_path / "b", n=16, spacing_s=0.5)
    node = player(ros_context, path, rate=5.0, wait_for_subscribers=1)
    listener = Listener(ros_context)
    play(ros_context, node, listener)
    times = np.array([t for t, _ in listener.received])
    assert len(times) == 16
    gaps = np.diff(times)
    assert np.median(gaps) == pytest.approx(0.1, abs=0.03)  # 0.5 s recorded, 5x faster
    assert times[-1] - times[0] == pytest.approx(1.5, abs=0.3)


def test_keep_up_paces_on_the_answers_and_loses_nothing(ros_context, tmp_path):
    path = make_bag(tmp_path / "b", n=150, spacing_s=10.0)  # 25 min of bag time
    # A loaded machine may stall the chain; the pace timeout must not outrun it.
    node = answered_player(ros_context, path, pace_timeout_s=5.0)
    listener = Listener(ros_context, depth=5, delay_s=0.002, answer=True)
    play(ros_context, node, listener)
    volts = [v for _, v in listener.received]
    np.testing.assert_allclose(volts, 4.0 - 0.001 * np.arange(150), rtol=1e-6)


def test_an_answer_covers_every_message_up_to_its_stamp(ros_context, tmp_path):
    """A consumer that answers one sample in three (it drops the rest) never stalls the player."""
    path = make_bag(tmp_path / "b", n=60, spacing_s=10.0)
    node = answered_player(ros_context, path, pace_timeout_s=600.0)
    listener = Listener(ros_context, depth=5, answer=True, answer_every=3)
    play(ros_context, node, listener, timeout_s=20.0)
    assert len(listener.received) == 60


def test_keep_up_on_acknowledgements_delivers_everything(ros_context, tmp_path):
    path = make_bag(tmp_path / "b", n=100, spacing_s=10.0)
    node = player(ros_context, path, pace="keep_up", max_in_flight=20, wait_for_subscribers=1)
    listener = Listener(ros_context, depth=100)
    play(ros_context, node, listener)
    assert len(listener.received) == 100


def test_bad_parameters_are_refused_with_a_reason(ros_context, tmp_path):
    path = make_bag(tmp_path / "b", n=3, spacing_s=1.0)
    with pytest.raises(InvalidParameterValueException, match="must be one of"):
        player(ros_context, path, pace="fast")
    with pytest.raises(InvalidParameterValueException, match="bag is required"):
        BagPlayerNode(context=ros_context)
    with pytest.raises(FileFormatError, match="missing: no such directory"):
        player(ros_context, tmp_path / "missing")
    with pytest.raises(InvalidParameterValueException, match="rate"):
        player(ros_context, path, rate=-1.0)


def test_a_bag_whose_messages_no_index_lists_is_refused_not_played_short(ros_context, tmp_path):
    path = make_bag(tmp_path / "b", n=30, spacing_s=1.0)
    rewrite_indexed(path, IndexType.ALL & ~IndexType.MESSAGE)  # rosbags' reader finds none of them
    with pytest.raises(FileFormatError, match="read 0 of the 30 messages its metadata counts"):
        player(ros_context, path)
