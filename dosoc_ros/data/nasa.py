"""NASA PCoE discharge cycles of cells B0005, B0006, B0007 and B0018.

Data: B. Saha and K. Goebel, "Battery Data Set", NASA Ames Prognostics Data Repository,
NASA Ames Research Center, 2007 (public domain). The project ships the discharge cycles
in ``dosoc_ros/data/nasa_pcoe/`` (see its ``SOURCE.md`` for provenance and cleaning).

- Current is negated once, here: the files are negative on discharge, the core is
  positive on discharge.
- Reference SOC (Appendix D): Coulomb counting from SOC 1 with the cycle's own measured
  capacity, clipped to [0, 1]. It is a training target and a yardstick, never an input.
- Known initial SOC: each cycle follows a completed CC-CV charge, so records carry
  ``soc0 = 1`` (a BMS knows when its charger terminated); the filter does not need to guess
  it from the flat top of the OCV curve.
- Causal SOH (Appendix B.2): cycle 1 is 1.0; cycle ``c`` is the measured capacity of
  cycle ``c - 1`` over the nominal 2.0 Ah.
- Rest before a cycle: from the cycle start times of ``cycles_index.csv`` (taken as UTC),
  the time from the last sample of the previous discharge to the first of this one, the
  same gap a node sees between the stamps of a bag made with ``dosoc bag from-nasa``.
  ``time_s`` restarts at 0 in every cycle; :func:`absolute_time_s` gives the time since
  the epoch (the cycle's start plus ``time_s``), from which a reader of an export recovers
  the same rests.
- LOBO folds (section 2.2.3): three training cells, each split chronologically into its
  first 80 % of cycles for fitting and last 20 % for validation; the fourth cell is test.
"""

from __future__ import annotations

import csv
import datetime as _dt
import gzip
import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np

from dosoc_ros.cell.soh import causal_soh
from dosoc_ros.data.records import Record, counted_charge_ah
from dosoc_ros.units import NS_PER_S

CELLS = ("B0005", "B0006", "B0007", "B0018")
#: Every discharge cycle starts right after a completed CC-CV charge (4.2 V, 20 mA cut-off):
#: its initial SOC is known to be full, the same fact the reference SOC starts from.
FULL_SOC = 1.0
NOMINAL_CAPACITY_AH = 2.0
FIT_FRACTION = 0.8
_COLUMNS = ("cycle", "time_s", "voltage_v", "current_a", "temperature_c", "capacity_ah", "ambient_c")


def data_file(name: str):
    """Path-like handle of a shipped NASA file."""
    return resources.files("dosoc_ros.data").joinpath("nasa_pcoe", name)


@lru_cache(maxsize=len(CELLS))
def _read_table(cell: str) -> np.ndarray:
    if cell not in CELLS:
        raise ValueError(f"unknown NASA cell {cell!r}; known: {', '.join(CELLS)}")
    with data_file(f"{cell}_discharge.csv.gz").open("rb") as raw, gzip.open(raw, "rt") as handle:
        table = np.loadtxt(handle, delimiter=",", skiprows=1, dtype=np.float64)
    if table.shape[1] != len(_COLUMNS):
        raise ValueError(f"NASA file for {cell}: expected columns {_COLUMNS}")
    return table


def reference_soc(time_s: np.ndarray, current_a: np.ndarray, capacity_ah: float) -> np.ndarray:
    """Appendix D: ``clip(1 - sum_j I_j dt_j / (3600 Q_c), 0, 1)`` (current positive on discharge)."""
    return np.clip(1.0 - counted_charge_ah(time_s, current_a) / capacity_ah, 0.0, 1.0)


def cycle_start_ns(cell: str) -> dict[int, int]:
    """Start time (ns since the epoch, UTC) of every discharge cycle of ``cell``."""
    with data_file("cycles_index.csv").open("r", encoding="utf-8") as handle:
        rows = [r for r in csv.DictReader(handle) if r["battery_id"] == cell and r["type"] == "discharge"]
    starts = {}
    for row in rows:
        when = _dt.datetime.fromisoformat(row["start_time"]).replace(tzinfo=_dt.UTC)
        starts[int(row["cycle"])] = int(when.timestamp()) * 10**9 + when.microsecond * 1000
    return starts


def absolute_time_s(record: Record) -> np.ndarray:
    """Sample times of a cycle of :func:`load_cell` in seconds since the epoch (UTC), to the
    millisecond (the resolution of both the start stamps and ``time_s``)."""
    return np.round(record.meta["start_s"] + record.time_s, 3)


def load_cell(cell: str) -> list[Record]:
    """All discharge cycles of one cell, in chronological order, with causal SOH and rest."""
    table = _read_table(cell)
    starts_ns = cycle_start_ns(cell)
    cycles = table[:, 0].astype(np.int64)
    starts = np.flatnonzero(np.r_[True, np.diff(cycles) != 0])
    ends = np.r_[starts[1:], len(cycles)]
    records = []
    previous_capacity = None
    previous_end_s = None
    previous_low_c = math.nan
    for start, end in zip(starts, ends, strict=True):
        rows = table[start:end]
        capacity = float(rows[0, 5])
        # the measured capacities of these cells (0.58 to 1.02 of nominal) lie within PLAUSIBLE_SOH,
        # and their first temperatures within 5 degC of the previous record's lowest
        soh = causal_soh(previous_capacity, NOMINAL_CAPACITY_AH, float(rows[0, 4]) - previous_low_c)
        previous_low_c = float(rows[:, 4].min())
        start_s = starts_ns[int(rows[0, 0])] / NS_PER_S
        rest_s = None if previous_end_s is None else max(float(start_s + rows[0, 1] - previous_end_s), 0.0)
        current = -rows[:, 3]
        records.append(
            Record(
                name=f"{cell}_c{int(rows[0, 0]):03d}",
                time_s=rows[:, 1].copy(),
                current_a=current,
                voltage_v=rows[:, 2].copy(),
                temperature_c=rows[:, 4].copy(),
                soh=soh,
                soc_true=reference_soc(rows[:, 1], current, capacity),
                meta={
                    "cell": cell,
                    "cycle": int(rows[0, 0]),
                    "capacity_ah": capacity,
                    "ambient_c": float(rows[0, 6]),
                    "start_s": start_s,
                },
                soc0=FULL_SOC,
                rest_before_s=rest_s,
                soh_measured=previous_capacity is not None,
            )
        )
        previous_capacity = capacity
        previous_end_s = start_s + rows[-1, 1]
    return records


@dataclass(frozen=True)
class LoboFold:
    """One leave-one-battery-out fold."""

    test_cell: str
    fit: list[Record]
    val: list[Record]
    test: list[Record]

    @property
    def train_cells(self) -> tuple[str, ...]:
        return tuple(c for c in CELLS if c != self.test_cell)


def chronological_split(
    records: list[Record], fraction: float = FIT_FRACTION
) -> tuple[list[Record], list[Record]]:
    """First ``fraction`` of the cycles, and the rest."""
    n_fit = round(len(records) * fraction)
    return records[:n_fit], records[n_fit:]


def lobo_fold(test_cell: str) -> LoboFold:
    """The fold that holds ``test_cell`` out."""
    if test_cell not in CELLS:
        raise ValueError(f"unknown NASA cell {test_cell!r}; known: {', '.join(CELLS)}")
    fit, val = [], []
    for cell in CELLS:
        if cell == test_cell:
            continue
        cell_fit, cell_val = chronological_split(load_cell(cell))
        fit += cell_fit
        val += cell_val
    return LoboFold(test_cell, fit, val, load_cell(test_cell))
