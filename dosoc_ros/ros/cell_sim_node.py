"""``cell_sim_node``: a simulated or replayed cell (or pack) publishing ``battery/measurement``.

Publishes BatteryState with voltage, current (ROS sign: negative on discharge) and
temperature, ``header.stamp`` = the sample time, every unmeasured field NaN; and the truth
(``percentage`` = reference or true SOC) on ``battery/soc_truth`` with the same stamp, for
evaluation only: no estimator subscribes to it. A synthetic pack (``n_cells`` > 1, a series
string with a seeded cell-to-cell spread) publishes one BatteryState per sample with
``cell_voltage[]``/``cell_temperature[]``, or with ``measurement_mode: cell_topics`` one
per cell on ``battery/cell_<i>/measurement``; its truth is the lowest cell's SOC, with the
true cell voltages in ``cell_voltage[]``.

A fixed-rate timer on the node clock (so ``use_sim_time`` works) publishes every sample that
is due: the playback clock runs ``rate_factor`` times faster than the node clock, at most
``max_burst`` samples per tick. The stamp of a sample is the node-clock time of the first
tick plus the sample's time in the data (see :mod:`dosoc_ros.data.simulation`).
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.data.simulation import (
    CURRENT_SOURCES,
    CellSpread,
    NasaSource,
    SensorErrors,
    SimSample,
    SyntheticSource,
)
from dosoc_ros.paths import resolve
from dosoc_ros.ros import diagnostics, messages, qos, topics
from dosoc_ros.ros.parameters import ParamSpec, declare_parameters, run_node

SOURCES = ("nasa", "synthetic")
MEASUREMENT_MODES = ("pack", "cell_topics")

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
    ParamSpec("n_cells", 1, "synthetic: cells of a series pack", low=1, high=1024),
    ParamSpec(
        "measurement_mode",
        "pack",
        "pack: one BatteryState per sample (cell_voltage[] for a pack); "
        "cell_topics: one per cell on battery/cell_<i>/measurement",
        choices=MEASUREMENT_MODES,
    ),
    ParamSpec("capacity_spread", 0.0, "synthetic pack: relative std of cell capacity", low=0.0, high=0.2),
    ParamSpec("resistance_spread", 0.0, "synthetic pack: relative std of cell R0 and R1", low=0.0, high=0.2),
    ParamSpec("soc0_spread", 0.0, "synthetic pack: std of the cells' initial SOC", low=0.0, high=0.2),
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
        self.cell_pubs = []
        if self.params["measurement_mode"] == "cell_topics":
            self.cell_pubs = [
                self.create_publisher(BatteryState, topics.cell_measurement(i), qos.stream_qos())
                for i in range(self.params["n_cells"])
            ]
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
            if p["n_cells"] != 1:
                raise ValueError(f"n_cells={p['n_cells']}: a NASA replay is one cell; packs are synthetic")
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
            n_cells=p["n_cells"],
            spread=CellSpread(p["capacity_spread"], p["resistance_spread"], p["soc0_spread"]),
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
        if self.cell_pubs:
            for pub, v, t in zip(self.cell_pubs, sample.voltage_v, sample.temperature_c, strict=True):
                pub.publish(messages.measurement_to_msg(stamp_ns, sample.current_a, v, t, frame, sample.full))
        elif sample.n_cells == 1:
            self.measurement_pub.publish(
                messages.measurement_to_msg(
                    stamp_ns,
                    sample.current_a,
                    sample.voltage_v[0],
                    sample.temperature_c[0],
                    frame,
                    sample.full,
                )
            )
        else:
            self.measurement_pub.publish(
                messages.pack_measurement_to_msg(
                    stamp_ns, sample.current_a, sample.voltage_v, sample.temperature_c, frame, sample.full
                )
            )
        self.truth_pub.publish(self._truth_msg(stamp_ns, sample))
        self.published += 1
        self.published_in_period += 1

    def _truth_msg(self, stamp_ns: int, sample: SimSample) -> BatteryState:
        """The true SOC (of a pack: its lowest cell), with the true cell voltages of a pack."""
        low = int(np.argmin(sample.soc_true))
        truth = messages.state_msg(
            messages.ns_to_stamp(stamp_ns),
            float(sample.soc_true[low]),
            sample.true_current_a,
            float(np.sum(sample.true_voltage_v)),
            float(np.max(sample.true_temperature_c)),
            float(sample.capacity_ah[low]),
            self._design_capacity_ah(),
            frame_id=self.params["frame_id"],
        )
        if sample.n_cells > 1:
            truth.cell_voltage = sample.true_voltage_v.tolist()
            truth.cell_temperature = sample.true_temperature_c.tolist()
        return truth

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
