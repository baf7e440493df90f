"""The CSV schema of the command line: measurements in, estimates out.

Input: a header row, columns in any order, as UTF-8 text or gzip-compressed UTF-8 text
(``.csv.gz``, told by its bytes). Required: ``time_s, current_a`` (positive on discharge),
``voltage_v, temperature_c``. Optional: ``soh`` (used when present),
``cycle`` (integer; each cycle is its own discharge record and the filter restarts),
``soc0`` (initial SOC of a record, read from its first accepted row; otherwise the OCV of
that row is used), ``soc_true`` (reference SOC, for training and evaluation only). Other
columns are ignored. Empty fields read as NaN.

Without ``soh``, cycle ``c`` uses the charge discharged in cycle ``c - 1`` (positive
current only) over the profile's ``capacity_ah``; the first cycle uses 1.0. If ``time_s``
runs on from one cycle to the next, the time between them is the rest the profile's SOH
forecast uses (:meth:`~dosoc_ros.cell.profile.CellProfile.forecast_soh`).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.soh import causal_soh, discharged_ah, soh_was_measured
from dosoc_ros.data.records import MAX_DT_S, Record
from dosoc_ros.data.screening import SampleScreen, ScreenLimits
from dosoc_ros.files import FileFormatError, atomic_write_text, read_text

REQUIRED_COLUMNS = ("time_s", "current_a", "voltage_v", "temperature_c")
OPTIONAL_COLUMNS = ("soh", "cycle", "soc0", "soc_true")
OUTPUT_COLUMNS = ("time_s", "soc_ekf", "soc", "soc_std", "innovation_v")


@dataclass(frozen=True)
class MeasurementTable:
    """Columns of a measurement CSV as float arrays (NaN where a field was empty)."""

    path: str
    columns: dict[str, np.ndarray]

    @property
    def n_rows(self) -> int:
        return len(self.columns["time_s"])

    def has(self, name: str) -> bool:
        return name in self.columns


@dataclass(frozen=True)
class RecordSet:
    """Records cut from a table, with the table row of every record sample."""

    records: list[Record]
    rows: list[np.ndarray]
    screen: SampleScreen
    gaps_clipped: int


def _parse(value: str) -> float:
    value = value.strip()
    if not value:
        return math.nan
    return float(value)


def read_table(path: str | Path, required: tuple[str, ...] = REQUIRED_COLUMNS) -> MeasurementTable:
    """Read a measurement CSV, plain or gzip-compressed (told by its bytes, so ``.csv.gz`` works);
    a missing file, a binary file, a missing column or a non-number is named in the error."""
    path = Path(path)
    text = read_text(path, "input")
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise FileFormatError(f"input {path}: empty file (no header row)") from None
    missing = [c for c in required if c not in header]
    if missing:
        raise FileFormatError(f"input {path}: missing column(s) {missing}; header is {header}")
    wanted = [c for c in (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS) if c in header]
    index = {c: header.index(c) for c in wanted}
    values: dict[str, list[float]] = {c: [] for c in wanted}
    for line_no, row in enumerate(reader, start=2):
        if not row or all(not f.strip() for f in row):
            continue
        for name, col in index.items():
            try:
                values[name].append(_parse(row[col]) if col < len(row) else math.nan)
            except ValueError:
                raise FileFormatError(
                    f"input {path}, line {line_no}: column {name} is not a number: {row[col]!r}"
                ) from None
    if not values["time_s"]:
        raise FileFormatError(f"input {path}: no data rows")
    return MeasurementTable(str(path), {k: np.asarray(v, dtype=np.float64) for k, v in values.items()})


def _cycle_ids(table: MeasurementTable) -> np.ndarray:
    if not table.has("cycle"):
        return np.zeros(table.n_rows, dtype=np.int64)
    cycle = table.columns["cycle"]
    bad = ~np.isfinite(cycle) | (cycle != np.round(cycle))
    if bad.any():
        line = int(np.flatnonzero(bad)[0]) + 2
        raise FileFormatError(f"input {table.path}, line {line}: column cycle must be an integer")
    return cycle.astype(np.int64)


def split_records(
    table: MeasurementTable,
    capacity_ah: float,
    limits: ScreenLimits | None = None,
) -> RecordSet:
    """Screen every row and cut the table into one record per cycle (in order of appearance)."""
    cycles = _cycle_ids(table)
    screen = SampleScreen(limits or ScreenLimits())
    cols = table.columns
    order = list(dict.fromkeys(cycles.tolist()))
    records, rows = [], []
    discharged_prev_ah: float | None = None
    previous_end_s: float | None = None
    gaps = 0
    for cycle in order:
        screen.reset_time()
        candidate = np.flatnonzero(cycles == cycle)
        keep = [
            r
            for r in candidate
            if screen.check(
                cols["time_s"][r], cols["current_a"][r], cols["voltage_v"][r], cols["temperature_c"][r]
            )
            is None
        ]
        if not keep:
            continue
        keep = np.asarray(keep)
        time_s = cols["time_s"][keep]
        current = cols["current_a"][keep]
        gaps += int(np.sum(np.diff(time_s) > MAX_DT_S))
        soh, measured = _record_soh(table, keep, discharged_prev_ah, capacity_ah)
        rest_s = rest_before_s(time_s[0], previous_end_s)
        dt = np.clip(np.diff(time_s, prepend=time_s[0]), 0.0, MAX_DT_S)
        discharged_prev_ah = float(discharged_ah(current, dt))
        previous_end_s = float(time_s[-1])
        soc_true = cols["soc_true"][keep] if table.has("soc_true") else None
        records.append(
            Record(
                name=f"{Path(table.path).stem}" + (f"_c{cycle}" if table.has("cycle") else ""),
                time_s=time_s,
                current_a=current,
                voltage_v=cols["voltage_v"][keep],
                temperature_c=cols["temperature_c"][keep],
                soh=soh,
                soc_true=soc_true,
                meta={"cycle": int(cycle), "source": table.path},
                soc0=first_finite(cols["soc0"][keep]) if table.has("soc0") else None,
                rest_before_s=rest_s,
                soh_measured=measured,
            )
        )
        rows.append(keep)
    return RecordSet(records, rows, screen, gaps)


def _record_soh(
    table: MeasurementTable, keep: np.ndarray, discharged_prev_ah: float | None, capacity_ah: float
) -> tuple[float, bool]:
    """A record's SOH and whether it was measured, from its rows ``keep`` (:func:`record_soh`)."""
    value = first_finite(table.columns["soh"][keep]) if table.has("soh") else None
    return record_soh(value, discharged_prev_ah, capacity_ah, table.path)


def record_soh(
    soh_value: float | None, discharged_prev_ah: float | None, capacity_ah: float, path: str
) -> tuple[float, bool]:
    """A record's SOH and whether it was measured: its first finite ``soh`` value, else the causal rule.

    A record whose ``soh`` fields are all empty (a cell's first cycle, whose capacity nobody
    measured yet) takes the causal rule, which marks a first record as a placeholder.
    """
    if soh_value is not None:
        if soh_value <= 0.0:
            raise FileFormatError(f"input {path}: column soh must be positive, got {soh_value}")
        return soh_value, True
    return causal_soh(discharged_prev_ah, capacity_ah), soh_was_measured(discharged_prev_ah)


def rest_before_s(start_s: float, previous_end_s: float | None) -> float | None:
    """The rest since the previous cycle of the file, where time runs on from one to the next."""
    if previous_end_s is None or start_s < previous_end_s:
        return None
    return float(start_s - previous_end_s)


def first_finite(values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return float(finite[0]) if len(finite) else None


def format_row(values: np.ndarray) -> str:
    """One output line: each value to 9 significant digits, NaN as an empty field (as Python
    floats, which format as numpy's do, twice as fast)."""
    return ",".join(f"{x:.9g}" if math.isfinite(x) else "" for x in values.tolist()) + "\n"


def write_estimates(path: str | Path, columns: dict[str, np.ndarray]) -> Path:
    """Write the output CSV atomically; NaN becomes an empty field."""
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    for row in data:
        buf.write(format_row(row))
    return atomic_write_text(path, buf.getvalue())
