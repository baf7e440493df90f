"""The EKF node's bookkeeping around the core filter, free of ROS so it is tested on its own.

Per cell: samples are screened (:mod:`dosoc_ros.data.screening`); a rejected sample leaves
everything untouched. Records are cut from the stream: the first accepted sample, and every
sample after a stamp gap longer than ``reinit_gap_s``, starts a new record (the cell rested).
A record starts at the cell's known ``soc0`` (pack file, first record only), else at the
upper SOC bound with a known SOC when its first sample reports FULL (the charger
terminated), else from the OCV of that sample, as a guess under load where that sample is
not at rest (after a stamp gap too: the gap may be a dropout under load). A new record's SOH
is the cell's fixed SOH (pack file, or the node's ``soh``), else the charge discharged in the
previous record over the profile capacity (:func:`dosoc_ros.cell.soh.causal_soh`, the rule of ``dosoc
estimate``), moved by the profile's SOH forecast over the rest (the stamp gap) since that
record (:meth:`~dosoc_ros.cell.profile.CellProfile.forecast_soh`). Intervals are clipped
to :data:`~dosoc_ros.data.records.MAX_DT_S`, as the core clips them, and the SOC variance
widened by what the rest of such a gap may have moved, as the offline loop widens it
(:func:`~dosoc_ros.estimation.estimator.widen_for_gaps`).

The estimator is the pipeline's (any of :mod:`dosoc_ros.estimation.registry`); the stream
runs it alone, without the residual features. Cells of a pack may have different profiles:
cells that share an OCV table form a group with one vectorised estimator, whose profile
holds each cell's other parameters as arrays (:mod:`dosoc_ros.cell.stacked_profile`). A
pack whose cells differ in capacity, resistances or aging coefficients is therefore one
vectorised step; only cells with different OCV tables add a step each.

The state (filter, SOH, record bookkeeping, last stamp) round-trips through a plain
mapping (:meth:`EkfStream.state_dict`), which the node saves as YAML.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dosoc_ros.cell.ocv import clip
from dosoc_ros.cell.pack import PackSpec
from dosoc_ros.cell.soh import causal_soh, discharged_ah, full_swing, soh_refused, soh_was_measured
from dosoc_ros.cell.stacked_profile import profile_groups
from dosoc_ros.data.records import MAX_DT_S, split_intervals, uncounted_charge_ah
from dosoc_ros.data.screening import SampleScreen, ScreenLimits
from dosoc_ros.estimation.capacity import CapacitySettings, RestCapacityEstimator
from dosoc_ros.estimation.estimator import (
    OPTIONAL_FIELDS,
    OUTPUT_FIELDS,
    STATE_FIELDS,
    EkfOutput,
    EkfState,
    at_curve_end,
    is_rested,
    soc_from_voltage,
    start_polarization_v,
    use_ocv_correction,
    widen_for_gaps,
)
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.units import NS_PER_S, S_PER_H

STATE_VERSION = 1
#: Reason of a cell that has no sample for a stamp (per-cell topics: its message never came).
MISSING = "no sample for this stamp"


def _read_only(values: list[bool]) -> np.ndarray:
    flags = np.array(values)
    flags.flags.writeable = False
    return flags


#: The one-cell flags of :meth:`EkfStream._continue_one`'s steps (read-only: every step shares them).
_ONE_TRUE, _ONE_FALSE = _read_only([True]), _read_only([False])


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
    """Screen, cut into records and filter live samples of ``n_cells`` cells.

    ``pack`` gives per-cell profiles, SOH and initial SOC (default: ``n_cells`` cells of the
    pipeline's profile); the pipeline's filter settings serve every cell.
    """

    def __init__(
        self,
        pipeline: Pipeline,
        n_cells: int,
        limits: ScreenLimits,
        reinit_gap_s: float,
        fixed_soh: float | None = None,
        pack: PackSpec | None = None,
        capacity: CapacitySettings | None = None,
    ):
        if pipeline.residual is not None:
            raise ValueError("the EKF stream runs the filter only; the residual belongs to the residual node")
        pack = pack or PackSpec.uniform(pipeline.profile, n_cells)
        if pack.n_cells != n_cells:
            raise ValueError(f"pack {pack.source} has {pack.n_cells} cells, the stream {n_cells}")
        self.pipeline = pipeline
        self.pack = pack
        self.n_cells = n_cells
        self.reinit_gap_ns = round(reinit_gap_s * NS_PER_S)
        self.fixed_soh = fixed_soh
        self.cell_soh = pack.fixed_soh()
        if fixed_soh is not None:
            self.cell_soh = np.where(np.isnan(self.cell_soh), fixed_soh, self.cell_soh)
        self.cell_soc0 = pack.known_soc0()
        self.screens = [SampleScreen(limits) for _ in range(n_cells)]
        self.groups = [
            (idx, profile, make_estimator(pipeline.estimator, profile, pipeline.config))
            for profile, idx in profile_groups([c.profile for c in pack.cells])
        ]
        self.capacity_ah = np.array([c.profile.capacity_ah for c in pack.cells])
        #: The SOH (as bytes) :meth:`capacities` last computed the capacity for, and that capacity.
        self._capacity_key: bytes | None = None
        self._capacity_at_soh: np.ndarray | None = None
        for idx, _, estimator in self.groups:
            # Every cell starts with a placeholder record; its first accepted sample starts a real one.
            estimator.start(np.full(len(idx), 0.5))
        self.last_stamp_ns = np.full(n_cells, -1, dtype=np.int64)
        self.record_index = np.full(n_cells, -1, dtype=np.int64)
        self.record_discharged_ah = np.zeros(n_cells)
        #: Each cell's current at its last accepted sample (a gap's charge is bounded by its ends').
        self.last_current_a = np.zeros(n_cells)
        #: Each cell's voltage and temperature at its last accepted sample, and its record's first
        #: SOC: whether the record ran from full to empty (:func:`~dosoc_ros.cell.soh.full_swing`),
        #: so that its delivered charge is the next record's SOH. NaN: unknown (taken as full).
        self.last_voltage_v = np.full(n_cells, np.nan)
        self.last_temperature_c = np.full(n_cells, np.nan)
        self.record_first_soc = np.full(n_cells, np.nan)
        #: Each cell's lowest temperature in its record so far (NaN before one): the next record
        #: takes no SOH from this one if it begins more than SOH_TEMPERATURE_WINDOW_C away.
        self.record_low_temperature_c = np.full(n_cells, np.nan)
        self.soh = np.where(np.isnan(self.cell_soh), 1.0, self.cell_soh)
        #: Online capacity per profile group (:mod:`.capacity`), None when off.
        self.capacity = (
            None
            if capacity is None
            else [RestCapacityEstimator(profile, self.soh[idx], capacity) for idx, profile, _ in self.groups]
        )
        self.gaps_clipped = 0
        #: Records that began after one which delivered no plausible capacity (the SOH prior instead).
        self.soh_refused = 0
        #: The published SOC standard deviation of each cell's last accepted sample.
        self.soc_std = np.full(n_cells, np.nan)
        self.pending_restart = np.zeros(n_cells, dtype=bool)
        # Screens compare float seconds since this origin, exact to the nanosecond for months.
        self.origin_ns: int | None = None

    def restart(self, which: np.ndarray) -> None:
        """Make the next accepted sample of the cells in ``which`` start a new record."""
        self.pending_restart |= np.asarray(which, dtype=bool)

    @property
    def soc_bounds(self) -> tuple[float, float]:
        return self.pipeline.config.soc_bounds

    def capacities(self) -> tuple[np.ndarray, np.ndarray]:
        """Per cell: the capacity at its current SOH (at the reference temperature) and the profile's.

        The first is a function of the SOH alone, which changes only when a record starts (or
        the online capacity moves it), so it is computed again only then (a read-only array,
        the same one until the SOH changes; 45 us a sample for one cell before).
        """
        key = self.soh.tobytes()
        if key != self._capacity_key:
            capacity = np.empty(self.n_cells)
            for idx, profile, _ in self.groups:
                capacity[idx] = profile.effective(np.full(len(idx), profile.t_ref_c), self.soh[idx]).q_eff_ah
            capacity.flags.writeable = False
            self._capacity_key, self._capacity_at_soh = key, capacity
        return self._capacity_at_soh, self.capacity_ah

    def step(
        self,
        stamp_ns: int,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        full: np.ndarray | None = None,
        present: np.ndarray | None = None,
    ) -> StreamStep:
        """Process one measurement (one entry per cell, current positive on discharge).

        ``full`` marks cells reporting POWER_SUPPLY_STATUS_FULL; ``present`` (default all)
        marks cells that have a sample at all (per-cell topics can miss one).
        """
        if self.origin_ns is None:
            self.origin_ns = int(stamp_ns)
        time_s = (stamp_ns - self.origin_ns) / NS_PER_S
        reasons = self._screen(time_s, current_a, voltage_v, temperature_c, present)
        if self._continues_one(stamp_ns, reasons):
            return self._continue_one(stamp_ns, current_a, voltage_v, temperature_c, reasons)
        accepted = np.array([r is None for r in reasons])
        gap_ns = np.where(self.last_stamp_ns >= 0, stamp_ns - self.last_stamp_ns, 0)
        new_record = accepted & (
            (self.record_index < 0) | (gap_ns > self.reinit_gap_ns) | self.pending_restart
        )
        self.pending_restart &= ~accepted
        gap_s = gap_ns / NS_PER_S
        if new_record.any():
            full = np.zeros(self.n_cells, dtype=bool) if full is None else np.asarray(full, dtype=bool)
            self._start_records(new_record, current_a, voltage_v, temperature_c, full, gap_s)
        dt_s = np.where(new_record, 0.0, clip(gap_s, 0.0, MAX_DT_S))
        gap_clipped = accepted & ~new_record & (gap_s > MAX_DT_S)
        if gap_clipped.any():
            self._widen(gap_clipped, gap_s, current_a, temperature_c)
        self.gaps_clipped += np.count_nonzero(gap_clipped)
        ekf = self._filter(current_a, voltage_v, temperature_c, dt_s, accepted)
        if self.capacity is not None:
            for (idx, _, estimator), tracker in zip(self.groups, self.capacity, strict=True):
                anchored = tracker.step(
                    current_a[idx], voltage_v[idx], temperature_c[idx], dt_s[idx], accepted[idx]
                )
                if anchored.any():
                    use_ocv_correction(estimator, tracker)
            self._apply_online_soh()
        step = StreamStep(
            accepted, reasons, new_record, self.record_index.copy(), dt_s, gap_clipped, self.soh.copy(), ekf
        )
        return self._finish(stamp_ns, current_a, voltage_v, temperature_c, step)

    def _continues_one(self, stamp_ns: int, reasons: list[str | None]) -> bool:
        """Whether this is the usual sample of a single cell: accepted, in the record it continues
        (no restart due, no stamp gap beyond ``reinit_gap_s``), without online capacity."""
        return (
            self.n_cells == 1
            and reasons[0] is None
            and self.capacity is None
            and self.record_index[0] >= 0
            and self.last_stamp_ns[0] >= 0
            and not self.pending_restart[0]
            and stamp_ns - int(self.last_stamp_ns[0]) <= self.reinit_gap_ns
        )

    def _continue_one(
        self,
        stamp_ns: int,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        reasons: list[str | None],
    ) -> StreamStep:
        """:meth:`step` of such a sample (:meth:`_continues_one`): the same values, its interval and
        bookkeeping on Python floats (what :meth:`_finish` does with arrays), and the step's
        constant flags shared read-only arrays.

        A node at 10 Hz meets this code with cold caches (the process slept since the last
        sample), and there each numpy call on a one-element array costs 50-150 us instead of
        1-4 us (docs/bench.md), so the usual sample makes as few of them as it can.
        """
        gap_s = float(stamp_ns - int(self.last_stamp_ns[0])) / NS_PER_S
        clipped = gap_s > MAX_DT_S
        dt = MAX_DT_S if clipped else max(gap_s, 0.0)
        dt_s = np.array([dt])
        if clipped:
            self._widen(_ONE_TRUE, np.array([gap_s]), current_a, temperature_c)
        self.gaps_clipped += int(clipped)
        ekf = self._filter(current_a, voltage_v, temperature_c, dt_s, _ONE_TRUE)
        flag = _ONE_TRUE if clipped else _ONE_FALSE
        step = StreamStep(
            _ONE_TRUE, reasons, _ONE_FALSE, self.record_index.copy(), dt_s, flag, self.soh.copy(), ekf
        )
        self.soc_std[0] = ekf.soc_std[0]
        self.record_discharged_ah[0] += max(float(current_a[0]), 0.0) * dt / S_PER_H
        self.last_current_a[0] = current_a[0]
        self.last_voltage_v[0] = voltage_v[0]
        temperature, low = float(temperature_c[0]), float(self.record_low_temperature_c[0])
        self.last_temperature_c[0] = temperature
        if temperature < low or low != low:  # a NaN low: the record's first finite temperature
            self.record_low_temperature_c[0] = temperature
        self.last_stamp_ns[0] = stamp_ns
        return step

    def _finish(
        self,
        stamp_ns: int,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        step: StreamStep,
    ) -> StreamStep:
        """Keep what the accepted cells of ``step`` leave behind (SOC std, the record's discharged
        charge and lowest temperature, the last stamp and sample); the others keep theirs.
        Returns ``step``."""
        accepted = step.accepted
        self.record_low_temperature_c = np.where(
            accepted, np.fmin(self.record_low_temperature_c, temperature_c), self.record_low_temperature_c
        )
        self.soc_std = np.where(accepted, step.ekf.soc_std, self.soc_std)
        increment = discharged_ah(current_a[:, None], step.dt_s[:, None])
        self.record_discharged_ah = np.where(
            accepted, self.record_discharged_ah + increment, self.record_discharged_ah
        )
        self.last_stamp_ns = np.where(accepted, stamp_ns, self.last_stamp_ns)
        self.last_current_a = np.where(accepted, current_a, self.last_current_a)
        self.last_voltage_v = np.where(accepted, voltage_v, self.last_voltage_v)
        self.last_temperature_c = np.where(accepted, temperature_c, self.last_temperature_c)
        return step

    def _widen(
        self, which: np.ndarray, gap_s: np.ndarray, current_a: np.ndarray, temperature_c: np.ndarray
    ) -> None:
        """Widen the SOC variance of the cells in ``which`` by what their gap of ``gap_s`` may have
        moved beyond the clipped interval (:func:`~dosoc_ros.estimation.estimator.widen_for_gaps`)."""
        unobserved_s = np.where(which, split_intervals(gap_s)[1], 0.0)
        uncounted_ah = uncounted_charge_ah(current_a, self.last_current_a, unobserved_s)
        for idx, _, estimator in self.groups:
            widen_for_gaps(estimator, uncounted_ah[idx], temperature_c[idx], self.soh[idx], which[idx])

    def _screen(
        self,
        time_s: float,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        present: np.ndarray | None,
    ) -> list[str | None]:
        """Each cell's screening verdict (``None``: accepted), :data:`MISSING` where not ``present``;
        the values go to the screens as Python floats (``tolist``: one call per array, not per cell).

        A pack's usual sample (every cell present, finite and within the limits, its time after
        each cell's last) is accepted by a few array tests instead of one screen call per cell.
        """
        if (
            present is None
            and self.n_cells > 1
            and self._admit_all(time_s, current_a, voltage_v, temperature_c)
        ):
            for screen in self.screens:
                screen.accept(time_s)
            return [None] * self.n_cells
        samples = zip(
            self.screens,
            np.asarray(current_a, dtype=np.float64).tolist(),
            np.asarray(voltage_v, dtype=np.float64).tolist(),
            np.asarray(temperature_c, dtype=np.float64).tolist(),
            strict=True,
        )
        if present is None:
            return [screen.check(time_s, i, v, t) for screen, i, v, t in samples]
        here = np.asarray(present, dtype=bool).tolist()
        return [
            screen.check(time_s, i, v, t) if ok else MISSING
            for (screen, i, v, t), ok in zip(samples, here, strict=True)
        ]

    def _admit_all(
        self, time_s: float, current_a: np.ndarray, voltage_v: np.ndarray, temperature_c: np.ndarray
    ) -> bool:
        """Whether every cell's sample passes every screening test (see :meth:`_screen`)."""
        arrays = (np.asarray(a, dtype=np.float64) for a in (current_a, voltage_v, temperature_c))
        return self.screens[0].limits.admit_all(*arrays) and all(s.admits_time(time_s) for s in self.screens)

    def _filter(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        accepted: np.ndarray,
    ) -> EkfOutput:
        """One filter step of every profile group, gathered into per-cell arrays."""
        if len(self.groups) == 1:
            estimator = self.groups[0][2]
            return estimator.step(current_a, voltage_v, temperature_c, dt_s, self.soh, accepted)
        out = {f: np.empty(self.n_cells) for f in OUTPUT_FIELDS}
        for idx, _, estimator in self.groups:
            step = estimator.step(
                current_a[idx], voltage_v[idx], temperature_c[idx], dt_s[idx], self.soh[idx], accepted[idx]
            )
            for f in OUTPUT_FIELDS:
                out[f][idx] = getattr(step, f)
        return EkfOutput(**out)

    def _start_records(
        self,
        which: np.ndarray,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        full: np.ndarray,
        rest_s: np.ndarray,
    ) -> None:
        """New records for the cells in ``which``: SOH by rule (and the profile's forecast over
        the rest since the previous record), filter from soc0, FULL or the OCV."""
        causal = np.isnan(self.cell_soh)
        if causal.any():
            had_record = self.record_index >= 0
            previous = [
                float(p) if had else None
                for p, had in zip(self.record_discharged_ah, had_record, strict=True)
            ]
            change_c = temperature_c - self.record_low_temperature_c
            swing = self._ran_full_swing().tolist()
            cases = list(zip(previous, self.capacity_ah.tolist(), change_c.tolist(), swing, strict=True))
            soh = np.array([causal_soh(*case) for case in cases])
            measured = np.array([soh_was_measured(*case) for case in cases])
            refused = np.array([soh_refused(*case) for case in cases])
            self.soh_refused += int(np.count_nonzero(which & causal & refused))
            rest = np.where(had_record, rest_s, np.nan)
            for idx, profile, _ in self.groups:
                soh[idx] = profile.forecast_soh(soh[idx], rest[idx], measured[idx])
            self.soh = np.where(which & causal, soh, self.soh)
        self.soh = np.where(which & ~causal, self.cell_soh, self.soh)
        self._apply_online_soh()
        first = self.record_index < 0
        self.record_index = np.where(which, self.record_index + 1, self.record_index)
        self.record_discharged_ah = np.where(which, 0.0, self.record_discharged_ah)
        self.record_low_temperature_c = np.where(which, np.nan, self.record_low_temperature_c)
        given = first & np.isfinite(self.cell_soc0)
        known = given | full
        # A first sample under load gives a rough guess, after a stamp gap too (the gap may be a
        # logging dropout under load, not a rest): the rule of the offline loop's rested_at_start.
        rested = is_rested(current_a, self.capacity_ah)
        _, upper = self.soc_bounds
        for idx, _, estimator in self.groups:
            soc0 = estimator.initial_soc(voltage_v[idx], current_a[idx], temperature_c[idx], self.soh[idx])
            read_known = at_curve_end(estimator, soc0, rested[idx])
            soc0 = np.where(full[idx], upper, soc0)
            soc0 = np.where(given[idx], self.cell_soc0[idx], soc0)
            self.record_first_soc[idx] = np.where(which[idx], soc0, self.record_first_soc[idx])
            vrc0 = start_polarization_v(
                estimator, voltage_v[idx], current_a[idx], temperature_c[idx], self.soh[idx], ~known[idx]
            )
            estimator.start(soc0, known[idx] | read_known, self.soh[idx], which[idx], rested[idx], vrc0)

    def _ran_full_swing(self) -> np.ndarray:
        """Per cell, whether its last record ran from full to empty: its first SOC and the SOC its
        last sample reads (:func:`~dosoc_ros.estimation.estimator.soc_from_voltage`, as ``dosoc
        estimate`` reads a file's records)."""
        last_soc = np.full(self.n_cells, np.nan)
        for idx, profile, _ in self.groups:
            last = (self.last_voltage_v[idx], self.last_current_a[idx], self.last_temperature_c[idx])
            last_soc[idx] = soc_from_voltage(profile, *last, self.soh[idx])
        return full_swing(self.record_first_soc, last_soc)

    def _apply_online_soh(self) -> None:
        """Where the online capacity holds an estimate, the SOH is its (over the record's rule)."""
        if self.capacity is None:
            return
        for (idx, _, _), tracker in zip(self.groups, self.capacity, strict=True):
            self.soh[idx] = np.where(tracker.estimated, tracker.soh, self.soh[idx])

    @property
    def online_soh(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Per cell: the online SOH and its standard deviation (NaN before a reading), or None when off."""
        if self.capacity is None:
            return None
        soh, std = np.full(self.n_cells, np.nan), np.full(self.n_cells, np.nan)
        for (idx, _, _), tracker in zip(self.groups, self.capacity, strict=True):
            soh[idx] = np.where(tracker.estimated, tracker.soh, np.nan)
            std[idx] = np.where(tracker.estimated, tracker.soh_std, np.nan)
        return soh, std

    @property
    def ekf_state(self) -> EkfState:
        """The filter state of every cell (gathered from the profile groups)."""
        if len(self.groups) == 1:
            return self.groups[0][2].state
        out = {f: np.empty(self.n_cells) for f in STATE_FIELDS}
        for idx, _, estimator in self.groups:
            for f in STATE_FIELDS:
                out[f][idx] = getattr(estimator.state, f)
        return EkfState(**out)

    def _set_ekf_state(self, state: EkfState) -> None:
        for idx, _, estimator in self.groups:
            estimator.state = EkfState(*(np.array(getattr(state, f)[idx]) for f in STATE_FIELDS))

    @property
    def profile_key(self) -> str | list[str]:
        """What a state file records of the profiles: one name, or one per cell for a mixed pack."""
        names = [c.profile.name for c in self.pack.cells]
        return names[0] if len(set(names)) == 1 else names

    def state_dict(self) -> dict:
        """Everything needed to continue where this stream stopped, as plain Python values."""
        state = self.ekf_state
        return {
            "version": STATE_VERSION,
            "profile": self.profile_key,
            "n_cells": self.n_cells,
            "filter": {f: [float(x) for x in getattr(state, f)] for f in STATE_FIELDS},
            "soh": [float(x) for x in self.soh],
            "record_index": [int(x) for x in self.record_index],
            "record_discharged_ah": [float(x) for x in self.record_discharged_ah],
            "record_low_temperature_c": [float(x) for x in self.record_low_temperature_c],
            "last_stamp_ns": [int(x) for x in self.last_stamp_ns],
            "last_current_a": [float(x) for x in self.last_current_a],
            "last_voltage_v": [float(x) for x in self.last_voltage_v],
            "last_temperature_c": [float(x) for x in self.last_temperature_c],
            "record_first_soc": [float(x) for x in self.record_first_soc],
            "origin_ns": self.origin_ns,
            **({} if self.capacity is None else {"capacity": [t.state_dict() for t in self.capacity]}),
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
        if data.get("profile") != self.profile_key:
            raise StateMismatchError(
                f"state was saved for cell profile {data.get('profile')!r}, "
                f"this node uses {self.profile_key!r}"
            )
        try:
            saved = data["filter"]
            zeros = [0.0] * self.n_cells
            arrays = {
                f: self._cell_array(saved.get(f, zeros) if f in OPTIONAL_FIELDS else saved[f], float)
                for f in STATE_FIELDS
            }
            soh = self._cell_array(data["soh"], float)
            record_index = self._cell_array(data["record_index"], int)
            discharged = self._cell_array(data["record_discharged_ah"], float)
            low_c = self._cell_array(data.get("record_low_temperature_c", [math.nan] * self.n_cells), float)
            last = self._cell_array(data["last_stamp_ns"], int)
            last_current = self._cell_array(data.get("last_current_a", [0.0] * self.n_cells), float)
            unknown = [math.nan] * self.n_cells
            last_sample = [
                self._cell_array(data.get(key, unknown), float)
                for key in ("last_voltage_v", "last_temperature_c", "record_first_soc")
            ]
            origin = None if data["origin_ns"] is None else int(data["origin_ns"])
        except (KeyError, TypeError, ValueError) as exc:
            raise StateMismatchError(f"state is incomplete or malformed ({exc!r})") from exc
        restored = EkfState(**arrays)
        _check_restored(restored, soh, last_current)
        self._restore_capacity(data.get("capacity"))
        self._set_ekf_state(restored)
        self.soh, self.record_index, self.record_discharged_ah, self.last_stamp_ns = (
            soh,
            record_index,
            discharged,
            last,
        )
        self.origin_ns = origin
        self.record_low_temperature_c = low_c
        self.last_current_a = last_current
        self.last_voltage_v, self.last_temperature_c, self.record_first_soc = last_sample
        for screen, stamp in zip(self.screens, last, strict=True):
            screen.last_time_s = (stamp - origin) / NS_PER_S if stamp >= 0 and origin is not None else None

    def _restore_capacity(self, saved: list | None) -> None:
        """The online capacity of a saved state, if it has one (a state without it keeps the prior)."""
        if self.capacity is None or saved is None:
            return
        if not isinstance(saved, list) or len(saved) != len(self.capacity):
            raise StateMismatchError(
                f"state holds online capacity for {saved!r}, not {len(self.capacity)} group(s)"
            )
        restored = []
        try:
            for tracker, part in zip(self.capacity, saved, strict=True):
                fresh = RestCapacityEstimator(tracker.profile, tracker.soh, tracker.settings)
                fresh.load_state_dict(part)
                restored.append(fresh)
        except (TypeError, ValueError, KeyError) as exc:
            raise StateMismatchError(f"state holds a malformed online capacity ({exc})") from exc
        self.capacity = restored
        for (_, _, estimator), tracker in zip(self.groups, self.capacity, strict=True):
            use_ocv_correction(estimator, tracker)

    def _cell_array(self, values: list, kind: type) -> np.ndarray:
        if not isinstance(values, list) or len(values) != self.n_cells:
            raise ValueError(f"expected a list of {self.n_cells} values, got {values!r}")
        return np.array([kind(v) for v in values], dtype=np.float64 if kind is float else np.int64)


#: Most SOH a restored state may hold: above this the file is not a plausible saved state.
MAX_RESTORED_SOH = 2.0


def _check_restored(state: EkfState, soh: np.ndarray, last_current_a: np.ndarray) -> None:
    """Refuse a saved state no filter could have written: it would steer the filter off at once.

    The SOC must lie in [0, 1], the covariance be finite and positive definite (``p00 > 0``,
    ``det > 0``), the SOH in (0, 2] and the last current finite (a gap's widening reads it); the
    message names the first offending cell and value.
    """
    checks = (
        ("SOC", state.soc, np.isfinite(state.soc) & (state.soc >= 0.0) & (state.soc <= 1.0), "within [0, 1]"),
        ("V_rc", state.vrc_v, np.isfinite(state.vrc_v), "finite"),
        ("SOH", soh, np.isfinite(soh) & (soh > 0.0) & (soh <= MAX_RESTORED_SOH), "in (0, 2]"),
        ("last_current_a", last_current_a, np.isfinite(last_current_a), "finite"),
    )
    for name, values, ok, rule in checks:
        if not ok.all():
            cell = int(np.flatnonzero(~ok)[0])
            raise StateMismatchError(
                f"state holds {name} {float(values[cell])!r} for cell {cell}, expected {rule}"
            )
    det = state.p00 * state.p11 - state.p01**2
    pd = np.isfinite(det) & np.isfinite(state.p01) & (state.p00 > 0.0) & (state.p11 > 0.0) & (det > 0.0)
    if not pd.all():
        cell = int(np.flatnonzero(~pd)[0])
        raise StateMismatchError(
            f"state holds a covariance that is not positive definite for cell {cell} "
            f"(p00={float(state.p00[cell])!r}, p01={float(state.p01[cell])!r}, "
            f"p11={float(state.p11[cell])!r})"
        )
