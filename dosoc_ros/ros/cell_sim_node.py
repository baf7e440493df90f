"""``cell_sim_node``: a replayed NASA cell or a simulated cell or pack on ``battery/measurement``.

Each sample is a BatteryState (current negative on discharge, the message's convention,
unmeasured fields NaN) stamped with the sample time, plus the truth on
``battery/soc_truth`` for evaluation only (:mod:`dosoc_ros.ros.sim_outputs`). The source
comes from :mod:`dosoc_ros.data.simulation_setup`. A timer on the node clock (so
``use_sim_time`` works) publishes every sample that is due, the playback clock running
``rate_factor`` times faster, at most ``max_burst`` per tick; a stamp is the node-clock time
of the first tick plus the sample's time in the data.
"""

from __future__ import annotations

import math
import sys

from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64

from dosoc_ros.data.simulation import NasaSource, SimSample, SyntheticSource
from dosoc_ros.data.simulation_setup import design_capacity_ah, make_source
from dosoc_ros.ros import diagnostics, messages, node_parameters, qos, sim_outputs, topics
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.parameters import declare_parameters

PARAMETERS = node_parameters.CELL_SIM_NODE


class CellSimNode(Node):
    """Publishes measurements (and truth) of a replayed NASA cell or a simulated ECM cell."""

    def __init__(self, **kwargs) -> None:
        super().__init__("cell_sim_node", **kwargs)
        self.params = p = declare_parameters(self, PARAMETERS)
        self.source = make_source(p)
        self.design_capacity_ah = design_capacity_ah(self.source)
        self.measurement_pub = self.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
        self.cell_pubs = []
        if p["measurement_mode"] == "cell_topics":
            self.cell_pubs = [
                self.create_publisher(BatteryState, topics.cell_measurement(i), qos.stream_qos())
                for i in range(p["n_cells"])
            ]
        self.truth_pub = self.create_publisher(BatteryState, topics.SOC_TRUTH, qos.stream_qos())
        self.diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, topics.DIAGNOSTICS, qos.diagnostics_qos()
        )
        if isinstance(self.source, SyntheticSource) and p["current_source"] == "command":
            self.create_subscription(Float64, topics.CURRENT_COMMAND, self.on_command, qos.command_qos())
        self.start_ns: int | None = None
        self.published = 0
        self.published_in_period = 0
        self.finished = False
        #: Done once the playback has published its last sample (what ``main`` waits on with
        #: ``at_end: exit``).
        self.played = Future()
        self.timer = self.create_timer(1.0 / p["timer_rate_hz"], self.on_tick)
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)
        self.get_logger().info(f"simulating a cell ({p['source']}) on {self.measurement_pub.topic_name}")

    def on_command(self, msg: Float64) -> None:
        """Current command in the BatteryState sign (negative on discharge)."""
        if math.isfinite(msg.data):
            self.source.set_command(float(messages.current_from_ros(msg.data)))
        else:
            self.get_logger().warning(f"ignored a non-finite current command ({msg.data})")

    def on_tick(self) -> None:
        """Publish the samples that are due on the playback clock (at most ``max_burst``)."""
        now_ns = self.get_clock().now().nanoseconds
        if self.start_ns is None:
            if self._subscribers() < self.params["wait_for_subscribers"]:
                return
            self.start_ns = now_ns
        play_s = (now_ns - self.start_ns) * 1e-9 * self.params["rate_factor"]
        for _ in range(self.params["max_burst"]):
            due = self.source.next_play_time_s()
            if due is None:
                self._finish()
                return
            if due > play_s:
                return
            self.publish_sample(self.source.take())

    def _subscribers(self) -> int:
        """Subscribers of the measurement topic (cell_topics: the fewest of any cell's topic)."""
        if self.cell_pubs:
            return min(pub.get_subscription_count() for pub in self.cell_pubs)
        return self.measurement_pub.get_subscription_count()

    def publish_sample(self, sample: SimSample) -> None:
        stamp_ns = self.start_ns + sample.stamp_offset_ns
        frame = self.params["frame_id"]
        msgs = sim_outputs.measurement_msgs(sample, stamp_ns, frame, per_cell=bool(self.cell_pubs))
        for pub, msg in zip(self.cell_pubs or [self.measurement_pub], msgs, strict=True):
            pub.publish(msg)
        self.truth_pub.publish(sim_outputs.truth_msg(sample, stamp_ns, self.design_capacity_ah, frame))
        self.published += 1
        self.published_in_period += 1

    def _finish(self) -> None:
        if not self.finished:
            self.finished = True
            self.timer.cancel()
            self.get_logger().info(f"playback finished: {self.published} samples published")
            self.played.set_result(self.published)

    def publish_diagnostics(self) -> None:
        values: dict[str, object] = {
            "source": self.params["source"],
            "published": self.published,
            "rate_hz": self.published_in_period / self.params["diagnostics_period_s"],
            "rate_factor": self.params["rate_factor"],
        }
        if isinstance(self.source, NasaSource):
            values.update({"nasa_cell": self.params["nasa_cell"], "samples_total": len(self.source)})
        message = "playback finished" if self.finished else "publishing"
        if self.start_ns is None:
            message = "waiting for subscribers"
        status = diagnostics.make_status(
            f"{self.get_fully_qualified_name()}: cell simulator",
            diagnostics.OK,
            message,
            values,
            self.params["hardware_id"],
        )
        self.diag_pub.publish(diagnostics.make_array(self.get_clock().now().to_msg(), [status]))
        self.published_in_period = 0

    def exit_future(self) -> Future | None:
        """What ``main`` spins until: the end of the playback with ``at_end: exit``, else nothing."""
        return self.played if self.params["at_end"] == "exit" else None


def main(args: list[str] | None = None) -> int:
    return run_node("cell_sim_node", CellSimNode, args, until=CellSimNode.exit_future, linger_s=0.2)


if __name__ == "__main__":
    sys.exit(main())
