"""``ekf_node``: the DO-EKF on live measurements (the same filter code as ``dosoc estimate``).

Subscribes ``battery/measurement`` (BatteryState; a pack lists its cells in
``cell_voltage[]``/``cell_temperature[]``), or with ``measurement_mode: cell_topics`` one
BatteryState per cell on ``battery/cell_<i>/measurement``, joined by stamp
(:mod:`dosoc_ros.data.cell_sync`). Every cell of a pack is filtered in the same step;
``pack_file`` gives cells their own profile, SOH and initial SOC
(:mod:`dosoc_ros.cell.pack`). Every accepted sample produces, with the measurement's
stamp:

- ``battery/ekf/state`` (BatteryState): ``percentage`` = DO-EKF SOC (of a pack: its lowest
  cell), V/I/T copied, capacity from the causal SOH;
- ``battery/ekf/output`` (Float64MultiArray, layout in :data:`~dosoc_ros.ros.messages.EKF_COLUMNS`):
  one row per cell with the stamp, filter outputs (SOC, its std, V_rc, predicted voltage,
  innovation and its variance), SOH, the measured V, I (positive on discharge), T, the
  interval used and the record index: everything the residual node needs, so it needs no
  second subscription and no stamp alignment.

Samples are screened, records cut and SOH computed by :class:`~dosoc_ros.estimation.stream.EkfStream`.
The cell profile and Q/R file are loaded at start; a missing, corrupt or mismatched file
stops the node with a message naming the file. With ``state_file`` set the filter state is
saved on shutdown (and periodically) and restored at start.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.cell.pack import PackSpec, load_pack_file
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.cell_sync import PackSample, StampSync
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation.pipeline import Pipeline, load_pipeline
from dosoc_ros.estimation.stream import EkfStream, StateMismatchError, StreamStep
from dosoc_ros.files import FileFormatError, dump_yaml, load_yaml_mapping
from dosoc_ros.paths import resolve
from dosoc_ros.ros import diagnostics, messages, qos, topics
from dosoc_ros.ros.parameters import ParamSpec, declare_parameters, run_node
from dosoc_ros.units import NS_PER_S

CELL_COUNT_MISMATCH = "cell count mismatch"
LATE_SAMPLE = "late for its stamp (already filtered without it)"
MEASUREMENT_MODES = ("pack", "cell_topics")


PARAMETERS = [
    ParamSpec(
        "cell_file",
        "params/nasa/cell.yaml",
        "cell profile YAML (relative paths also resolve in the package share)",
    ),
    ParamSpec(
        "qr_file", "params/nasa/qr.yaml", "optimised Q/R YAML of dosoc train qr; empty: the paper's theta0"
    ),
    ParamSpec(
        "n_cells",
        1,
        "cells of the pack (1: voltage/temperature; more: cell_voltage[]); with pack_file: its count",
        low=1,
        high=1024,
    ),
    ParamSpec(
        "pack_file",
        "",
        "YAML with per-cell profile, SOH and initial SOC (dosoc_ros.cell.pack); empty: identical cells",
    ),
    ParamSpec(
        "measurement_mode",
        "pack",
        "pack: one BatteryState per pack on battery/measurement; "
        "cell_topics: one per cell on battery/cell_<i>/measurement",
        choices=MEASUREMENT_MODES,
    ),
    ParamSpec(
        "cell_sync_queue",
        10,
        "cell_topics: stamps waiting for missing cells; beyond this the oldest is filtered without them",
        low=1,
        high=10000,
    ),
    ParamSpec(
        "reinit_gap_s",
        600.0,
        "a stamp gap longer than this starts a new record (cell rested: filter from OCV)",
        low=1e-3,
        high=1e7,
    ),
    ParamSpec(
        "soh",
        0.0,
        "fixed SOH for every record; 0: causal SOH (previous record's discharged Ah / capacity)",
        low=0.0,
        high=2.0,
    ),
    ParamSpec(
        "voltage_margin_v",
        1.6,
        "samples outside the OCV table's voltage range by more than this are dropped, V",
        low=0.0,
        high=100.0,
    ),
    ParamSpec(
        "current_max_abs_a", 10.0, "samples with |current| above this are dropped, A", low=1e-3, high=1e5
    ),
    ParamSpec(
        "measurement_qos",
        "reliable",
        "subscription QoS of battery/measurement",
        choices=qos.MEASUREMENT_QOS_CHOICES,
    ),
    ParamSpec("state_file", "", "save the filter state here on shutdown and restore it at start; empty: off"),
    ParamSpec(
        "state_save_period_s",
        60.0,
        "also save the state this often, s; 0: only on shutdown",
        low=0.0,
        high=86400.0,
    ),
    ParamSpec("diagnostics_period_s", 1.0, "period of the /diagnostics status, s", low=0.01, high=3600.0),
    ParamSpec(
        "nis_warn",
        25.0,
        "WARN when the period's mean normalised innovation squared exceeds this",
        read_only=False,
        low=0.0,
        high=1e12,
    ),
    ParamSpec("frame_id", "", "header.frame_id of the published messages (the measurement's when empty)"),
]


def load_filter_files(cell_file: str, qr_file: str) -> Pipeline:
    """Profile and Q/R file as a filter-only pipeline; a bad or mismatched file raises naming it.

    Mismatch: a Q/R file records the profile it was optimised with (``cell_profile``); when
    that file can be read and its profile name differs from ``cell_file``'s, the pair is refused.
    """
    cell_path = resolve(cell_file)
    qr_path = resolve(qr_file) if qr_file else None
    pipeline = load_pipeline(str(cell_path), str(qr_path) if qr_path else None)
    if qr_path is not None:
        fitted_for = load_yaml_mapping(qr_path, "Q/R file").get("cell_profile")
        if isinstance(fitted_for, str) and resolve(fitted_for).is_file():
            expected = CellProfile.load(resolve(fitted_for)).name
            if expected != pipeline.profile.name:
                raise FileFormatError(
                    f"Q/R file {qr_path} was optimised for cell profile {fitted_for!r} "
                    f"(name {expected!r}), but cell_file {cell_path} is {pipeline.profile.name!r}"
                )
    return pipeline


def load_pack(pack_file: str, cell_file: str, n_cells: int, pipeline: Pipeline) -> PackSpec:
    """The node's cells: the pack file's (count must match ``n_cells`` unless that is 1), else identical."""
    if not pack_file:
        return PackSpec.uniform(pipeline.profile, n_cells)
    pack = load_pack_file(resolve(pack_file), default_cell_file=cell_file)
    if n_cells not in (1, pack.n_cells):
        raise FileFormatError(
            f"pack file {resolve(pack_file)}: field cells lists {pack.n_cells} cells, "
            f"parameter n_cells is {n_cells}"
        )
    return pack


class EkfNode(Node):
    """DO-EKF SOC of every measurement, with causal SOH and record tracking, for one cell or a pack."""

    def __init__(self, **kwargs) -> None:
        super().__init__("ekf_node", **kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        p = self.params
        try:
            pipeline = load_filter_files(p["cell_file"], p["qr_file"])
            pack = load_pack(p["pack_file"], p["cell_file"], p["n_cells"], pipeline)
        except (FileFormatError, OSError, ValueError) as exc:
            self.get_logger().fatal(f"cannot start: {exc}")
            raise
        profile = pipeline.profile
        limits = ScreenLimits.around_ocv(
            profile.ocv.v_min, profile.ocv.v_max, p["voltage_margin_v"], p["current_max_abs_a"]
        )
        self.stream = EkfStream(
            pipeline,
            pack.n_cells,
            limits,
            p["reinit_gap_s"],
            fixed_soh=p["soh"] if p["soh"] > 0 else None,
            pack=pack,
        )
        self.counters = diagnostics.StreamCounters()
        self.state_note = "fresh start"
        self.last_step: StreamStep | None = None
        self.last_period_ns = self.get_clock().now().nanoseconds
        if p["state_file"]:
            self._restore_state(Path(p["state_file"]))

        self.state_pub = self.create_publisher(BatteryState, topics.EKF_STATE, qos.stream_qos())
        self.output_pub = self.create_publisher(Float64MultiArray, topics.EKF_OUTPUT, qos.stream_qos())
        self.diag_pub = self.create_publisher(
            diagnostics.DiagnosticArray, topics.DIAGNOSTICS, qos.diagnostics_qos()
        )
        sub_qos = qos.measurement_subscription_qos(p["measurement_qos"])
        self.sync: StampSync | None = None
        if p["measurement_mode"] == "cell_topics":
            self.sync = StampSync(pack.n_cells, p["cell_sync_queue"])
            self.subscriptions_by_cell = [
                self.create_subscription(
                    BatteryState,
                    topics.cell_measurement(i),
                    lambda msg, cell=i: self.on_cell_measurement(cell, msg),
                    sub_qos,
                )
                for i in range(pack.n_cells)
            ]
            where = f"{pack.n_cells} cell topics {self.subscriptions_by_cell[0].topic_name} ..."
        else:
            self.subscription = self.create_subscription(
                BatteryState, topics.MEASUREMENT, self.on_measurement, sub_qos
            )
            where = self.subscription.topic_name
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics)
        if p["state_file"] and p["state_save_period_s"] > 0:
            self.create_timer(p["state_save_period_s"], self.save_state)
        cells = f"{pack.n_cells} cell(s), {len(self.stream.groups)} profile group(s)"
        self.get_logger().info(
            f"DO-EKF on {where}: {cells}, cell {profile.name!r} "
            f"from {resolve(p['cell_file'])}, Q/R {resolve(p['qr_file']) if p['qr_file'] else 'theta0'}"
            f"{', pack ' + str(resolve(p['pack_file'])) if p['pack_file'] else ''}; {self.state_note}"
        )

    def on_measurement(self, msg: BatteryState) -> None:
        """Screen and filter one (pack) measurement; publish the estimate if any cell accepted it."""
        try:
            meas = messages.measurement_from_msg(msg)
        except ValueError as exc:
            self._reject_all(f"malformed message ({exc})")
            return
        if meas.n_cells != self.stream.n_cells:
            self._reject_all(CELL_COUNT_MISMATCH)
            return
        self._process(meas, None, msg.header.frame_id)

    def on_cell_measurement(self, cell: int, msg: BatteryState) -> None:
        """One cell's measurement (cell_topics mode): filtered once every cell of its stamp is in."""
        try:
            meas = messages.measurement_from_msg(msg)
        except ValueError as exc:
            self.counters.count(False, f"malformed message ({exc})")
            return
        if meas.n_cells != 1:
            self.counters.count(False, CELL_COUNT_MISMATCH)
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
            self.counters.count(False, LATE_SAMPLE)
            return
        for sample in released:
            self._process(_pack_measurement(sample), sample.present, msg.header.frame_id)

    def _process(self, meas: messages.Measurement, present: np.ndarray | None, frame_id: str) -> None:
        step = self.stream.step(
            meas.stamp_ns, meas.current_a, meas.voltage_v, meas.temperature_c, meas.full, present
        )
        for ok, reason, nis in zip(step.accepted, step.reasons, step.ekf.nis, strict=True):
            self.counters.count(bool(ok), reason, float(nis) if ok else None)
        if not step.accepted.any():
            return
        valid = self.stream.ekf_state.is_valid()
        if not valid.all():
            self.get_logger().error("filter state became invalid; the next sample restarts the record")
            self.stream.restart(~valid)
        self.last_step = step
        frame_id = self.params["frame_id"] or frame_id
        self.output_pub.publish(self._output_msg(meas, step))
        self.state_pub.publish(self._state_msg(meas, step, frame_id))

    def _reject_all(self, reason: str) -> None:
        for _ in range(self.stream.n_cells):
            self.counters.count(False, reason)

    def _output_msg(self, meas: messages.Measurement, step: StreamStep) -> Float64MultiArray:
        n = self.stream.n_cells
        sec, nanosec = divmod(meas.stamp_ns, NS_PER_S)
        capacity, design = self.stream.capacities()
        lo, hi = self.stream.soc_bounds
        ekf = step.ekf
        columns = {
            "stamp_sec": np.full(n, sec),
            "stamp_nanosec": np.full(n, nanosec),
            "record_index": step.record_index,
            "accepted": step.accepted.astype(np.float64),
            "soc": ekf.soc,
            "soc_std": ekf.soc_std,
            "vrc_v": ekf.vrc_v,
            "voltage_pred_v": ekf.voltage_pred_v,
            "innovation_v": ekf.innovation_v,
            "innovation_var_v2": ekf.innovation_var_v2,
            "soh": step.soh,
            "voltage_v": meas.voltage_v,
            "current_a": meas.current_a,
            "temperature_c": meas.temperature_c,
            "dt_s": step.dt_s,
            "capacity_ah": capacity,
            "design_capacity_ah": design,
            "soc_min": np.full(n, lo),
            "soc_max": np.full(n, hi),
        }
        return messages.ekf_output_msg(columns)

    def _state_msg(self, meas: messages.Measurement, step: StreamStep, frame_id: str) -> BatteryState:
        """Pack view: the lowest SOC of the accepted cells (a string is limited by its weakest cell)."""
        idx = np.flatnonzero(step.accepted)
        cell = int(idx[np.argmin(step.ekf.soc[idx])])
        capacity, design = self.stream.capacities()
        out = messages.state_msg(
            messages.ns_to_stamp(meas.stamp_ns),
            float(step.ekf.soc[cell]),
            float(meas.current_a[cell]),
            meas.pack_voltage_v,
            meas.pack_temperature_c,
            float(capacity[cell]),
            float(design[cell]),
            frame_id=frame_id,
        )
        if self.stream.n_cells > 1:
            out.cell_voltage = meas.voltage_v.tolist()
            out.cell_temperature = meas.temperature_c.tolist()
        return out

    def diagnostic_status(self) -> diagnostics.DiagnosticStatus:
        """The filter's health now: rates, rejections by reason, NIS, state."""
        now_ns = self.get_clock().now().nanoseconds
        period_s = max((now_ns - self.last_period_ns) * 1e-9, 1e-9)
        c = self.counters
        values = c.period_values(period_s)
        state = self.stream.ekf_state
        values.update(
            {
                "soc": float(state.soc[0]),
                "soc_std": float(state.soc_std[0]),
                "soh": float(self.stream.soh[0]),
                "record_index": int(self.stream.record_index[0]),
                "gaps_clipped": self.stream.gaps_clipped,
                "cell_file": str(resolve(self.params["cell_file"])),
                "qr_file": str(resolve(self.params["qr_file"])) if self.params["qr_file"] else "theta0",
                "state": self.state_note,
            }
        )
        if self.stream.n_cells > 1:
            low = int(np.argmin(state.soc))
            values.update(
                {
                    "n_cells": self.stream.n_cells,
                    "profile_groups": len(self.stream.groups),
                    "pack_soc": float(state.soc[low]),
                    "pack_soc_cell": self.stream.pack.cells[low].cell_id,
                    "soc_max_cell": float(np.max(state.soc)),
                    "pack_file": str(resolve(self.params["pack_file"]))
                    if self.params["pack_file"]
                    else "none",
                }
            )
        if self.sync is not None:
            values["stamps_incomplete"] = self.sync.incomplete
        level, message = diagnostics.OK, "filtering"
        if c.accepted == 0:
            message = "waiting for measurements"
        nis_mean = c.nis_mean
        if c.rejected_in_period:
            level = diagnostics.WARN
            message = f"{c.rejected_in_period} sample(s) rejected this period"
        elif math.isfinite(nis_mean) and nis_mean > self.get_parameter("nis_warn").value:
            level, message = diagnostics.WARN, f"mean NIS {nis_mean:.3g} above nis_warn"
        if not state.is_valid().all():
            level, message = diagnostics.ERROR, "filter state invalid (restarting at next sample)"
        return diagnostics.make_status(f"{self.get_fully_qualified_name()}: DO-EKF", level, message, values)

    def publish_diagnostics(self) -> None:
        status = self.diagnostic_status()
        self.diag_pub.publish(diagnostics.make_array(self.get_clock().now().to_msg(), [status]))
        self.counters.next_period()
        self.last_period_ns = self.get_clock().now().nanoseconds

    def _restore_state(self, path: Path) -> None:
        if not path.exists():
            self.state_note = f"fresh start (no state file {path} yet)"
            return
        try:
            self.stream.load_state_dict(load_yaml_mapping(path, "EKF state file"))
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
        if not path:
            return
        try:
            dump_yaml(path, self.stream.state_dict(), header="dosoc_ros ekf_node state (restored at start)")
        except OSError as exc:
            self.get_logger().error(f"cannot save state file {path}: {exc}")

    def destroy_node(self) -> None:
        """Save the state, then destroy."""
        self.save_state()
        super().destroy_node()


def _pack_measurement(sample: PackSample) -> messages.Measurement:
    """A stamp's per-cell samples as one measurement: string voltage = sum, temperature = hottest."""
    present = sample.present
    return messages.Measurement(
        sample.stamp_ns,
        sample.current_a,
        sample.voltage_v,
        sample.temperature_c,
        sample.full,
        float(np.sum(sample.voltage_v[present])),
        float(np.max(sample.temperature_c[present])),
    )


def main(args: list[str] | None = None) -> int:
    return run_node(EkfNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
