"""What the EKF node publishes, built from one filter step: output table, pack state, status.

``battery/ekf/output`` carries every cell's row (:data:`~dosoc_ros.ros.messages.EKF_COLUMNS`)
so the residual node needs no second subscription; ``battery/ekf/state`` is the pack view,
the lowest SOC of the accepted cells, because a series string is empty when its weakest
cell is.
"""

from __future__ import annotations

import math

import numpy as np
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.data.cell_sync import PackSample
from dosoc_ros.estimation.stream import StreamStep
from dosoc_ros.ros import diagnostics, messages
from dosoc_ros.units import NS_PER_S


def output_msg(
    meas: messages.Measurement,
    step: StreamStep,
    capacity_ah: np.ndarray,
    design_capacity_ah: np.ndarray,
    soc_bounds: tuple[float, float],
) -> Float64MultiArray:
    """The ``battery/ekf/output`` message of one step, one row per cell."""
    table = output_table(meas, step, capacity_ah, design_capacity_ah, soc_bounds)
    return messages.array_msg(table, messages.EKF_COLUMNS)


def output_table(
    meas: messages.Measurement,
    step: StreamStep,
    capacity_ah: np.ndarray,
    design_capacity_ah: np.ndarray,
    soc_bounds: tuple[float, float],
) -> np.ndarray:
    """The ``battery/ekf/output`` table of one step (:data:`~dosoc_ros.ros.messages.EKF_COLUMNS`),
    one float64 row per cell: what the message carries, and what the in-process residual stage reads."""
    n = meas.n_cells
    sec, nanosec = divmod(meas.stamp_ns, NS_PER_S)
    ekf = step.ekf
    columns = {
        "stamp_sec": sec,
        "stamp_nanosec": nanosec,
        "record_index": step.record_index,
        "accepted": step.accepted,
        "soc": ekf.soc,
        "soc_std": ekf.soc_std,
        "filter_soc_std": ekf.filter_soc_std,
        "vrc_v": ekf.vrc_v,
        "voltage_pred_v": ekf.voltage_pred_v,
        "innovation_v": ekf.innovation_v,
        "innovation_var_v2": ekf.innovation_var_v2,
        "soh": step.soh,
        "voltage_v": meas.voltage_v,
        "current_a": meas.current_a,
        "temperature_c": meas.temperature_c,
        "dt_s": step.dt_s,
        "capacity_ah": capacity_ah,
        "design_capacity_ah": design_capacity_ah,
        "soc_min": soc_bounds[0],
        "soc_max": soc_bounds[1],
    }
    return messages.table_array(columns, messages.EKF_COLUMNS, n)


def pack_state_msg(
    meas: messages.Measurement,
    step: StreamStep,
    capacity_ah: np.ndarray,
    design_capacity_ah: np.ndarray,
    frame_id: str,
) -> BatteryState:
    """``battery/ekf/state``: the lowest SOC of the accepted cells, cell arrays kept for a pack."""
    idx = np.flatnonzero(step.accepted)
    cell = int(idx[np.argmin(step.ekf.soc[idx])])
    out = messages.state_msg(
        messages.ns_to_stamp(meas.stamp_ns),
        float(step.ekf.soc[cell]),
        float(meas.current_a[cell]),
        meas.pack_voltage_v,
        meas.pack_temperature_c,
        float(capacity_ah[cell]),
        float(design_capacity_ah[cell]),
        frame_id=frame_id,
    )
    if meas.n_cells > 1:
        out.cell_voltage = messages.float32_field(meas.voltage_v)
        out.cell_temperature = messages.float32_field(meas.temperature_c)
    return out


def pack_measurement(sample: PackSample) -> messages.Measurement:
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


def filter_verdict(
    counters: diagnostics.StreamCounters, nis_warn: float, state_valid: bool
) -> tuple[bytes, str]:
    """Level and message of the filter's status: WARN on rejections or a high NIS, ERROR when
    the state became invalid (the next sample restarts the record)."""
    if not state_valid:
        return diagnostics.ERROR, "filter state invalid (restarting at next sample)"
    if counters.rejected_in_period or counters.messages_rejected_in_period:
        return diagnostics.WARN, f"{rejections_text(counters)} this period"
    nis_mean = counters.nis_mean
    if math.isfinite(nis_mean) and nis_mean > nis_warn:
        return diagnostics.WARN, f"mean NIS {nis_mean:.3g} above nis_warn"
    return diagnostics.OK, "filtering" if counters.accepted else "waiting for measurements"


def rejections_text(counters: diagnostics.StreamCounters) -> str:
    """This period's rejections, messages refused whole apart from cell samples (each in its own unit)."""
    parts = []
    if counters.messages_rejected_in_period:
        reason = _commonest(counters.messages_rejected)
        parts.append(f"{counters.messages_rejected_in_period} message(s) rejected whole{reason}")
    if counters.rejected_in_period:
        parts.append(f"{counters.rejected_in_period} sample(s) rejected{_commonest(counters.rejected)}")
    return " and ".join(parts)


def _commonest(reasons) -> str:
    """`` (most often so far: <reason>)`` from a counter of rejection reasons, so the status text says
    what to fix (a current limit that drops a drive's peaks, a stamp running back) without its values."""
    return f" (most often so far: {reasons.most_common(1)[0][0]})" if reasons else ""


def misfit_warning(stream, misfit_warn_v: float) -> str | None:
    """Why the model does not fit, when a cell's innovation RMS exceeds ``misfit_warn_v`` (0: never).

    The filter's voltage residual should stay near the sensor's noise; one that stays tens of
    millivolts wide for minutes says the cell profile is not this cell's (or not at this
    temperature), and its voltage corrections move the SOC by the model's error.
    """
    if misfit_warn_v <= 0.0:
        return None
    rms = np.sqrt(np.maximum(np.asarray(stream.ekf_state.innov_ms_v2, dtype=np.float64), 0.0))
    worst = int(np.argmax(rms))
    if not rms[worst] > misfit_warn_v:
        return None
    n_over = int(np.sum(rms > misfit_warn_v))
    cells = f"cell {stream.pack.cells[worst].cell_id}" + (f" and {n_over - 1} more" if n_over > 1 else "")
    return (
        f"model misfit: innovation RMS {1000 * rms[worst]:.0f} mV on {cells} (above misfit_warn_v "
        f"{1000 * misfit_warn_v:.0f} mV): the cell profile does not fit this cell; refit it (dosoc identify)"
    )


def diagnostic_values(stream, files: dict[str, str], state_note: str, sync) -> dict:
    """The key values of the EKF node's status: the first cell, the pack's weakest cell, the files."""
    state = stream.ekf_state
    values = {
        "soc": float(state.soc[0]),
        "soc_std": float(stream.soc_std[0]),
        "innovation_rms_v": float(np.sqrt(max(float(state.innov_ms_v2[0]), 0.0))),
        "soh": float(stream.soh[0]),
        "record_index": int(stream.record_index[0]),
        "gaps_clipped": stream.gaps_clipped,
        "soh_refused_records": stream.soh_refused,
        "cell_file": files["cell_file"],
        "qr_file": files["qr_file"],
        "state": state_note,
    }
    if stream.n_cells > 1:
        low = int(np.argmin(state.soc))
        values.update(
            {
                "n_cells": stream.n_cells,
                "profile_groups": len(stream.groups),
                "pack_soc": float(state.soc[low]),
                "pack_soc_cell": stream.pack.cells[low].cell_id,
                "soc_max_cell": float(np.max(state.soc)),
                "pack_file": files["pack_file"],
            }
        )
    if sync is not None:
        values["stamps_incomplete"] = sync.incomplete
    if (online := stream.online_soh) is not None:
        values["online_soh"] = float(online[0][0])
        values["online_soh_std"] = float(online[1][0])
    if np.any(np.asarray(state.p22) > 0.0):  # a profile with hysteresis: where between the branches
        values["hysteresis_state"] = float(state.hyst[0])
        values["hysteresis_state_std"] = float(np.sqrt(max(float(state.p22[0]), 0.0)))
    return values
