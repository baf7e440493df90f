"""Measurement records and padded batches: the one data shape the estimators consume.

A :class:`Record` is one discharge record (a NASA cycle, a synthetic scenario, a CSV
file or one ``cycle`` of it) as 1-D arrays of equal length. Current is positive on
discharge everywhere in the core. A :class:`SequenceBatch` stacks many records into
``(n_sequences, n_steps)`` arrays padded at the end, so the filter runs over all of
them at once; ``length`` says how many leading samples of each row are real.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from dosoc_ros.units import S_PER_H

#: The measured channels every record carries, in this order.
CHANNELS = ("time_s", "current_a", "voltage_v", "temperature_c")

#: Longest interval a filter or feature integrates over (Appendix B.6); longer gaps are clipped.
MAX_DT_S = 60.0


def sample_intervals(time_s: np.ndarray) -> np.ndarray:
    """Backward intervals along the last axis: 0 first, then ``clip(t[k] - t[k-1], 0, MAX_DT_S)``."""
    return split_intervals(raw_intervals(time_s))[0]


def unobserved_intervals(time_s: np.ndarray) -> np.ndarray:
    """The part of each backward interval beyond :data:`MAX_DT_S` (0 first): time in which the
    charge moved is not counted, whose uncertainty the estimators add
    (:func:`~dosoc_ros.estimation.estimator.widen_for_gaps`)."""
    return split_intervals(raw_intervals(time_s))[1]


def split_intervals(raw_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intervals between samples as the filters take them: the part integrated (``clip(raw, 0,
    MAX_DT_S)``) and the part beyond :data:`MAX_DT_S`, unobserved (``max(raw - MAX_DT_S, 0)``)."""
    raw_s = np.asarray(raw_s, dtype=np.float64)
    return np.clip(raw_s, 0.0, MAX_DT_S), np.maximum(raw_s - MAX_DT_S, 0.0)


def uncounted_charge_ah(
    current_a: np.ndarray, previous_current_a: np.ndarray, unobserved_s: np.ndarray
) -> np.ndarray:
    """The most charge (Ah) a gap may have moved beyond what its clipped interval counts: the
    larger current at its two ends over its unobserved time (0 where there is none). A cell
    under load when the samples stopped may rest when they resume, and the other way round."""
    rate_a = np.maximum(np.abs(current_a), np.abs(previous_current_a))
    return np.where(unobserved_s > 0.0, rate_a * unobserved_s, 0.0) / S_PER_H


def previous_current_a(current_a: np.ndarray, carried: np.ndarray | None = None) -> np.ndarray:
    """Each sample's previous current along the last axis: the one before, and at the first
    ``carried`` (the sample before these, as a chunk of a longer run has it) or its own."""
    first = current_a[..., :1] if carried is None else np.asarray(carried)[..., None]
    return np.concatenate([first, current_a[..., :-1]], axis=-1)


def raw_intervals(time_s: np.ndarray, carried_s: np.ndarray | None = None) -> np.ndarray:
    """Backward intervals along the last axis, unclipped: at the first sample 0, or the interval
    from ``carried_s`` (the time of the sample before these, as a chunk of a longer run has it)."""
    time_s = np.asarray(time_s, dtype=np.float64)
    raw = np.zeros_like(time_s)
    raw[..., 1:] = np.diff(time_s, axis=-1)
    if carried_s is not None:
        raw[..., 0] = time_s[..., 0] - carried_s
    return raw


def counted_charge_ah(time_s: np.ndarray, current_a: np.ndarray) -> np.ndarray:
    """The charge counted from the first sample (Ah, positive discharged): ``cumsum(I_k dt_k)``
    over the intervals the filter integrates (:func:`sample_intervals`)."""
    return np.cumsum(current_a * sample_intervals(time_s)) / S_PER_H


@dataclass(frozen=True)
class Record:
    """One discharge record; ``soh`` is causal (known before the record starts).

    ``soc0`` is a known initial SOC (e.g. 1.0 right after a completed CC-CV charge);
    ``None`` means unknown, and the filter starts from the OCV of the first sample.
    ``rest_before_s`` is how long the cell rested since its previous record ended (``None``:
    unknown or no previous record); a profile's SOH forecast uses it. ``soh_measured`` is
    False where ``soh`` is a placeholder (a cell's first record, before any capacity was
    measured), which a profile's ``soh_prior`` replaces.
    """

    name: str
    time_s: np.ndarray
    current_a: np.ndarray
    voltage_v: np.ndarray
    temperature_c: np.ndarray
    soh: float = 1.0
    soc_true: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    soc0: float | None = None
    rest_before_s: float | None = None
    soh_measured: bool = True

    def __post_init__(self) -> None:
        n = len(self.time_s)
        for key in CHANNELS[1:]:
            if len(getattr(self, key)) != n:
                raise ValueError(
                    f"record {self.name!r}: {key} has {len(getattr(self, key))} samples, time_s has {n}"
                )
        if self.soc_true is not None and len(self.soc_true) != n:
            raise ValueError(f"record {self.name!r}: soc_true length differs from time_s")
        if not np.isfinite(self.soh) or self.soh <= 0.0:
            raise ValueError(f"record {self.name!r}: soh must be positive, got {self.soh}")
        if self.soc0 is not None and not 0.0 <= self.soc0 <= 1.0:
            raise ValueError(f"record {self.name!r}: soc0 must lie in [0, 1], got {self.soc0}")
        if self.rest_before_s is not None and not self.rest_before_s >= 0.0:
            raise ValueError(f"record {self.name!r}: rest_before_s must be >= 0, got {self.rest_before_s}")

    def __len__(self) -> int:
        return len(self.time_s)

    def from_sample(self, start: int, name: str, meta: dict | None = None) -> Record:
        """This record from sample ``start`` on (views of its arrays), its initial SOC unknown:
        a start mid-run, as after a controller reset. ``meta`` replaces the record's if given."""
        part = {k: getattr(self, k)[start:] for k in CHANNELS}
        soc_true = None if self.soc_true is None else self.soc_true[start:]
        return replace(
            self, name=name, soc_true=soc_true, soc0=None, meta=self.meta if meta is None else meta, **part
        )


@dataclass(frozen=True)
class SequenceBatch:
    """Records padded into ``(n_sequences, n_steps)`` arrays (padding repeats the last sample)."""

    names: tuple[str, ...]
    time_s: np.ndarray
    current_a: np.ndarray
    voltage_v: np.ndarray
    temperature_c: np.ndarray
    soh: np.ndarray
    length: np.ndarray
    soc_true: np.ndarray | None = None
    soc0: np.ndarray | None = None
    rest_before_s: np.ndarray | None = None
    soh_measured: np.ndarray | None = None

    @property
    def n_sequences(self) -> int:
        return self.time_s.shape[0]

    @property
    def n_steps(self) -> int:
        return self.time_s.shape[1]

    @property
    def dt_s(self) -> np.ndarray:
        """Sample intervals, 0 at the first sample and clipped to [0, MAX_DT_S] (Appendix B.6)."""
        return sample_intervals(self.time_s)

    @property
    def unobserved_s(self) -> np.ndarray:
        """The part of each interval beyond MAX_DT_S, whose charge is not counted (0 on padding)."""
        return unobserved_intervals(self.time_s)

    @property
    def uncounted_ah(self) -> np.ndarray:
        """Per sample, the charge a gap before it may have moved uncounted (:func:`uncounted_charge_ah`)."""
        return uncounted_charge_ah(self.current_a, previous_current_a(self.current_a), self.unobserved_s)

    @property
    def known_soc0(self) -> np.ndarray:
        """Known initial SOC per sequence, NaN where unknown."""
        return np.full(self.n_sequences, np.nan) if self.soc0 is None else self.soc0

    @property
    def known_rest_before_s(self) -> np.ndarray:
        """Rest before each sequence, NaN where unknown."""
        return np.full(self.n_sequences, np.nan) if self.rest_before_s is None else self.rest_before_s

    @property
    def known_soh_measured(self) -> np.ndarray:
        """Per sequence, whether its SOH was measured (False: a placeholder)."""
        return np.ones(self.n_sequences, dtype=bool) if self.soh_measured is None else self.soh_measured

    def forecast(self, profile) -> SequenceBatch:
        """The batch with the SOH a filter of ``profile`` uses (its SOH forecast over the rests)."""
        soh = profile.forecast_soh(self.soh, self.known_rest_before_s, self.known_soh_measured)
        return replace(self, soh=soh)

    @property
    def mask(self) -> np.ndarray:
        """True where a sample is real, False on padding."""
        return np.arange(self.n_steps)[None, :] < self.length[:, None]

    @classmethod
    def from_records(cls, records: list[Record]) -> SequenceBatch:
        """Stack records; padding holds the last real sample so no NaN reaches the filter."""
        if not records:
            raise ValueError("cannot build a batch from zero records")
        lengths = np.array([len(r) for r in records], dtype=np.int64)
        if lengths.min() < 1:
            empty = [r.name for r in records if len(r) == 0]
            raise ValueError(f"empty records: {empty}")
        n_steps = int(lengths.max())

        def stack(key: str) -> np.ndarray:
            out = np.empty((len(records), n_steps), dtype=np.float64)
            for row, rec in enumerate(records):
                values = np.asarray(getattr(rec, key), dtype=np.float64)
                out[row, : len(values)] = values
                out[row, len(values) :] = values[-1]
            return out

        has_truth = all(r.soc_true is not None for r in records)
        return cls(
            names=tuple(r.name for r in records),
            time_s=stack("time_s"),
            current_a=stack("current_a"),
            voltage_v=stack("voltage_v"),
            temperature_c=stack("temperature_c"),
            soh=np.array([r.soh for r in records], dtype=np.float64),
            length=lengths,
            soc_true=stack("soc_true") if has_truth else None,
            soc0=np.array([np.nan if r.soc0 is None else r.soc0 for r in records]),
            rest_before_s=np.array([np.nan if r.rest_before_s is None else r.rest_before_s for r in records]),
            soh_measured=np.array([r.soh_measured for r in records], dtype=bool),
        )

    def take(self, rows: np.ndarray) -> SequenceBatch:
        """A batch of the given rows (repeats allowed), e.g. one copy per perturbation."""
        rows = np.asarray(rows, dtype=np.int64)
        return SequenceBatch(
            names=tuple(self.names[i] for i in rows),
            time_s=self.time_s[rows],
            current_a=self.current_a[rows],
            voltage_v=self.voltage_v[rows],
            temperature_c=self.temperature_c[rows],
            soh=self.soh[rows],
            length=self.length[rows],
            soc_true=None if self.soc_true is None else self.soc_true[rows],
            soc0=None if self.soc0 is None else self.soc0[rows],
            rest_before_s=self.known_rest_before_s[rows],
            soh_measured=self.known_soh_measured[rows],
        )

    @staticmethod
    def concat(batches: list[SequenceBatch]) -> SequenceBatch:
        """Stack batches row-wise, padding to the longest."""
        n_steps = max(b.n_steps for b in batches)

        def grow(a: np.ndarray) -> np.ndarray:
            return np.concatenate([a, np.repeat(a[:, -1:], n_steps - a.shape[1], axis=1)], axis=1)

        def cat(key: str) -> np.ndarray | None:
            parts = [getattr(b, key) for b in batches]
            if any(p is None for p in parts):
                return None
            return np.concatenate([grow(p) for p in parts])

        return SequenceBatch(
            names=tuple(n for b in batches for n in b.names),
            time_s=cat("time_s"),
            current_a=cat("current_a"),
            voltage_v=cat("voltage_v"),
            temperature_c=cat("temperature_c"),
            soh=np.concatenate([b.soh for b in batches]),
            length=np.concatenate([b.length for b in batches]),
            soc_true=cat("soc_true"),
            soc0=np.concatenate([b.known_soc0 for b in batches]),
            rest_before_s=np.concatenate([b.known_rest_before_s for b in batches]),
            soh_measured=np.concatenate([b.known_soh_measured for b in batches]),
        )

    def unpad(self, values: np.ndarray) -> list[np.ndarray]:
        """Split a ``(n_sequences, n_steps)`` array back into per-record 1-D arrays."""
        return [values[i, : self.length[i]] for i in range(self.n_sequences)]
