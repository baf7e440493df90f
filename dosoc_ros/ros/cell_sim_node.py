"""``cell_sim_node``: a simulated or replayed cell publishing ``battery/measurement``.

Publishes BatteryState with voltage, current (ROS sign: negative on discharge) and
temperature, ``header.stamp`` = the sample time, every unmeasured field NaN; and the truth
(``percentage`` = reference or true SOC) on ``battery/soc_truth`` with the same stamp, for
evaluation only: no estimator subscribes to it.

A fixed-rate timer on the node clock (so ``use_sim_time`` works) publishes every sample that
is due: the playback clock runs ``rate_factor`` times faster than the node clock, at most
``max_burst`` samples per tick. The stamp of a sample is the node-clock time of the first
tick plus the sample's time in the data (see :mod:`dosoc_ros.ros.sim_sources`).
"""

from __future__ import annotations

import math

from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.paths import resolve
from dosoc_ros.ros import diagnostics, messages, qos, topics
from dosoc_ros.ros.parameters import ParamSpec, declare_parameters, run_node
from dosoc_ros.ros.sim_sources import CURRENT_SOURCES, NasaSource, SensorErrors, SimSample, SyntheticSource

SOURCES = ("nasa", "synthetic")

PARAMETERS = [
    ParamSpec("source", "nasa", "nasa: replay NASA cycles; synthetic: step the ECM live", choices=SOURCES),
    ParamSpec(
        "rate_factor", 1.0, "data seconds per node-clock second (100: 100x real time)", low=1e-3, high=1e6
    ),
    ParamSpec(
        "timer_rate_hz", 50.0, "timer frequency; each tick publishes the samples due", low=0.1, high=10000.0
    ),
    ParamSpec(
        "max_burst", 20, "most samples one tick publishes (the rest follow next tick)", low=1, high=1000
    ),
    ParamSpec(
        "record_gap_s",
        3600.0,
        "rest between records, added to the stamps (not waited for)",
        low=0.0,
        high=1e7,
    ),
    ParamSpec("frame_id", "battery", "header.frame_id of the published messages"),
    ParamSpec("nasa_cell", "B0005", "NASA cell to replay", choices=nasa.CELLS),
    ParamSpec("first_cycle", 1, "first NASA discharge cycle to replay (1-based)", low=1, high=10000),
    ParamSpec(
        "last_cycle", 0, "last NASA discharge cycle to replay (inclusive); 0: the last one", low=0, high=10000
    ),
    ParamSpec("cell_file", "params/synthetic/cell_reference.yaml", "synthetic: the true cell's profile YAML"),
    ParamSpec("current_source", "drive_cycle", "synthetic: current from", choices=CURRENT_SOURCES),
    ParamSpec("current_file", "", "synthetic, current_source csv: CSV with time_s, current_a (+ discharge)"),
    ParamSpec("sample_period_s", 1.0, "synthetic: simulated seconds between samples", low=1e-3, high=3600.0),
    ParamSpec("soc0", 0.9, "synthetic: SOC of a rested cell at the start of every record", low=0.0, high=1.0),
    ParamSpec("soh", 1.0, "synthetic: the cell's state of health", low=0.05, high=1.5),
    ParamSpec("ambient_c", 25.0, "synthetic: ambient temperature, degC", low=-40.0, high=80.0),
    ParamSpec(
        "soc_floor",
        0.05,
        "synthetic: below this SOC the cell is recharged (command: cut off)",
        low=0.0,
        high=1.0,
    ),
    ParamSpec(
        "seed", 447, "synthetic: seed of the sensor noise, bias and drive cycles", low=0, high=2**31 - 1
    ),
    ParamSpec("voltage_noise_v", 0.002, "synthetic: voltage noise std, V", low=0.0, high=1.0),
    ParamSpec("current_noise_a", 0.010, "synthetic: current noise std, A", low=0.0, high=100.0),
    ParamSpec("temperature_noise_c", 0.2, "synthetic: temperature noise std, degC", low=0.0, high=100.0),
    ParamSpec("voltage_bias_max_v", 0.003, "synthetic: voltage bias drawn in +-this, V", low=0.0, high=1.0),
    ParamSpec("current_bias_max_a", 0.020, "synthetic: current bias drawn in +-this, A", low=0.0, high=100.0),
    ParamSpec(
        "temperature_bias_max_c",
        0.5,
        "synthetic: temperature bias drawn in +-this, degC",
        low=0.0,
        high=100.0,
    ),
    ParamSpec(
        "wait_for_subscribers",
        0,
        "start only once battery/measurement has this many subscribers",
        low=0,
        high=1000,
    ),
    ParamSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status, s", low=0.01, high=3600.0),
]


class CellSimNode(Node):
    """Publishes measurements (and truth) of a replayed NASA cell or a simulated ECM cell."""

    def __init__(self, **kwargs) -> None:
        super().__init__("cell_sim_node", **kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        try:
            self.source = self._make_source()
        except (OSError, ValueError) as exc:
            self.get_logger().fatal(f"cannot start: {exc}")
            raise
        self.measurement_pub = self.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
        self.truth_pub = self.create_publisher(BatteryState, topics.SOC_TRUTH, qos.stream_qos())
        self.diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, topics.DIAGNOSTICS, qos.diagnostics_qos()
        )
        if isinstance(self.source, SyntheticSource) and self.params["current_source"] == "command":
            self.create_subscription(Float64, topics.CURRENT_COMMAND, self.on_command, qos.command_qos())
        self.start_ns: int | None = None
        self.published = 0
        self.published_in_period = 0
        self.finished = False
        self.timer = self.create_timer(1.0 / self.params["timer_rate_hz"], self.on_tick)
        self.create_timer(self.params["diagnostics_period_s"], self.publish_diagnostics)
        self.get_logger().info(
            f"simulating a cell ({self.params['source']}) on {self.measurement_pub.topic_name}"
        )

    def _make_source(self) -> NasaSource | SyntheticSource:
        p = self.params
        if p["source"] == "nasa":
            return NasaSource(p["nasa_cell"], p["first_cycle"], p["last_cycle"], p["record_gap_s"])
        errors = SensorErrors(
            p["voltage_noise_v"],
            p["current_noise_a"],
            p["temperature_noise_c"],
            p["voltage_bias_max_v"],
            p["current_bias_max_a"],
            p["temperature_bias_max_c"],
        )
        return SyntheticSource(
            CellProfile.load(resolve(p["cell_file"])),
            soc0=p["soc0"],
            soh=p["soh"],
            ambient_c=p["ambient_c"],
            sample_period_s=p["sample_period_s"],
            seed=p["seed"],
            errors=errors,
            current_source=p["current_source"],
            current_file=str(resolve(p["current_file"])) if p["current_file"] else "",
            soc_floor=p["soc_floor"],
            record_gap_s=p["record_gap_s"],
        )

    def on_command(self, msg: Float64) -> None:
        """Current command in the BatteryState sign (negative on discharge)."""
        if math.isfinite(msg.data):
            self.source.set_command(float(messages.current_from_ros(msg.data)))
        else:
            self.get_logger().warning(f"ignored a non-finite current command ({msg.data})")

    def on_tick(self) -> None:
        """Publish the samples that are due on the playback clock."""
        now_ns = self.get_clock().now().nanoseconds
        if self.start_ns is None:
            if self.measurement_pub.get_subscription_count() < self.params["wait_for_subscribers"]:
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

    def publish_sample(self, sample: SimSample) -> None:
        stamp_ns = self.start_ns + sample.stamp_offset_ns
        frame = self.params["frame_id"]
        msg = messages.measurement_to_msg(
            stamp_ns, sample.current_a, sample.voltage_v, sample.temperature_c, frame
        )
        truth = messages.state_msg(
            msg.header.stamp,
            sample.soc_true,
            sample.true_current_a,
            sample.true_voltage_v,
            sample.true_temperature_c,
            sample.capacity_ah,
            self._design_capacity_ah(),
            frame_id=frame,
        )
        self.measurement_pub.publish(msg)
        self.truth_pub.publish(truth)
        self.published += 1
        self.published_in_period += 1

    def _design_capacity_ah(self) -> float:
        if isinstance(self.source, SyntheticSource):
            return self.source.profile.capacity_ah
        return nasa.NOMINAL_CAPACITY_AH

    def _finish(self) -> None:
        if not self.finished:
            self.finished = True
            self.timer.cancel()
            self.get_logger().info(f"playback finished: {self.published} samples published")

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
            f"{self.get_fully_qualified_name()}: cell simulator", diagnostics.OK, message, values
        )
        self.diag_pub.publish(diagnostics.make_array(self.get_clock().now().to_msg(), [status]))
        self.published_in_period = 0


def main(args: list[str] | None = None) -> int:
    return run_node(CellSimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
