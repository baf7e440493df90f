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
import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from dosoc_ros.cell.soh import SocReader, causal_soh, discharged_ah, ran_full_swing, soh_was_measured
from dosoc_ros.data.csv_header import (
    Column,
    RepeatedHeaders,
    in_project_units,
    integer_cycles,
    merge_units_row,
    parse_row,
    resolve_columns,
    restarts_per_step,
)
from dosoc_ros.data.cycler_columns import (
    StateCodes,
    StateTally,
    StepClock,
    contradiction_note,
    restart_note,
    signed_by_state,
    state_note,
    states_sign,
)
from dosoc_ros.data.records import MAX_DT_S, Record
from dosoc_ros.data.screening import SampleScreen, ScreenLimits
from dosoc_ros.files import FileFormatError, atomic_write_text, read_text

REQUIRED_COLUMNS = ("time_s", "current_a", "voltage_v", "temperature_c")
OPTIONAL_COLUMNS = ("soh", "cycle", "soc0", "soc_true")
#: A cycler's columns that tell what its current and time do not (:mod:`.cycler_columns`).
CYCLER_COLUMNS = ("state", "step")
#: Every column a measurement file is read for.
WANTED_COLUMNS = (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS, *CYCLER_COLUMNS)
OUTPUT_COLUMNS = ("time_s", "soc_ekf", "soc", "soc_std", "innovation_v")
#: Largest ``soh`` a file may give (a fraction of the profile's capacity: 98 is a percentage).
SOH_MAX = 1.5


@dataclass(frozen=True)
class MeasurementTable:
    """Columns of a measurement CSV as float arrays (NaN where a field was empty)."""

    path: str
    columns: dict[str, np.ndarray]
    #: The header's line in the file (after comment lines), for errors that name a data row's line.
    header_line: int = 1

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


def csv_rows(text: TextIO) -> tuple[Iterator[list[str]], int, str]:
    """A csv reader past the lines before the header (blank, or ``#`` comments as loggers write),
    splitting on the header's delimiter: ``,`` unless the header has none and has ``;`` or a tab
    (a European or a spreadsheet's tab-separated export); the number of lines skipped, and the
    delimiter."""
    skipped = 0
    line = text.readline()
    while line and (not line.strip() or line.lstrip().startswith("#")):
        skipped += 1
        line = text.readline()
    delimiter = ","
    if "," not in line:
        delimiter = ";" if ";" in line else "\t" if "\t" in line else ","
    head = [line] if line else []
    if line:
        head = _with_units_row(line, text.readline(), delimiter)
    return csv.reader(itertools.chain(head, text), delimiter=delimiter), skipped, delimiter


def _with_units_row(line: str, second: str, delimiter: str) -> list[str]:
    """The header line and the line under it; a units row there is merged into the header
    (:func:`~dosoc_ros.data.csv_header.merge_units_row`) and left as a blank line, so every
    later line keeps its number."""
    if not second:
        return [line]
    header, row = (next(csv.reader([text], delimiter=delimiter), []) for text in (line, second))
    merged = merge_units_row([h.strip() for h in header], row)
    if merged is None:
        return [line, second]
    out = io.StringIO()
    csv.writer(out, delimiter=delimiter).writerow(merged)
    return [out.getvalue(), "\n"]


#: Where a read tells what it did to a file or what looks wrong in it: ``tell(kind, text)``, ``kind``
#: ``"note"`` or ``"warning"`` (the commands print it on stderr).
Tell = Callable[[str, str], None]


@dataclass(frozen=True)
class ReadOptions:
    """What a user says about a file that its columns do not: the sign of its current
    (``current_sign`` -1: positive on charge, as Arbin, Neware and BioLogic log it) and the cell
    temperature where it gives none (``temperature_c``: no column, or an empty field before any
    was measured; after one the last measured holds, as ``ekf_node`` does); and where the read's
    notes and warnings go (``tell``; None: nowhere)."""

    current_sign: float = 1.0
    temperature_c: float | None = None
    tell: Tell | None = field(default=None, compare=False, repr=False)

    def note(self, text: str | None) -> None:
        """Tell ``text`` as a note (None: nothing to tell)."""
        if text is not None and self.tell is not None:
            self.tell("note", text)

    def warn(self, text: str | None) -> None:
        """Tell ``text`` as a warning (None: nothing to tell)."""
        if text is not None and self.tell is not None:
            self.tell("warning", text)

    def required(self, columns: tuple[str, ...]) -> tuple[str, ...]:
        """The columns a file must have when read so: no temperature where one is given."""
        return columns if self.temperature_c is None else tuple(c for c in columns if c != "temperature_c")


#: A file read as it is written: its current positive on discharge, its temperatures its own.
AS_WRITTEN = ReadOptions()


class AsTold:
    """Parsed rows of a file, block by block in file order, in the core's convention: a step's own
    time joined into one running time (:class:`~.cycler_columns.StepClock`, where the time column
    is one beside a step index); the current's sign turned by ``options``; a temperature column
    of ``options.temperature_c`` where the file has none, else each empty temperature field the
    last measured one (``options.temperature_c`` before any; left empty without it, so the screen
    skips the row). ``filled`` counts the fields taken so; ``names`` are the columns of the blocks
    it returns. A state column's texts are read by ``codes``; after the last block :meth:`finish`
    says whether they sign the current (an unsigned Maccor ``Amps``), which :meth:`resign` then
    does to every block again (``cells``: the header cell of each column, for the notes)."""

    def __init__(
        self,
        names: tuple[str, ...],
        options: ReadOptions,
        cells: dict[str, str] | None = None,
        path: str = "",
    ) -> None:
        self.options = options
        self.appended = options.temperature_c is not None and "temperature_c" not in names
        self.names = names + (("temperature_c",) if self.appended else ())
        self.last_c = math.nan if options.temperature_c is None else options.temperature_c
        self.filled = 0
        self.cells, self.path = cells or {name: name for name in names}, path
        self.codes = StateCodes()
        self.states = StateTally() if {"state", "current_a"} <= set(names) else None
        stepped = {"step", "time_s"} <= set(names) and restarts_per_step(self.cells["time_s"])
        self.clock = StepClock() if stepped else None

    @classmethod
    def of(cls, columns: list[Column], header: list[str], options: ReadOptions, path) -> AsTold:
        """The reading of a file whose header ``header`` gave ``columns``."""
        return cls(
            tuple(c.name for c in columns), options, {c.name: header[c.index] for c in columns}, str(path)
        )

    def __call__(self, block: np.ndarray) -> np.ndarray:
        if self.appended:
            block = np.column_stack([block, np.full(len(block), self.last_c)])
            self.filled += len(block)
        if self.clock is not None:
            t = self.names.index("time_s")
            block[:, t] = self.clock(block[:, t], block[:, self.names.index("step")])
        if self.states is not None:
            current, state = block[:, self.names.index("current_a")], block[:, self.names.index("state")]
            self.states.add(current, state, self.options.current_sign)
        if self.options.current_sign != 1.0:
            block[:, self.names.index("current_a")] *= self.options.current_sign
        if not self.appended and "temperature_c" in self.names:
            self._hold_temperatures(block[:, self.names.index("temperature_c")])
        return block

    def finish(self, restarts: int) -> bool:
        """Tell what the read did (steps joined, records cut at ``restarts`` of the time, the current
        signed by the state) and whether every block must be signed by its state (:meth:`resign`);
        a state that cannot sign an unsigned current stops with ``FileFormatError``."""
        self.options.note(self.clock.note(self.cells) if self.clock is not None else None)
        self.options.warn(restart_note(restarts, self.cells))
        if self.states is None:
            return False
        signs = states_sign(self.states, self.codes, self.cells, self.path)
        if signs:
            self.options.note(state_note(self.states, self.cells, self.options.current_sign))
        else:
            self.options.warn(contradiction_note(self.states, self.cells, self.options.current_sign))
        return signs

    def resign(self, block: np.ndarray) -> np.ndarray:
        """A block of this read's rows with its current signed by its state, in place."""
        i = self.names.index("current_a")
        block[:, i] = signed_by_state(block[:, i], block[:, self.names.index("state")])
        return block

    def _hold_temperatures(self, temperature: np.ndarray) -> None:
        """Each empty field of ``temperature`` (a column view) the last measured value, in place."""
        missing = np.isnan(temperature)
        if missing.any():
            measured = np.where(missing, -1, np.arange(len(temperature)))
            latest = np.maximum.accumulate(measured)
            held = np.where(latest >= 0, temperature[np.maximum(latest, 0)], self.last_c)
            self.filled += int(np.count_nonzero(missing & np.isfinite(held)))
            temperature[:] = held
        finite = np.flatnonzero(np.isfinite(temperature))
        if len(finite):
            self.last_c = float(temperature[finite[-1]])


def read_table(
    path: str | Path, required: tuple[str, ...] = REQUIRED_COLUMNS, options: ReadOptions = AS_WRITTEN
) -> MeasurementTable:
    """Read a measurement CSV, plain or gzip-compressed (told by its bytes, so ``.csv.gz`` works),
    in the core's convention (``options``); a missing file, a binary file, a missing column or a
    non-number is named in the error."""
    path = Path(path)
    reader, skipped, delimiter = csv_rows(io.StringIO(read_text(path, "input")))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise FileFormatError(f"input {path}: empty file (no header row)") from None
    columns = resolve_columns(header, WANTED_COLUMNS, options.required(required), path)
    told = AsTold.of(columns, header, options, path)
    rows: list[list[float]] = []
    repeats = RepeatedHeaders(header)
    for line_no, row in enumerate(reader, start=2 + skipped):
        if row and any(f.strip() for f in row) and not repeats.skip(row, line_no):
            rows.append(parse_row(row, columns, header, line_no, path, delimiter != ",", told.codes))
    options.note(repeats.note())
    if not rows:
        raise FileFormatError(f"input {path}: no data rows")
    data = told(in_project_units(rows, columns))
    restarts = 0 if "cycle" in told.names else int(TimeResets().ids(data[:, told.names.index("time_s")])[-1])
    if told.finish(restarts):
        told.resign(data)
    values = {name: data[:, j] for j, name in enumerate(told.names)}
    return MeasurementTable(str(path), values, header_line=1 + skipped)


class TimeResets:
    """Record ids of a file without a ``cycle`` column, block by block: a new record starts where
    ``time_s`` restarts, falling back by more than :data:`MAX_DT_S` below the record's latest time
    and going on from there (a logger's new test, files joined end to end). Without this every
    row after a restart fails the screen's time test until the time passes its old maximum, and
    the output holds one stale estimate there.

    A restart is taken at the second row of the new clock, later than the first: rows that fall
    back (one, or the same value repeated) and are followed by the old clock again are a glitch,
    which the screen skips as before. The rows of the new clock before that second one then join
    the new record too, so that it keeps its first sample (and the ``soc0`` written there); where
    they lay in an earlier block of rows, they stay with the record before (skipped as not
    increasing).
    """

    def __init__(self) -> None:
        self.latest_s = -math.inf
        self.pending_s: float | None = None
        self.record = 0

    def ids(self, time_s: np.ndarray) -> np.ndarray:
        """The record id of every row of the next block (NaN times keep the current record)."""
        ids = np.full(len(time_s), self.record, dtype=np.int64)
        finite = np.isfinite(time_s)
        running = np.maximum.accumulate(np.where(finite, time_s, -math.inf))
        if self.pending_s is None and not np.any(
            time_s[finite] < np.maximum(running, self.latest_s)[finite] - MAX_DT_S
        ):
            self.latest_s = max(self.latest_s, float(running[-1])) if len(time_s) else self.latest_s
            return ids
        pending: list[int] = []
        for i, t in enumerate(time_s.tolist()):
            if math.isfinite(t):
                record = self.record
                self._row(t)
                if self.record != record:  # the second row of a new clock: its first ones join it
                    ids[pending] = self.record
                if self.pending_s is None:
                    pending.clear()
                else:
                    pending.append(i)
            ids[i] = self.record
        return ids

    def _row(self, t: float) -> None:
        if t >= self.latest_s - MAX_DT_S:
            self.latest_s, self.pending_s = max(self.latest_s, t), None
        elif self.pending_s is not None and t > self.pending_s:
            self.record += 1
            self.latest_s, self.pending_s = t, None
        else:
            self.pending_s = t


def record_suffix(has_cycle: bool, cycle: int, n_records: int) -> str:
    """``_c<cycle>`` for a file's cycles, ``_r<n>`` for the records of a file whose clock restarted."""
    if has_cycle:
        return f"_c{cycle}"
    return f"_r{cycle + 1}" if n_records > 1 else ""


def _cycle_ids(table: MeasurementTable) -> np.ndarray:
    if not table.has("cycle"):
        return TimeResets().ids(table.columns["time_s"])
    return integer_cycles(table.columns["cycle"], table.header_line + 1, table.path)


def split_records(
    table: MeasurementTable,
    capacity_ah: float,
    limits: ScreenLimits | None = None,
    read_soc: SocReader | None = None,
) -> RecordSet:
    """Screen every row and cut the table into one record per cycle (in order of appearance);
    ``read_soc`` tells whether a record ran from full to empty, so that its delivered charge is
    the next one's SOH (:func:`~dosoc_ros.cell.soh.ran_full_swing`; None: every record did)."""
    cycles = _cycle_ids(table)
    screen = SampleScreen(limits or ScreenLimits())
    cols = table.columns
    order = list(dict.fromkeys(cycles.tolist()))
    records, rows = [], []
    discharged_prev_ah: float | None = None
    previous_end_s: float | None = None
    previous_low_c: float | None = None
    previous_swing = True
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
        change_c = temperature_change_c(first_finite(cols["temperature_c"][keep]), previous_low_c)
        given_soh = first_finite(cols["soh"][keep]) if table.has("soh") else None
        soh, measured = record_soh(
            given_soh, discharged_prev_ah, capacity_ah, table.path, change_c, previous_swing
        )
        previous_low_c = lowest_c(cols["temperature_c"][keep])
        soc0 = first_finite(cols["soc0"][keep]) if table.has("soc0") else None
        ends = tuple(cols[k][keep[[0, -1]]] for k in ("voltage_v", "current_a", "temperature_c"))
        previous_swing = ran_full_swing(read_soc, ends, soh, soc0)
        rest_s = rest_before_s(time_s[0], previous_end_s)
        dt = np.clip(np.diff(time_s, prepend=time_s[0]), 0.0, MAX_DT_S)
        discharged_prev_ah = float(discharged_ah(current, dt))
        previous_end_s = float(time_s[-1])
        soc_true = cols["soc_true"][keep] if table.has("soc_true") else None
        records.append(
            Record(
                name=f"{Path(table.path).stem}" + record_suffix(table.has("cycle"), cycle, len(order)),
                time_s=time_s,
                current_a=current,
                voltage_v=cols["voltage_v"][keep],
                temperature_c=cols["temperature_c"][keep],
                soh=soh,
                soc_true=soc_true,
                meta={"cycle": int(cycle), "source": table.path, "soh_given": given_soh is not None},
                soc0=soc0,
                rest_before_s=rest_s,
                soh_measured=measured,
            )
        )
        rows.append(keep)
    return RecordSet(records, rows, screen, gaps)


def record_soh(
    soh_value: float | None,
    discharged_prev_ah: float | None,
    capacity_ah: float,
    path: str,
    temperature_change_c: float = 0.0,
    swing: bool = True,
) -> tuple[float, bool]:
    """A record's SOH and whether it was measured: its first finite ``soh`` value, else the causal rule.

    A record whose ``soh`` fields are all empty (a cell's first cycle, whose capacity nobody
    measured yet) takes the causal rule, which marks a first record as a placeholder;
    ``temperature_change_c`` is its first temperature minus the previous record's lowest
    (:func:`temperature_change_c`), ``swing`` whether the previous record ran from full to empty.
    """
    if soh_value is not None:
        if not 0.0 < soh_value <= SOH_MAX:
            hint = " (a percentage? divide by 100)" if soh_value > SOH_MAX else ""
            raise FileFormatError(
                f"input {path}: column soh must be a fraction of the profile's capacity in "
                f"(0, {SOH_MAX:g}], got {soh_value:g}{hint}"
            )
        return soh_value, True
    return (
        causal_soh(discharged_prev_ah, capacity_ah, temperature_change_c, swing),
        soh_was_measured(discharged_prev_ah, capacity_ah, temperature_change_c, swing),
    )


def temperature_change_c(first_c: float | None, previous_low_c: float | None) -> float:
    """A record's first finite temperature minus the previous record's lowest (NaN where either is
    unknown): what :func:`~dosoc_ros.cell.soh.soh_was_measured` compares."""
    if first_c is None or previous_low_c is None or not math.isfinite(previous_low_c):
        return math.nan
    return first_c - previous_low_c


def lowest_c(temperature_c: np.ndarray) -> float:
    """The lowest finite temperature of a record (NaN if none)."""
    finite = temperature_c[np.isfinite(temperature_c)]
    return float(finite.min()) if len(finite) else math.nan


def rest_before_s(start_s: float, previous_end_s: float | None) -> float | None:
    """The rest since the previous cycle of the file, where time runs on from one to the next."""
    if previous_end_s is None or start_s < previous_end_s:
        return None
    return float(start_s - previous_end_s)


def first_finite(values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return float(finite[0]) if len(finite) else None


def format_row(values: np.ndarray) -> str:
    """One output line: the first value (``time_s``) as the shortest text that reads back to the
    same float, so an absolute time (epoch seconds, as ``dosoc data nasa`` writes) keeps its
    sub-second digits and every output row still names its input row; the estimates to 9
    significant digits; NaN as an empty field (as Python floats, twice as fast as numpy's)."""
    first, *rest = values.tolist()
    head = repr(first) if math.isfinite(first) else ""
    return ",".join([head, *(f"{x:.9g}" if math.isfinite(x) else "" for x in rest)]) + "\n"


def write_estimates(path: str | Path, columns: dict[str, np.ndarray]) -> Path:
    """Write the output CSV atomically; NaN becomes an empty field."""
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    for row in data:
        buf.write(format_row(row))
    return atomic_write_text(path, buf.getvalue())
