"""``relay``: a node that only copies ``sensor_msgs/BatteryState`` from one topic to another.

Two relays in a row (``battery/measurement`` -> ``battery/relay`` -> ``battery/state``,
:data:`~dosoc_ros.evaluation.bench.ros_pipeline.RELAY_CHAIN`) have the
shape of the EKF node + residual node pipeline (two processes, two DDS hops, the stream QoS,
the same messages) with none of its work, so the latency the probe times through them is the
floor Python rclpy sets on this machine, measured in the same ``dosoc bench`` run as the
pipeline (:mod:`~dosoc_ros.evaluation.bench.ros_pipeline`)::

    python -m dosoc_ros.evaluation.bench.relay IN_TOPIC OUT_TOPIC --ros-args -r __ns:=/ns -r __node:=NAME

The relay runs on the nodes' own ``main()`` (:func:`~dosoc_ros.ros.node_main.run_node`: one
``SingleThreadedExecutor``), and republishes the message object it received, so each hop
deserialises and serialises once, as a node does.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import BatteryState

from dosoc_ros.ros import qos
from dosoc_ros.ros.node_main import run_node


class Relay(Node):
    """Republishes every message of ``in_topic`` on ``out_topic``, unchanged, with the stream QoS."""

    def __init__(self, in_topic: str, out_topic: str) -> None:
        super().__init__("relay")
        self.publisher = self.create_publisher(BatteryState, out_topic, qos.stream_qos())
        self.subscription = self.create_subscription(
            BatteryState, in_topic, self.publisher.publish, qos.stream_qos()
        )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    plain = rclpy.utilities.remove_ros_args(argv)
    if len(plain) != 2:
        print(
            "usage: python -m dosoc_ros.evaluation.bench.relay IN_TOPIC OUT_TOPIC [--ros-args ...]",
            file=sys.stderr,
        )
        return 2
    return run_node("relay", lambda: Relay(plain[0], plain[1]), argv)


if __name__ == "__main__":
    raise SystemExit(main())
