"""``residual_node``: the BiLSTM residual correction on the EKF node's output (DO-EKFRes).

Subscribes ``battery/ekf/output`` (one row per cell) and keeps each cell's window of causal
features (:class:`~dosoc_ros.estimation.pipeline.FeatureWindow`, what ``OnlineEstimator`` runs
offline); all cells are corrected by one batched forward pass per sample. Publishes
``battery/state`` (the pack's lowest corrected SOC) and ``battery/cell_soc`` (every cell,
built only while it has a subscriber), made in :mod:`dosoc_ros.ros.residual_outputs`. Until a
window is full, or with a missing or invalid model, the DO-EKF SOC goes out unchanged and
``/diagnostics`` says why: the node never dies on a bad model or message. In the one-process
estimator (:mod:`dosoc_ros.ros.estimator_node`) the EKF node in the same process hands each
output to :meth:`ResidualWork.take_ekf_output` instead of the subscription.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.cell.ocv import clip
from dosoc_ros.data.stamp_gaps import StampGapMonitor
from dosoc_ros.estimation.ekf import EkfOutput
from dosoc_ros.estimation.pipeline import FeatureWindow, ResidualCorrector, hold_floor
from dosoc_ros.estimation.residual_loading import gate_note, load_checked_residual
from dosoc_ros.paths import resolve
from dosoc_ros.ros import diagnostics, messages, node_parameters, qos, residual_outputs, topics, wait_set
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.parameters import declare_parameters
from dosoc_ros.units import NS_PER_S

PARAMETERS = node_parameters.RESIDUAL_NODE
#: What a hole in the battery/ekf/output stamps means: the EKF node publishes accepted samples only.
MISSING_MEANS = "missing from battery/ekf/output (lost on the way, or rejected by the EKF node)"


class ResidualWork:
    """What residual_node does, in the four steps of :mod:`dosoc_ros.ros.managed`; mixed into a
    node (plain or lifecycle) that has declared :data:`PARAMETERS` as ``self.params``."""

    #: A lifecycle node refuses to configure with a model that does not load; the plain node
    #: publishes the DO-EKF SOC with an ERROR status instead.
    refuse_bad_model = False
    #: ``False`` in the one-process estimator: no ``battery/ekf/output`` subscription, the EKF
    #: node of the same process calls :meth:`take_ekf_output` with each output instead.
    subscribe_ekf_output = True
    #: Whether EKF outputs are taken now (between activate and deactivate).
    accepting = False

    def configure_work(self, make_publisher) -> None:
        """Load and check the model, set up the health limits and counters, create the publishers."""
        make_publisher = wait_set.quiet_publishers(make_publisher)
        p = self.params
        self.limits = residual_outputs.HealthLimits(p["overheat_c"], p["cold_c"], p["end_of_life_soh"])
        self.identity = residual_outputs.BatteryIdentity(
            p["location"], p["serial_number"], p["power_supply_technology"]
        )
        self.last_soc: tuple[float, float] = (float("nan"), float("nan"))
        self.model: ResidualCorrector | None = None
        self.model_error: str | None = None
        self.model_path = str(resolve(p["model_file"])) if p["model_file"] else ""
        if self.model_path:
            self.model, self.model_error = load_checked_residual(self.model_path)
        if self.model_error and self.refuse_bad_model:
            raise ValueError(self.model_error)
        if self.model_error:
            self.get_logger().error(f"{self.model_error}; publishing the DO-EKF SOC")
        if note := gate_note(self.model, self.model_path):
            self.get_logger().warning(note)
        self.windows: FeatureWindow | None = None
        self.record_index: np.ndarray | None = None
        self.counters = diagnostics.StreamCounters()
        self.corrected = 0
        self.fallbacks = 0
        self.fallbacks_at_period_start = 0
        self.last_period_ns = self.get_clock().now().nanoseconds
        self.gaps = [StampGapMonitor(messages.seconds_to_ns(p["expected_period_s"]))]
        self.state_pub = make_publisher(BatteryState, topics.STATE, qos.stream_qos())
        #: The battery/state message, filled again for every sample (publishing copies it out).
        self.state_out = BatteryState()
        self.cell_soc_pub = make_publisher(Float64MultiArray, topics.CELL_SOC, qos.stream_qos())
        self.diag_pub = make_publisher(diagnostics.DiagnosticArray, topics.DIAGNOSTICS, qos.diagnostics_qos())

    def activate_work(self) -> None:
        """Subscribe to the EKF output (unless it comes in process) and start the diagnostics timer."""
        self.subscription = None
        source = f"{self.resolve_topic_name(topics.EKF_OUTPUT)} (in process, from the EKF node)"
        if self.subscribe_ekf_output:
            self.subscription = self.create_subscription(
                Float64MultiArray, topics.EKF_OUTPUT, self.on_ekf_output, qos.stream_qos()
            )
            source = self.subscription.topic_name
        self.diagnostics_timer = self.create_timer(
            self.params["diagnostics_period_s"], self.publish_diagnostics
        )
        self.accepting = True
        status = "no model"
        if self.model:
            floor = hold_floor(self.model)
            held = f", held where the filter's SOC std is below {100 * floor:.3g} %" if floor > 0.0 else ""
            status = f"model {self.model_path} (window {self.model.window}{held})"
        self.get_logger().info(f"residual correction on {source}: {status}")

    def deactivate_work(self) -> None:
        """Stop the subscription and timer; the windows restart (samples will have been missed)."""
        self.accepting = False
        if self.subscription is not None:
            self.destroy_subscription(self.subscription)
        self.destroy_timer(self.diagnostics_timer)
        self.subscription = self.diagnostics_timer = None
        self.windows = None
        self.record_index = None

    def cleanup_work(self) -> None:
        """Destroy the publishers and free the model."""
        for name in ("state_pub", "cell_soc_pub", "diag_pub"):
            if (pub := getattr(self, name, None)) is not None:
                self.destroy_publisher(pub)
            setattr(self, name, None)
        self.model = None
        self.windows = None

    @property
    def window_length(self) -> int:
        return int(self.model.window) if self.model is not None else 1

    def take_ekf_output(self, cols: dict[str, np.ndarray]) -> None:
        """An EKF output's columns, handed over in memory by the EKF node of the same process
        (:meth:`~dosoc_ros.ros.ekf_node.EkfWork.add_output_sink`); dropped while this node is not
        active (a lifecycle node between deactivate and activate)."""
        if self.accepting:
            self.on_ekf_columns(cols)

    def on_ekf_output(self, msg: Float64MultiArray) -> None:
        """Correct one EKF output message (all cells) and publish the estimate."""
        try:
            cols = messages.ekf_output_from_msg(msg)
        except ValueError as exc:
            self.counters.count(False, str(exc))
            return
        self.on_ekf_columns(cols)

    def on_ekf_columns(self, cols: dict[str, np.ndarray]) -> None:
        """Correct one EKF output, its columns by name (:data:`~dosoc_ros.ros.messages.EKF_COLUMNS`),
        and publish the estimate (``battery/cell_soc`` only when it has subscribers)."""
        n = len(cols["soc"])
        if self.windows is None or self.windows.n_cells != n:
            self.windows = FeatureWindow(self.model, n)
            self.record_index = np.full(n, -1.0)
        new_record = cols["record_index"] != self.record_index
        stamp_ns = int(cols["stamp_sec"][0]) * NS_PER_S + int(cols["stamp_nanosec"][0])
        any_new = bool(new_record.any())
        self.gaps[0].add(stamp_ns, new_record=any_new)
        if any_new:
            self.windows.reset(new_record)
            self.record_index = cols["record_index"].copy()
        active = cols["accepted"] > 0.5
        correction, full = self._correct(cols, active)
        soc = clip(cols["soc"] + correction, cols["soc_min"], cols["soc_max"])
        self.counters.count_cells(active, "not accepted by the EKF node")
        cell = residual_outputs.pack_cell(soc, active)
        state = residual_outputs.state_msg(
            cols, soc, active, self.limits, self.params["frame_id"], self.identity, cell, self.state_out
        )
        self.state_pub.publish(state)
        self.last_soc = (float(state.percentage), float(cols["soc_std"][cell]))
        if self.cell_soc_pub.get_subscription_count():
            self.cell_soc_pub.publish(residual_outputs.cell_soc_msg(cols, soc, correction, full))

    def _correct(self, cols: dict[str, np.ndarray], active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ekf = EkfOutput(*(cols[f] for f in EkfOutput.__dataclass_fields__))
        try:
            correction, full = self.windows.step(
                cols["current_a"],
                cols["voltage_v"],
                cols["temperature_c"],
                cols["dt_s"],
                cols["soh"],
                ekf,
                active,
            )
        except Exception as exc:  # a model that fails at run time is dropped, not fatal
            self.model_error = f"residual model {self.model_path} failed: {type(exc).__name__}: {exc}"
            self.get_logger().error(f"{self.model_error}; publishing the DO-EKF SOC from now on")
            self.model = None
            self.windows = FeatureWindow(None, len(active))
            self.record_index = np.full(len(active), -1.0)
            return np.zeros(len(active)), np.zeros(len(active), dtype=bool)
        self.fallbacks = int(getattr(self.model, "fallbacks", self.fallbacks))
        self.corrected += np.count_nonzero(full & active) if self.model is not None else 0
        return correction, full & (self.model is not None)

    def diagnostic_status(self) -> diagnostics.DiagnosticStatus:
        """Model status, window fill and rates."""
        now_ns = self.get_clock().now().nanoseconds
        values = self.counters.period_values(max((now_ns - self.last_period_ns) * 1e-9, 1e-9))
        window_fill = int(self.windows.filled.min()) if self.windows is not None else 0
        values.update(
            {
                "model_file": self.model_path or "none",
                "model_status": "loaded"
                if self.model is not None
                else (self.model_error or "not configured"),
                "window": self.window_length,
                "window_filled": window_fill,
                "corrected_samples": self.corrected,
                "fallback_corrections": self.fallbacks,
                "soc": self.last_soc[0],
                "soc_std": self.last_soc[1],
            }
        )
        fallback_note = (
            f"{self.fallbacks} correction(s) non-finite or beyond the model's clip: "
            "those samples carry the DO-EKF SOC"
        )
        if self.fallbacks >= self.params["fallback_error_count"]:
            level, message = diagnostics.ERROR, f"residual model {self.model_path}: {fallback_note}"
        elif self.model_error:
            level, message = diagnostics.ERROR, f"{self.model_error}; publishing the DO-EKF SOC"
        elif self.model is None:
            level, message = diagnostics.WARN, "no residual model configured: publishing the DO-EKF SOC"
        elif self.counters.accepted == 0:
            level, message = diagnostics.OK, "waiting for EKF output"
        elif window_fill < self.window_length:
            level = diagnostics.OK
            message = f"window filling ({window_fill}/{self.window_length}): publishing the DO-EKF SOC"
        elif self.fallbacks > self.fallbacks_at_period_start:
            level, message = diagnostics.WARN, fallback_note
        else:
            level, message = diagnostics.OK, "correcting the DO-EKF SOC"
        values.update(diagnostics.loss_values(self.gaps))
        warning = diagnostics.loss_warning(
            self.gaps, self.get_parameter("loss_warn_fraction").value, MISSING_MEANS
        )
        level, message = diagnostics.with_warning(level, message, warning)
        name = f"{self.get_fully_qualified_name()}: residual"
        return diagnostics.make_status(name, level, message, values, self.params["hardware_id"])

    def publish_diagnostics(self) -> None:
        status = self.diagnostic_status()
        self.diag_pub.publish(diagnostics.make_array(self.get_clock().now().to_msg(), [status]))
        self.counters.next_period()
        diagnostics.next_loss_period(self.gaps)
        self.fallbacks_at_period_start = self.fallbacks
        self.last_period_ns = self.get_clock().now().nanoseconds


class ResidualNode(ResidualWork, Node):
    """DO-EKFRes SOC from the EKF node's output and a TorchScript residual model.

    Configured and active from construction; a missing or invalid model gives the DO-EKF SOC.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("residual_node", **kwargs)
        wait_set.drop_publisher_events(self)
        self.params = declare_parameters(self, PARAMETERS)
        self.configure_work(self.create_publisher)
        self.activate_work()


def main(args: list[str] | None = None) -> int:
    return run_node("residual_node", ResidualNode, args)


if __name__ == "__main__":
    sys.exit(main())
