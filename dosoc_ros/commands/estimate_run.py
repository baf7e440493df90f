"""``dosoc estimate``'s filter run in bounded memory: :meth:`Pipeline.run` taken apart along time.

The records of a :class:`~dosoc_ros.data.csv_stream.CutRecords` run in groups (all in one, in
file order, when they are about as long as each other; else groups of similar length, so a
100k-row record is not padded onto 99 short ones), and each group in chunks of time steps read
from the accepted-sample spool, so memory holds one chunk whatever the records' length. Each
step is :func:`dosoc_ros.estimation.estimator.iterate`'s: the same start (known ``soc0`` or
the OCV, the rest test, the profile's SOH forecast, the online capacity), the same estimator
step and mask; the features are :func:`~dosoc_ros.estimation.features.compute_features`'s
state stepped on, and the residual sees windows that reach back over the chunk boundary. So a
record's estimates are those of the whole-batch run (a test compares them row by row). A
streaming residual network carries its state through a whole record, which no chunk boundary
may cut: its group runs in one chunk, and memory grows with that group's longest record.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from dosoc_ros.commands.listing import first_names
from dosoc_ros.data.csv_stream import CutRecords, RecordPlan, Spool
from dosoc_ros.data.records import (
    SequenceBatch,
    previous_current_a,
    raw_intervals,
    split_intervals,
    uncounted_charge_ah,
)
from dosoc_ros.estimation import estimator as est
from dosoc_ros.estimation.capacity import RestCapacityEstimator
from dosoc_ros.estimation.estimator import OUTPUT_FIELDS, EkfOutput
from dosoc_ros.estimation.features import N_FEATURES, FeatureState
from dosoc_ros.estimation.pipeline import Pipeline

#: Most records filtered side by side (more cost time per step, and little is gained).
MAX_GROUP_RECORDS = 256
#: Time steps x records of one chunk (about 15 MB of arrays, 30 MB with a residual network).
CHUNK_CELLS = 1 << 17
#: Most time steps of one chunk: each step's outputs are small arrays until stacked.
MAX_CHUNK_STEPS = 8192
#: With a residual network, groups of up to this many time steps x records run in one chunk
#: (features of 14 float64 each: about 90 MB): a network's float32 result for a window moves by
#: about 1e-9 with the other windows of its forward pass, and one chunk passes the windows that
#: Pipeline.run passes, so such a file's estimates are its to the bit.
RESIDUAL_WHOLE_CELLS = 1 << 19
#: Residual windows corrected per call when the model has no whole-run method (Pipeline.run's).
RESIDUAL_BATCH = 4096


class ResidualError(Exception):
    """The residual model raised on the feature windows of a record (its message is the model's)."""

    def __init__(self, record: str, exc: BaseException):
        super().__init__(f"{type(exc).__name__}: {exc}")
        self.record = record
        self.cause = exc


@dataclass(frozen=True)
class RecordChunk:
    """Estimates of accepted samples ``start ...`` of one record, with those samples
    (``time_s, current_a, voltage_v, temperature_c``, row within the cycle) and the row of the
    record's next accepted sample (``plan.n_rows`` after its last)."""

    plan: RecordPlan
    start: int
    samples: np.ndarray
    next_row: int
    soc_ekf: np.ndarray
    soc: np.ndarray
    soc_std: np.ndarray
    innovation_v: np.ndarray


def group_records(plans: list[RecordPlan]) -> list[list[RecordPlan]]:
    """All records in one group, in file order, when that is how ``Pipeline.run`` would take them
    without waste (at most :data:`MAX_GROUP_RECORDS`, padding at most half the batch); otherwise
    groups of similar length (the longest at most twice the shortest), longest first."""
    if not plans:
        return []
    lengths = [p.length for p in plans]
    if len(plans) <= MAX_GROUP_RECORDS and len(plans) * max(lengths) <= 2 * sum(lengths):
        return [list(plans)]
    groups: list[list[RecordPlan]] = []
    for plan in sorted(plans, key=lambda p: p.length, reverse=True):
        group = groups[-1] if groups else None
        if group is None or len(group) == MAX_GROUP_RECORDS or 2 * plan.length < group[0].length:
            groups.append([plan])
        else:
            group.append(plan)
    return groups


def chunk_steps(n_records: int, n_steps: int, pipeline: Pipeline) -> int:
    """Time steps per chunk: :data:`CHUNK_CELLS` over the records, at least two residual windows
    (so a window reaches back at most one chunk); with a residual network the whole group where
    it is at most :data:`RESIDUAL_WHOLE_CELLS`, and always for a streaming network."""
    residual = pipeline.residual
    if residual is not None and (
        getattr(residual, "streaming", False) or n_records * n_steps <= RESIDUAL_WHOLE_CELLS
    ):
        return n_steps
    window = residual.window if residual is not None else 1
    steps = max(min(MAX_CHUNK_STEPS, CHUNK_CELLS // n_records), 2 * window, 64)
    return max(1, min(n_steps, steps))


def run_records(pipeline: Pipeline, cut: CutRecords, sink: Callable[[RecordChunk], None]) -> None:
    """Estimate every accepted sample of ``cut``, handing each record's chunks to ``sink`` in order."""
    for group in group_records(cut.records):
        GroupRun(pipeline, group, cut.kept).run(sink)


class GroupRun:
    """One group of records through the pipeline, chunk by chunk (the state between chunks)."""

    def __init__(self, pipeline: Pipeline, plans: list[RecordPlan], kept: Spool):
        self.pipeline = pipeline
        self.plans = plans
        self.kept = kept
        self.lengths = np.array([p.length for p in plans], dtype=np.int64)
        self.n_steps = int(self.lengths.max())
        self.last = np.stack([kept.read(p.offset + p.length - 1, p.offset + p.length)[0] for p in plans])
        first = self._first_samples().forecast(pipeline.profile)
        self.soh = first.soh
        self.estimator = pipeline.make_estimator()
        self.tracker = (
            None
            if pipeline.capacity is None
            else RestCapacityEstimator(pipeline.profile, first.soh, pipeline.capacity)
        )
        if self.tracker is not None:
            est.use_ocv_correction(self.estimator, self.tracker)  # as iterate does, before the starts
        est.start_records(self.estimator, first)
        self.features = FeatureState.zeros(len(plans)) if pipeline.residual is not None else None
        self.tail: tuple[np.ndarray, np.ndarray] | None = None
        #: Each record's last time and current of the previous chunk (None before the first).
        self.prev_time_s: np.ndarray | None = None
        self.prev_current_a: np.ndarray | None = None

    def _first_samples(self) -> SequenceBatch:
        """Each record's first accepted sample and start values, as a one-step batch."""
        rows = np.stack([self.kept.read(p.offset, p.offset + 1)[0] for p in self.plans])

        def optional(values: list[float | None]) -> np.ndarray:
            return np.array([np.nan if v is None else v for v in values], dtype=np.float64)

        return SequenceBatch(
            names=tuple(p.name for p in self.plans),
            time_s=rows[:, 0:1],
            current_a=rows[:, 1:2],
            voltage_v=rows[:, 2:3],
            temperature_c=rows[:, 3:4],
            soh=np.array([p.soh for p in self.plans], dtype=np.float64),
            length=np.ones(len(self.plans), dtype=np.int64),
            soc0=optional([p.soc0 for p in self.plans]),
            rest_before_s=optional([p.rest_before_s for p in self.plans]),
            soh_measured=np.array([p.soh_measured for p in self.plans], dtype=bool),
        )

    def run(self, sink: Callable[[RecordChunk], None]) -> None:
        steps = chunk_steps(len(self.plans), self.n_steps, self.pipeline)
        for s0 in range(0, self.n_steps, steps):
            for chunk in self._chunk(s0, min(s0 + steps, self.n_steps)):
                sink(chunk)

    def _chunk(self, s0: int, s1: int) -> Iterator[RecordChunk]:
        """Steps ``[s0, s1)`` of every record of the group."""
        samples, next_rows = self._load(s0, s1)
        time_s, current_a, voltage_v, temperature_c = (samples[..., j] for j in range(4))
        dt_s, uncounted_ah = self._intervals(time_s, current_a, s0)
        mask = (s0 + np.arange(s1 - s0))[None, :] < self.lengths[:, None]
        ekf = self._filter(current_a, voltage_v, temperature_c, dt_s, mask, uncounted_ah)
        correction = np.zeros_like(ekf.soc)
        if self.features is not None:
            feats = self._features(current_a, voltage_v, temperature_c, dt_s, mask, ekf)
            correction = self.pipeline.held(self._corrections(feats, mask, s0), ekf)
        lo, hi = self.pipeline.config.soc_bounds
        soc = np.clip(ekf.soc + correction, lo, hi)
        for r, plan in enumerate(self.plans):
            n = int(min(s1, plan.length) - min(s0, plan.length))
            if n > 0:
                yield RecordChunk(
                    plan, s0, samples[r, :n], next_rows[r], ekf.soc[r, :n], soc[r, :n],
                    ekf.soc_std[r, :n], ekf.innovation_v[r, :n],
                )  # fmt: skip

    def _load(self, s0: int, s1: int) -> tuple[np.ndarray, list[int]]:
        """Samples ``[s0, s1)`` of every record ``(n_records, steps, 5)``, padded with the record's
        last sample as :meth:`SequenceBatch.from_records` pads; and each record's next row."""
        out = np.empty((len(self.plans), s1 - s0, self.last.shape[1]))
        next_rows = []
        for r, plan in enumerate(self.plans):
            a, b = min(s0, plan.length), min(s1, plan.length)
            rows = self.kept.read(plan.offset + a, plan.offset + min(b + 1, plan.length))
            out[r, : b - a] = rows[: b - a]
            out[r, b - a :] = self.last[r]
            next_rows.append(int(rows[b - a, 4]) if b < plan.length else plan.n_rows)
        return out, next_rows

    def _intervals(self, time_s: np.ndarray, current_a: np.ndarray, s0: int) -> tuple[np.ndarray, np.ndarray]:
        """``sample_intervals`` and ``SequenceBatch.uncounted_ah`` of the whole batch, for steps
        from ``s0`` (the previous chunk's last time and current carried over)."""
        carried = s0 > 0
        raw = raw_intervals(time_s, self.prev_time_s if carried else None)
        previous = previous_current_a(current_a, self.prev_current_a if carried else None)
        self.prev_time_s, self.prev_current_a = time_s[:, -1].copy(), current_a[:, -1].copy()
        dt, unobserved = split_intervals(raw)
        return dt, uncounted_charge_ah(current_a, previous, unobserved)

    def _filter(self, current_a, voltage_v, temperature_c, dt_s, mask, uncounted_ah) -> EkfOutput:
        """The estimator over the chunk, by the loop of ``estimator.iterate`` (:func:`~est.steps`)."""
        samples = (current_a, voltage_v, temperature_c, dt_s)
        steps = est.steps(self.estimator, samples, mask, self.soh, self.tracker, uncounted_ah)
        return est.stack(list(steps))

    def _features(self, current_a, voltage_v, temperature_c, dt_s, mask, ekf: EkfOutput) -> np.ndarray:
        """The causal features of the chunk, as ``compute_features`` steps them."""
        out = np.empty((*current_a.shape, N_FEATURES))
        for k in range(current_a.shape[1]):
            step_ekf = EkfOutput(*(getattr(ekf, f)[:, k] for f in OUTPUT_FIELDS))
            out[:, k] = self.features.step(
                voltage_v[:, k],
                current_a[:, k],
                temperature_c[:, k],
                dt_s[:, k],
                self.soh,
                step_ekf,
                mask[:, k],
            )
        return out

    def _corrections(self, feats: np.ndarray, mask: np.ndarray, s0: int) -> np.ndarray:
        """The residual's corrections of the chunk, its windows reaching back into the last chunk."""
        window = self.pipeline.residual.window
        if self.tail is not None:
            feats = np.concatenate([self.tail[0], feats], axis=1)
            mask = np.concatenate([self.tail[1], mask], axis=1)
        steps = feats.shape[1] - (0 if self.tail is None else self.tail[0].shape[1])
        try:
            correction = self.pipeline._corrections(feats, mask, RESIDUAL_BATCH)
        except Exception as exc:  # a model that fails on real windows: said by the caller in one line
            raise ResidualError(self._names_at(s0), exc) from exc
        keep = max(window - 1, 0)
        start = max(feats.shape[1] - keep, 0)
        self.tail = (feats[:, start:], mask[:, start:])
        return correction[:, correction.shape[1] - steps :]

    def _names_at(self, s0: int) -> str:
        return first_names([p.name for p in self.plans if p.length > s0])
