"""Lost and late samples of a stream, found from its sample stamps alone.

A DDS reader whose queue overflows drops samples without telling the node that owns it, so
the only trace a node can see is a hole in the stamps. :class:`StampGapMonitor` takes each
received stamp and counts:

- **lost**: samples missing between two received stamps. With the expected period ``T``
  (given, or learned as the median of the first :data:`LEARN_INTERVALS` intervals of each
  record), an interval ``dt`` above :data:`GAP_FACTOR` ``T`` holds ``round(dt / T) - 1``
  missing samples; shorter intervals are jitter, never loss.
- **late**: samples whose stamp is not later than the newest one already received
  (out of order or repeated). A late sample also left the hole it was counted in.

An interval longer than ``record_gap_ns`` is a break between records (a cell at rest), not
loss; a learned period is learned again after it, since a new record may be sampled at
another rate (the NASA cycles are sampled every 9.4 s or 18.7 s). Samples lost before the
first received stamp, or after the last, cannot be seen. Counts are kept in total and per
period (:meth:`next_period`), for a node's ``/diagnostics``.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field

#: Intervals taken to learn the period (their median), and the intervals counted as a hole.
LEARN_INTERVALS = 8
GAP_FACTOR = 1.5


@dataclass
class StampGapMonitor:
    """Counts lost and late samples of one stream from its stamps (ns)."""

    #: Expected period, ns; 0: learned per record from the stream.
    expected_period_ns: int = 0
    #: An interval longer than this starts a new record: no loss is counted across it.
    record_gap_ns: int | None = None
    lost: int = 0
    late: int = 0
    received: int = 0
    lost_in_period: int = 0
    late_in_period: int = 0
    received_in_period: int = 0
    newest_ns: int | None = None
    learned_period_ns: int | None = None
    _learning: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.expected_period_ns < 0:
            raise ValueError(f"expected_period_ns must be >= 0, got {self.expected_period_ns}")

    @property
    def period_ns(self) -> int | None:
        """The period holes are measured in: the given one, else the learned one (``None`` while learning)."""
        return self.expected_period_ns or self.learned_period_ns

    def add(self, stamp_ns: int, new_record: bool = False) -> None:
        """One received sample; ``new_record``: the source says a record starts here (no hole before it)."""
        self.received += 1
        self.received_in_period += 1
        if self.newest_ns is not None and stamp_ns <= self.newest_ns:
            self.late += 1
            self.late_in_period += 1
            return
        previous, self.newest_ns = self.newest_ns, stamp_ns
        if previous is None:
            return
        dt = stamp_ns - previous
        if new_record or (self.record_gap_ns is not None and dt > self.record_gap_ns):
            self.learned_period_ns = None
            self._learning.clear()
            return
        if self.period_ns is None:
            self._learn(dt)
        else:
            self._count_hole(dt)

    def _learn(self, dt: int) -> None:
        self._learning.append(dt)
        if len(self._learning) < LEARN_INTERVALS:
            return
        self.learned_period_ns = max(1, int(statistics.median(self._learning)))
        for interval in self._learning:
            self._count_hole(interval)
        self._learning.clear()

    def _count_hole(self, dt: int) -> None:
        period = self.period_ns
        if dt > GAP_FACTOR * period:
            missing = round(dt / period) - 1
            self.lost += missing
            self.lost_in_period += missing

    @property
    def loss_fraction_in_period(self) -> float:
        """(lost + late) / samples due this period (received + lost); 0 for an empty period."""
        due = self.received_in_period + self.lost_in_period
        return (self.lost_in_period + self.late_in_period) / due if due else 0.0

    def values(self) -> dict[str, object]:
        """Diagnostic key values: totals, this period's counts, the period used."""
        period = self.period_ns
        return {
            "lost_samples": self.lost,
            "late_samples": self.late,
            "lost_this_period": self.lost_in_period,
            "late_this_period": self.late_in_period,
            "expected_period_s": period * 1e-9 if period else "learning",
        }

    def next_period(self) -> None:
        """Start a new diagnostics period."""
        self.lost_in_period = 0
        self.late_in_period = 0
        self.received_in_period = 0
