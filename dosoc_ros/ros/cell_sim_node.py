"""``cell_sim_node``: a replayed NASA cell or a simulated cell or pack on ``battery/measurement``.

Each sample is a BatteryState (current negative on discharge, the message's convention,
unmeasured fields NaN) stamped with the sample time, plus the truth on
``battery/soc_truth`` for evaluation only (:mod:`dosoc_ros.ros.sim_outputs`). The source
comes from :mod:`dosoc_ros.data.simulation_setup`. A timer on the node clock (so
``use_sim_time`` works) publishes every sample that is due, the playback clock running
``rate_factor`` times faster, at most ``max_burst`` per tick; a stamp is the node-clock time
of the first tick plus the sample's time in the data. Playing starts once
``battery/measurement`` has ``wait_for_subscribers`` matched subscriptions and every topic of
``wait_for_topics`` a subscriber in the graph, then ``WAIT_SETTLE_S`` more so that their
publishers in other processes have matched them too (``wait_timeout_s`` at most, 0: no limit).
"""

from __future__ import annotations

import math
import sys
import time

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
#: After every ``wait_for_topics`` topic has a subscriber in this node's view of the graph, how
#: long to wait before playing: the other processes' publishers match those subscribers a moment
#: after (a one-process estimator publishes its EKF topics only while they are matched).
WAIT_SETTLE_S = 0.5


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
        self.wait_topics = [self.resolve_topic_name(t) for t in p["wait_for_topics"] or ()]
        timeout_s = p["wait_timeout_s"]
        self.wait_deadline = time.monotonic() + timeout_s if timeout_s > 0 else None
        self.ready_since: float | None = None
        self.published = 0
        self.published_in_period = 0
        self.finished = False
        #: Done once the playback has published its last sample (what ``main`` waits on with
        #: ``at_end: exit``).
        self.played = Future()
        self.timer = self.create_timer(1.0 / p["timer_rate_hz"], self.on_tick)
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)
        cells = "a cell" if p["n_cells"] == 1 else f"a pack of {p['n_cells']} cells"
        self.get_logger().info(f"simulating {cells} ({p['source']}) on {self.measurement_pub.topic_name}")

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
            if not self._ready_to_start():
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

    def _ready_to_start(self) -> bool:
        """Whether the subscribers waited for are there, or ``wait_timeout_s`` has passed."""
        missing = [t for t in self.wait_topics if self.count_subscribers(t) < 1]
        ready = self._subscribers() >= self.params["wait_for_subscribers"] and not missing
        now = time.monotonic()
        if not ready:
            self.ready_since = None
        elif not self.wait_topics:
            return True
        elif self.ready_since is None:
            self.ready_since = now
        elif now - self.ready_since >= WAIT_SETTLE_S:
            return True
        if self.wait_deadline is None or now < self.wait_deadline:
            return False
        if not ready:
            self.get_logger().warning(
                f"starting after wait_timeout_s {self.params['wait_timeout_s']:g} s with "
                f"{self._subscribers()} of {self.params['wait_for_subscribers']} measurement subscriber(s)"
                + (f"; no subscriber on {', '.join(missing)}" if missing else "")
            )
        return True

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
