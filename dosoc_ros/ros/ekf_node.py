"""``ekf_node``: the DO-EKF on live measurements (the same filter code as ``dosoc estimate``).

Subscribes ``battery/measurement`` (one BatteryState per pack; ``cell_voltage[]`` lists the
cells), or with ``measurement_mode: cell_topics`` one BatteryState per cell on
``battery/cell_<i>/measurement``, joined by stamp (:mod:`dosoc_ros.data.cell_sync`). Every
accepted sample gives, with the measurement's stamp, ``battery/ekf/state`` (the pack's
lowest DO-EKF SOC) and ``battery/ekf/output`` (one row per cell: everything the residual
node needs), built in :mod:`dosoc_ros.ros.ekf_outputs`, each only while it has a subscriber
(the topics are volatile: a reader that joins later gets nothing older either).

Screening, records and SOH are :class:`~dosoc_ros.estimation.stream.EkfStream`'s; the
files are checked by :mod:`dosoc_ros.estimation.filter_files`, and a bad one stops the node
naming it. With ``state_file`` set the filter state is saved on shutdown (and periodically)
and restored at start.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSPolicyKind
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.data.cell_sync import StampSync
from dosoc_ros.data.screening import ScreenLimits, current_limit_a
from dosoc_ros.data.stamp_gaps import StampGapMonitor
from dosoc_ros.estimation.capacity import CapacitySettings
from dosoc_ros.estimation.filter_files import load_filter_files, load_pack
from dosoc_ros.estimation.stream import EkfStream, StateMismatchError
from dosoc_ros.files import FileFormatError, dump_yaml, load_yaml_mapping
from dosoc_ros.paths import resolve
from dosoc_ros.ros import diagnostics, ekf_outputs, messages, node_parameters, qos, topics, wait_set
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.parameters import declare_parameters
from dosoc_ros.ros.temperature_range import TemperatureRangeMonitor

CELL_COUNT_MISMATCH = "cell count mismatch"
LATE_SAMPLE = "late for its stamp (already filtered without it)"
PARAMETERS = node_parameters.EKF_NODE


class EkfWork:
    """What ekf_node does, in the four steps of :mod:`dosoc_ros.ros.managed`; mixed into a node
    (plain or lifecycle) that has declared :data:`PARAMETERS` as ``self.params``."""

    #: Callbacks of the same process given every ``battery/ekf/output`` in memory, before it is
    #: published (:mod:`dosoc_ros.ros.estimator_node`: the residual stage): its columns by name,
    #: float64 views of the very table the message carries, so a sink reads exactly what a
    #: subscriber unpacks (:func:`~dosoc_ros.ros.messages.table_from_msg`), without the message.
    output_sinks: tuple[Callable[[dict[str, np.ndarray]], None], ...] = ()

    def add_output_sink(self, sink: Callable[[dict[str, np.ndarray]], None]) -> None:
        """Hand every EKF output's columns to ``sink`` too, by a direct call (no DDS hop, no message);
        it is still published for the topic's subscribers."""
        self.output_sinks = (*self.output_sinks, sink)

    def configure_work(self, make_publisher) -> None:
        """Load and validate the files, build the filter, restore the state file, create the publishers."""
        make_publisher = wait_set.quiet_publishers(make_publisher)
        p = self.params
        pipeline = load_filter_files(p["cell_file"], p["qr_file"], p["estimator"])
        pack = load_pack(p["pack_file"], p["cell_file"], p["n_cells"], pipeline)
        profile = pipeline.profile
        self.files = {
            "cell_file": str(resolve(p["cell_file"])),
            "qr_file": str(resolve(p["qr_file"])) if p["qr_file"] else "theta0",
        }
        if pack.n_cells > 1:
            self.files["pack_file"] = str(resolve(p["pack_file"])) if p["pack_file"] else "none"
        if not p["temperature_min_c"] < p["temperature_max_c"]:
            raise ValueError(
                f"temperature_min_c ({p['temperature_min_c']:g}) must be below temperature_max_c "
                f"({p['temperature_max_c']:g})"
            )
        limits = ScreenLimits.around_ocv(
            profile.ocv_surface.v_min,
            profile.ocv_surface.v_max,
            p["voltage_margin_v"],
            current_limit_a(p["current_max_abs_a"], profile.capacity_ah),
            (p["temperature_min_c"], p["temperature_max_c"]),
        )
        self.stream = EkfStream(
            pipeline,
            pack.n_cells,
            limits,
            p["reinit_gap_s"],
            fixed_soh=p["soh"] if p["soh"] > 0 else None,
            pack=pack,
            capacity=CapacitySettings() if p["online_capacity"] else None,
        )
        self.profile_name = profile.name
        #: A pack message (several cells) refused whole counts once, not once per cell.
        self.counters = diagnostics.StreamCounters(
            whole_messages=pack.n_cells > 1 and p["measurement_mode"] != "cell_topics"
        )
        self.temperature_range = TemperatureRangeMonitor(profile)
        #: Cell samples whose unmeasured temperature was taken as ``assumed_temperature_c``.
        self.temperature_assumed = 0
        #: Why a publisher of the measurements cannot reach this node (its QoS), once one tried.
        self.incompatible_qos: str | None = None
        self.state_note = "fresh start"
        self.last_period_ns = self.get_clock().now().nanoseconds
        if p["state_file"]:
            self._restore_state(Path(p["state_file"]))
        self.state_pub = make_publisher(BatteryState, topics.EKF_STATE, qos.stream_qos())
        self.output_pub = make_publisher(Float64MultiArray, topics.EKF_OUTPUT, qos.stream_qos())
        #: The battery/ekf/output message, filled again for every sample (publishing copies it out).
        self.output_out = Float64MultiArray()
        self.diag_pub = make_publisher(diagnostics.DiagnosticArray, topics.DIAGNOSTICS, qos.diagnostics_qos())
        self.sync: StampSync | None = None
        if p["measurement_mode"] == "cell_topics":
            self.sync = StampSync(pack.n_cells, p["cell_sync_queue"])
        n_inputs = pack.n_cells if self.sync is not None else 1
        #: Per input, what an unmeasured temperature reads as: the last measured (one value, or
        #: one per cell of a pack message), ``assumed_temperature_c`` before any.
        self.temperature_fallback: list[float | np.ndarray] = [p["assumed_temperature_c"]] * n_inputs
        self.gaps = [
            StampGapMonitor(
                messages.seconds_to_ns(p["expected_period_s"]), messages.seconds_to_ns(p["reinit_gap_s"])
            )
            for _ in range(n_inputs)
        ]

    def activate_work(self) -> None:
        """Subscribe to the measurements; start the diagnostics and state-save timers."""
        p = self.params
        n_cells = self.stream.n_cells
        sub_qos = qos.measurement_subscription_qos(p["measurement_qos"])
        events = SubscriptionEventCallbacks(incompatible_qos=self._on_incompatible_qos)
        if self.sync is not None:
            self.inputs = [
                self.create_subscription(
                    BatteryState,
                    topics.cell_measurement(i),
                    lambda msg, cell=i: self.on_cell_measurement(cell, msg),
                    sub_qos,
                    event_callbacks=events,
                )
                for i in range(n_cells)
            ]
            where = f"{n_cells} cell topics {self.inputs[0].topic_name} ..."
        else:
            self.inputs = [
                self.create_subscription(
                    BatteryState, topics.MEASUREMENT, self.on_measurements, sub_qos, event_callbacks=events
                )
            ]
            where = self.inputs[0].topic_name
        self.timers_up = [self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)]
        if p["state_file"] and p["state_save_period_s"] > 0:
            self.timers_up.append(self.create_timer(p["state_save_period_s"], self.save_state))
        cells = f"{n_cells} cell(s), {len(self.stream.groups)} profile group(s)"
        files = ", ".join(f"{k} {v}" for k, v in self.files.items())
        self.get_logger().info(
            f"{p['estimator']} on {where}: {cells}, {self.profile_name!r}; {files}; {self.state_note}"
        )

    def deactivate_work(self) -> None:
        """Stop the subscriptions and timers, then save the state file."""
        for sub in self.inputs:
            self.destroy_subscription(sub)
        for timer in self.timers_up:
            self.destroy_timer(timer)
        self.inputs, self.timers_up = [], []
        self.save_state()

    def cleanup_work(self) -> None:
        """Destroy the publishers and free the filter."""
        for name in ("state_pub", "output_pub", "diag_pub"):
            if (pub := getattr(self, name, None)) is not None:
                self.destroy_publisher(pub)
            setattr(self, name, None)
        self.stream = None
        self.sync = None

    @property
    def subscription(self):
        """The pack measurement subscription (``measurement_mode: pack``)."""
        return self.inputs[0] if self.sync is None else None

    @property
    def subscriptions_by_cell(self) -> list:
        """The per-cell subscriptions (``measurement_mode: cell_topics``)."""
        return self.inputs if self.sync is not None else []

    def on_measurements(self, msg: BatteryState) -> None:
        """The pack subscription's callback: ``msg``, then the measurements already queued behind it
        (:func:`~dosoc_ros.ros.wait_set.take_waiting`), each as :meth:`on_measurement` does it.

        Per-cell topics (``cell_topics``) take one message per callback: their stamps are joined
        across the topics, and one topic's backlog taken at once would outrun the others'.
        """
        self.on_measurement(msg)
        for queued in wait_set.take_waiting(self.inputs[0]):
            self.on_measurement(queued)

    def on_measurement(self, msg: BatteryState) -> None:
        """Screen and filter one (pack) measurement; publish the estimate if any cell accepted it."""
        if stamp_ns := messages.stamp_to_ns(msg.header.stamp):  # an unstamped one is refused below
            self.gaps[0].add(stamp_ns)
        try:
            meas = self._measurement(msg, 0)
        except ValueError as exc:
            self._reject_all(f"malformed message ({exc})")
            return
        if meas.n_cells != self.stream.n_cells:
            self._reject_all(CELL_COUNT_MISMATCH)
            return
        self._process(meas, None, msg.header.frame_id)

    def on_cell_measurement(self, cell: int, msg: BatteryState) -> None:
        """One cell's measurement (cell_topics mode): filtered once every cell of its stamp is in."""
        if stamp_ns := messages.stamp_to_ns(msg.header.stamp):
            self.gaps[cell].add(stamp_ns)
        try:
            meas = self._measurement(msg, cell)
        except ValueError as exc:
            self.counters.reject_message(f"malformed message ({exc})")
            return
        if meas.n_cells != 1:
            self.counters.reject_message(CELL_COUNT_MISMATCH)
            return
        released = self.sync.add(
            cell,
            meas.stamp_ns,
            float(meas.current_a[0]),
            float(meas.voltage_v[0]),
            float(meas.temperature_c[0]),
            bool(meas.full[0]),
        )
        if released is None:
            self.counters.reject_message(LATE_SAMPLE)
            return
        for sample in released:
            self._process(ekf_outputs.pack_measurement(sample), sample.present, msg.header.frame_id)

    def _measurement(self, msg: BatteryState, source: int) -> messages.Measurement:
        """``msg`` (from input ``source``: the pack topic, or a cell's topic) read as a measurement.

        An unmeasured (NaN) temperature reads as the cell's last measured one, or before any as
        ``assumed_temperature_c``: counted, and said once in the log (a BMS without a sensor
        sends NaN with every sample).
        """
        meas = messages.measurement_from_msg(msg, self.temperature_fallback[source])
        if meas.assumed_temperatures:
            if not self.temperature_assumed:
                self.get_logger().warning(
                    "battery/measurement leaves the temperature unmeasured (NaN): the filter takes the "
                    "last measured one, or before any assumed_temperature_c = "
                    f"{self.params['assumed_temperature_c']:g} degC (counted in /diagnostics as "
                    "temperature_assumed)"
                )
            self.temperature_assumed += meas.assumed_temperatures
        if meas.n_cells > 1:
            if meas.n_cells == self.stream.n_cells:  # a message of another size is refused anyway
                self.temperature_fallback[source] = meas.temperature_c
        elif meas.pack_temperature_c == meas.pack_temperature_c:  # measured (not NaN), on floats
            self.temperature_fallback[source] = meas.pack_temperature_c
        return meas

    def _process(self, meas: messages.Measurement, present: np.ndarray | None, frame_id: str) -> None:
        self.temperature_range.add(meas.temperature_c)
        step = self.stream.step(
            meas.stamp_ns, meas.current_a, meas.voltage_v, meas.temperature_c, meas.full, present
        )
        self.counters.count_step(step.accepted, step.reasons, step.ekf.nis)
        if not step.accepted.any():
            return
        valid = self.stream.ekf_state.is_valid()
        if not valid.all():
            self.get_logger().error("filter state became invalid; the next sample restarts the record")
            self.stream.restart(~valid)
        capacity, design = self.stream.capacities()
        table = ekf_outputs.output_table(meas, step, capacity, design, self.stream.soc_bounds)
        if self.output_sinks:  # first: the in-process residual stage waits on nothing else
            columns = messages.table_columns(table, messages.EKF_COLUMNS)
            for sink in self.output_sinks:
                sink(columns)
        # A topic nobody subscribes to is not built (its QoS is volatile: a later reader would
        # not get this sample anyway); the one-process estimator's EKF output often has none.
        if self.output_pub.get_subscription_count():
            self.output_pub.publish(messages.array_msg(table, messages.EKF_COLUMNS, self.output_out))
        if self.state_pub.get_subscription_count():
            frame_id = self.params["frame_id"] or frame_id
            self.state_pub.publish(ekf_outputs.pack_state_msg(meas, step, capacity, design, frame_id))

    def _on_incompatible_qos(self, event) -> None:
        """A publisher whose QoS this subscription cannot match (a best-effort sensor stream against
        the default reliable one): none of its messages arrive, so /diagnostics says why."""
        self.incompatible_qos = (
            f"a publisher of the measurements offers a QoS incompatible with measurement_qos "
            f"'{self.params['measurement_qos']}' ({QoSPolicyKind(event.last_policy_kind).name.lower()}; "
            f"{event.total_count} so far): its samples never arrive; set measurement_qos to match it"
        )

    def _reject_all(self, reason: str) -> None:
        """A (pack) message refused before the filter: one rejection, not one per cell."""
        self.counters.reject_message(reason)

    def publish_diagnostics(self) -> None:
        """The filter's health this period: rates, rejections by reason, NIS, state, files."""
        now = self.get_clock().now()
        values = self.counters.period_values(max((now.nanoseconds - self.last_period_ns) * 1e-9, 1e-9))
        values.update(ekf_outputs.diagnostic_values(self.stream, self.files, self.state_note, self.sync))
        values["temperature_assumed"] = self.temperature_assumed
        values.update(self.temperature_range.values())
        state = self.stream.ekf_state
        nis_warn = self.get_parameter("nis_warn").value
        level, message = ekf_outputs.filter_verdict(self.counters, nis_warn, bool(state.is_valid().all()))
        values.update(diagnostics.loss_values(self.gaps))
        warning = diagnostics.loss_warning(self.gaps, self.get_parameter("loss_warn_fraction").value)
        level, message = diagnostics.with_warning(level, message, warning)
        if self.incompatible_qos and not self.counters.arrived_in_period:
            level, message = diagnostics.with_warning(level, message, self.incompatible_qos)
        if self.counters.received_in_period > self.counters.rejected_in_period:  # a stale RMS says nothing
            misfit = ekf_outputs.misfit_warning(self.stream, self.get_parameter("misfit_warn_v").value)
            level, message = diagnostics.with_warning(level, message, misfit)
        level, message = diagnostics.with_warning(level, message, self.temperature_range.warning())
        name = f"{self.get_fully_qualified_name()}: {self.params['estimator']}"
        status = diagnostics.make_status(name, level, message, values, self.params["hardware_id"])
        self.diag_pub.publish(diagnostics.make_array(now.to_msg(), [status]))
        self.counters.next_period()
        self.temperature_range.next_period()
        diagnostics.next_loss_period(self.gaps)
        self.last_period_ns = self.get_clock().now().nanoseconds

    def _restore_state(self, path: Path) -> None:
        if not path.exists():
            self.state_note = f"fresh start (no state file {path} yet)"
            return
        try:
            self.stream.load_state_dict(load_yaml_mapping(path, "EKF state file"))
        except UnicodeDecodeError as exc:
            self.state_note = f"fresh start: state file {path} ignored (not UTF-8 text: {exc.reason})"
            self.get_logger().warning(self.state_note)
            return
        except (FileFormatError, StateMismatchError) as exc:
            self.state_note = f"fresh start: state file {path} ignored ({exc})"
            self.get_logger().warning(self.state_note)
            return
        fixed = np.isfinite(self.stream.cell_soh)
        self.stream.soh[fixed] = self.stream.cell_soh[fixed]
        self.state_note = f"restored from {path} (record {int(self.stream.record_index[0])})"

    def save_state(self) -> None:
        """Write the state file atomically (no-op without ``state_file``)."""
        path = self.params["state_file"]
        if not path or getattr(self, "stream", None) is None:
            return
        try:
            dump_yaml(path, self.stream.state_dict(), header="dosoc_ros ekf_node state (restored at start)")
        except OSError as exc:
            self.get_logger().error(f"cannot save state file {path}: {exc}")


class EkfNode(EkfWork, Node):
    """DO-EKF SOC of every measurement, with causal SOH and record tracking, for one cell or a pack.

    Configured and active from construction; a bad file or value raises (the node does not start).
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("ekf_node", **kwargs)
        wait_set.drop_publisher_events(self)
        self.params = declare_parameters(self, PARAMETERS)
        self.configure_work(self.create_publisher)
        self.activate_work()

    def destroy_node(self) -> None:
        """Save the state, then destroy."""
        self.save_state()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node("ekf_node", EkfNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
