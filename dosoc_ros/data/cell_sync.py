"""Per-cell measurement messages joined into pack samples by exact header stamp, free of ROS.

In ``measurement_mode: cell_topics`` every cell publishes its own BatteryState on
``battery/cell_<i>/measurement``. The EKF node filters all cells in one vectorised step per
sample time, so the messages of one stamp are collected first. A stamp is complete when
every cell has reported it; it is then released, together with every older, incomplete
stamp (whose missing cells are marked absent, so their filters are left untouched). At most
``queue_size`` stamps wait: beyond that the oldest is released incomplete, so one silent
cell delays the others by at most ``queue_size`` samples and never stalls them. A message for
a stamp already released is late and refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PackSample:
    """One stamp's measurements of every cell; ``present`` is False where a cell did not report."""

    stamp_ns: int
    current_a: np.ndarray
    voltage_v: np.ndarray
    temperature_c: np.ndarray
    full: np.ndarray
    present: np.ndarray


class _Pending:
    """The cells of one stamp received so far."""

    def __init__(self, n_cells: int):
        self.values = np.full((3, n_cells), np.nan)
        self.full = np.zeros(n_cells, dtype=bool)
        self.present = np.zeros(n_cells, dtype=bool)


class StampSync:
    """Collects per-cell samples of ``n_cells`` cells and releases them as pack samples in stamp order."""

    def __init__(self, n_cells: int, queue_size: int):
        if n_cells < 1 or queue_size < 1:
            raise ValueError(f"n_cells and queue_size must be >= 1, got {n_cells}, {queue_size}")
        self.n_cells = n_cells
        self.queue_size = queue_size
        self.pending: dict[int, _Pending] = {}
        self.released_ns = -1
        self.incomplete = 0

    def add(
        self,
        cell: int,
        stamp_ns: int,
        current_a: float,
        voltage_v: float,
        temperature_c: float,
        full: bool = False,
    ) -> list[PackSample] | None:
        """Add one cell's sample; the pack samples now released (oldest first), ``None`` if late.

        A repeated sample of a cell for a pending stamp replaces the earlier one.
        """
        if not 0 <= cell < self.n_cells:
            raise ValueError(f"cell index {cell} outside 0..{self.n_cells - 1}")
        if stamp_ns <= self.released_ns:
            return None
        slot = self.pending.setdefault(stamp_ns, _Pending(self.n_cells))
        slot.values[:, cell] = (current_a, voltage_v, temperature_c)
        slot.full[cell] = full
        slot.present[cell] = True
        if slot.present.all():
            return self._release_through(stamp_ns)
        if len(self.pending) > self.queue_size:
            return self._release_through(min(self.pending))
        return []

    def _release_through(self, stamp_ns: int) -> list[PackSample]:
        out = []
        for stamp in sorted(s for s in self.pending if s <= stamp_ns):
            slot = self.pending.pop(stamp)
            self.incomplete += int(not slot.present.all())
            out.append(PackSample(stamp, *slot.values, slot.full, slot.present))
        self.released_ns = stamp_ns
        return out
