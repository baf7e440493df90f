"""The EKF node's bookkeeping around the core filter, free of ROS so it is tested on its own.

Per cell: samples are screened (:mod:`dosoc_ros.data.screening`); a rejected sample leaves
everything untouched. Records are cut from the stream: the first accepted sample, and every
sample after a stamp gap longer than ``reinit_gap_s``, starts a new record (the cell rested,
so the filter restarts from the OCV of that sample). A new record's SOH is the charge
discharged in the previous record over the profile capacity
(:func:`dosoc_ros.data.csv_table.causal_soh`, the rule of ``dosoc estimate``), unless a
fixed SOH is given. Intervals are clipped to :data:`~dosoc_ros.data.records.MAX_DT_S`, as
the core clips them. The filter is :class:`~dosoc_ros.estimation.pipeline.OnlineEstimator`.

The state (filter, SOH, record bookkeeping, last stamp) round-trips through a plain
mapping (:meth:`EkfStream.state_dict`), which the node saves as YAML.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.data.csv_table import causal_soh, discharged_ah
from dosoc_ros.data.records import MAX_DT_S
from dosoc_ros.data.screening import SampleScreen, ScreenLimits
from dosoc_ros.estimation.ekf import EkfOutput, EkfState
from dosoc_ros.estimation.pipeline import OnlineEstimator, Pipeline

NS_PER_S = 1_000_000_000
STATE_VERSION = 1
_EKF_FIELDS = tuple(EkfState.__dataclass_fields__)


class StateMismatchError(ValueError):
    """A saved state does not fit this node (other cell count, profile or format)."""


@dataclass(frozen=True)
class StreamStep:
    """What one measurement did, per cell."""

    accepted: np.ndarray
    reasons: list[str | None]
    new_record: np.ndarray
    record_index: np.ndarray
    dt_s: np.ndarray
    gap_clipped: np.ndarray
    soh: np.ndarray
    ekf: EkfOutput


class EkfStream:
    """Screen, cut into records and filter live samples of ``n_cells`` cells."""

    def __init__(
        self,
        pipeline: Pipeline,
        n_cells: int,
        limits: ScreenLimits,
        reinit_gap_s: float,
        fixed_soh: float | None = None,
    ):
        if pipeline.residual is not None:
            raise ValueError("the EKF stream runs the filter only; the residual belongs to the residual node")
        self.pipeline = pipeline
        self.n_cells = n_cells
        self.reinit_gap_ns = round(reinit_gap_s * NS_PER_S)
        self.fixed_soh = fixed_soh
        self.screens = [SampleScreen(limits) for _ in range(n_cells)]
        self.estimator = OnlineEstimator(pipeline, n_cells)
        # Every cell starts with a placeholder record; its first accepted sample starts a real one.
        self.estimator.start_record(np.ones(n_cells, dtype=bool), np.full(n_cells, 0.5))
        self.last_stamp_ns = np.full(n_cells, -1, dtype=np.int64)
        self.record_index = np.full(n_cells, -1, dtype=np.int64)
        self.record_discharged_ah = np.zeros(n_cells)
        self.soh = np.full(n_cells, 1.0 if fixed_soh is None else fixed_soh)
        self.gaps_clipped = 0
        self.pending_restart = np.zeros(n_cells, dtype=bool)
        # Screens compare float seconds since this origin, exact to the nanosecond for months.
        self.origin_ns: int | None = None

    def restart(self, which: np.ndarray) -> None:
        """Make the next accepted sample of the cells in ``which`` start a new record."""
        self.pending_restart |= np.asarray(which, dtype=bool)

    @property
    def capacity_ah(self) -> float:
        return self.pipeline.profile.capacity_ah

    def step(
        self, stamp_ns: int, current_a: np.ndarray, voltage_v: np.ndarray, temperature_c: np.ndarray
    ) -> StreamStep:
        """Process one measurement (one entry per cell, current positive on discharge)."""
        if self.origin_ns is None:
            self.origin_ns = int(stamp_ns)
        time_s = (stamp_ns - self.origin_ns) / NS_PER_S
        reasons = [
            screen.check(time_s, float(i), float(v), float(t))
            for screen, i, v, t in zip(self.screens, current_a, voltage_v, temperature_c, strict=True)
        ]
        accepted = np.array([r is None for r in reasons])
        gap_ns = np.where(self.last_stamp_ns >= 0, stamp_ns - self.last_stamp_ns, 0)
        new_record = accepted & (
            (self.record_index < 0) | (gap_ns > self.reinit_gap_ns) | self.pending_restart
        )
        self.pending_restart &= ~accepted
        if new_record.any():
            self._start_records(new_record, current_a, voltage_v, temperature_c)
        gap_s = gap_ns / NS_PER_S
        dt_s = np.where(new_record, 0.0, np.clip(gap_s, 0.0, MAX_DT_S))
        gap_clipped = accepted & ~new_record & (gap_s > MAX_DT_S)
        self.gaps_clipped += int(gap_clipped.sum())
        out = self.estimator.step(current_a, voltage_v, temperature_c, dt_s, self.soh, accepted)
        increment = discharged_ah(current_a[:, None], dt_s[:, None])
        self.record_discharged_ah = np.where(
            accepted, self.record_discharged_ah + increment, self.record_discharged_ah
        )
        self.last_stamp_ns = np.where(accepted, stamp_ns, self.last_stamp_ns)
        return StreamStep(
            accepted,
            reasons,
            new_record,
            self.record_index.copy(),
            dt_s,
            gap_clipped,
            self.soh.copy(),
            out.ekf,
        )

    def _start_records(
        self, which: np.ndarray, current_a: np.ndarray, voltage_v: np.ndarray, temperature_c: np.ndarray
    ) -> None:
        """New records for the cells in ``which``: SOH by the causal rule, filter from the OCV."""
        if self.fixed_soh is None:
            previous = np.where(self.record_index >= 0, self.record_discharged_ah, np.nan)
            soh = np.array(
                [causal_soh(None if np.isnan(p) else float(p), self.capacity_ah) for p in previous]
            )
            self.soh = np.where(which, soh, self.soh)
        self.record_index = np.where(which, self.record_index + 1, self.record_index)
        self.record_discharged_ah = np.where(which, 0.0, self.record_discharged_ah)
        soc0 = self.estimator.ekf.initial_soc(voltage_v, current_a, temperature_c, self.soh)
        self.estimator.start_record(which, soc0)

    @property
    def ekf_state(self) -> EkfState:
        return self.estimator.ekf.state

    def state_dict(self) -> dict:
        """Everything needed to continue where this stream stopped, as plain Python values."""
        state = self.ekf_state
        return {
            "version": STATE_VERSION,
            "profile": self.pipeline.profile.name,
            "n_cells": self.n_cells,
            "filter": {f: [float(x) for x in getattr(state, f)] for f in _EKF_FIELDS},
            "soh": [float(x) for x in self.soh],
            "record_index": [int(x) for x in self.record_index],
            "record_discharged_ah": [float(x) for x in self.record_discharged_ah],
            "last_stamp_ns": [int(x) for x in self.last_stamp_ns],
            "origin_ns": self.origin_ns,
        }

    def load_state_dict(self, data: dict) -> None:
        """Continue from :meth:`state_dict`; raises :class:`StateMismatchError` naming what does not fit."""
        if data.get("version") != STATE_VERSION:
            raise StateMismatchError(
                f"state format version {data.get('version')!r}, expected {STATE_VERSION}"
            )
        if data.get("n_cells") != self.n_cells:
            raise StateMismatchError(
                f"state holds {data.get('n_cells')!r} cells, this node has {self.n_cells}"
            )
        if data.get("profile") != self.pipeline.profile.name:
            raise StateMismatchError(
                f"state was saved for cell profile {data.get('profile')!r}, "
                f"this node uses {self.pipeline.profile.name!r}"
            )
        try:
            arrays = {f: self._cell_array(data["filter"][f], float) for f in _EKF_FIELDS}
            soh = self._cell_array(data["soh"], float)
            record_index = self._cell_array(data["record_index"], int)
            discharged = self._cell_array(data["record_discharged_ah"], float)
            last = self._cell_array(data["last_stamp_ns"], int)
            origin = None if data["origin_ns"] is None else int(data["origin_ns"])
        except (KeyError, TypeError, ValueError) as exc:
            raise StateMismatchError(f"state is incomplete or malformed ({exc!r})") from exc
        restored = EkfState(**arrays)
        if not restored.is_valid().all() or not np.all(np.isfinite(soh) & (soh > 0.0)):
            raise StateMismatchError("state holds a non-finite value or an invalid covariance")
        self.estimator.ekf.state = restored
        self.soh, self.record_index, self.record_discharged_ah, self.last_stamp_ns = (
            soh,
            record_index,
            discharged,
            last,
        )
        self.origin_ns = origin
        for screen, stamp in zip(self.screens, last, strict=True):
            screen.last_time_s = (stamp - origin) / NS_PER_S if stamp >= 0 and origin is not None else None

    def _cell_array(self, values: list, kind: type) -> np.ndarray:
        if not isinstance(values, list) or len(values) != self.n_cells:
            raise ValueError(f"expected a list of {self.n_cells} values, got {values!r}")
        return np.array([kind(v) for v in values], dtype=np.float64 if kind is float else np.int64)
