"""Measurement CSVs of any size in bounded memory: the streaming form of :mod:`.csv_table`.

``dosoc estimate`` must not hold a file in memory: one 100k-row record beside 99 short ones
padded to a (100, 100k) batch took 2.7 GB. Here a file is read once, a block of rows at a
time, into a binary spool on disk (float64, row-major); each cycle is then screened and cut
from the spool, its accepted samples going to a second spool, contiguous per record, from
which the filter reads them in chunks of time steps; the estimates of every input row go to a
third spool, and the output CSV is formatted from the spools block by block and renamed into
place. Memory holds blocks and one small :class:`RecordPlan` per record, never the file.

The rules are :mod:`.csv_table`'s: the same columns and errors, the same screen, the same
causal SOH (its charge summed in numpy's own pairwise order, so to the bit) and the same
output format, so the estimates equal those of the whole-file path for every row.
"""

from __future__ import annotations

import contextlib
import gzip
import io
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from dosoc_ros.cell.soh import SocReader, ran_full_swing, soh_refused
from dosoc_ros.data.csv_header import (
    Column,
    RepeatedHeaders,
    in_project_units,
    integer_cycles,
    parse_row,
    resolve_columns,
)
from dosoc_ros.data.csv_table import (
    AS_WRITTEN,
    OUTPUT_COLUMNS,
    REQUIRED_COLUMNS,
    WANTED_COLUMNS,
    AsTold,
    ReadOptions,
    TimeResets,
    csv_rows,
    first_finite,
    format_row,
    lowest_c,
    record_soh,
    record_suffix,
    rest_before_s,
    temperature_change_c,
)
from dosoc_ros.data.records import MAX_DT_S
from dosoc_ros.data.screening import SampleScreen, ScreenLimits
from dosoc_ros.files import (
    GZIP_MAGIC,
    TEXT_HEAD_BYTES,
    FileFormatError,
    _not_text,
    atomic_output,
    decode_errors,
    text_encoding,
)
from dosoc_ros.units import S_PER_H

#: Rows parsed, screened or written per block (about 4 MB of float64 at 8 columns).
BLOCK_ROWS = 65_536
#: Samples summed at once for a record's discharged charge (larger records split as numpy does).
SUM_BLOCK = 1 << 16
#: Numpy adds up to this many values in one unrolled loop and splits longer sums in two.
NUMPY_PAIRWISE_BLOCK = 128
#: Columns of the accepted-sample spool: the measurement and the sample's row within its cycle.
KEPT_COLUMNS = ("time_s", "current_a", "voltage_v", "temperature_c", "row")


class Spool:
    """A float64 matrix of ``width`` columns in a file, row-major: appended, read and overwritten
    by row ranges, so that only the rows in use are in memory."""

    def __init__(self, path: Path, width: int):
        self.path = path
        self.width = width
        self.n_rows = 0
        self._fh = open(path, "w+b")  # noqa: SIM115 (closed by close(); lives as long as the spool)

    def append(self, block: np.ndarray) -> int:
        """Add rows ``(n, width)`` at the end; returns the index of the first."""
        start = self.n_rows
        self.write_at(start, block)
        return start

    def write_at(self, start: int, block: np.ndarray) -> None:
        block = np.ascontiguousarray(block, dtype=np.float64).reshape(-1, self.width)
        self._fh.seek(start * self.width * 8)
        block.tofile(self._fh)
        self.n_rows = max(self.n_rows, start + len(block))

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``[start, stop)`` as a ``(stop - start, width)`` array."""
        count = max(stop - start, 0)
        self._fh.seek(start * self.width * 8)
        data = np.fromfile(self._fh, dtype=np.float64, count=count * self.width)
        return data.reshape(count, self.width)

    def close(self) -> None:
        self._fh.close()


# --- reading ---------------------------------------------------------------------------------


@contextlib.contextmanager
def open_csv_text(path: str | Path, what: str = "input") -> Iterator[TextIO]:
    """The text of ``path`` as a stream (decompressed when its bytes are gzip; its encoding by
    :func:`~dosoc_ros.files.text_encoding`), with the
    refusals of :func:`dosoc_ros.files.read_text`: a file that is not text says what it looks like."""
    path = Path(path)
    try:
        raw = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise FileFormatError(f"{what} {path}: cannot read ({exc.strerror or exc})") from exc
    with raw:
        compressed = raw.read(2) == GZIP_MAGIC
        raw.seek(0)
        binary = gzip.GzipFile(fileobj=raw, mode="rb") if compressed else raw
        try:
            encoding = _check_head(binary, path, what, compressed)
            yield io.TextIOWrapper(binary, encoding=encoding, errors=decode_errors(encoding), newline="")
        except (EOFError, zlib.error, gzip.BadGzipFile) as exc:
            raise FileFormatError(f"{what} {path}: gzip data is corrupt or truncated ({exc})") from exc


def _check_head(binary, path: Path, what: str, compressed: bool) -> str:
    """The encoding of the file's text (:func:`~dosoc_ros.files.text_encoding`); a file whose first
    bytes are not text is refused, naming what it looks like instead."""
    head = binary.read(TEXT_HEAD_BYTES)
    binary.seek(0)
    encoding = text_encoding(head)
    if encoding is None:  # never UTF-8 (text_encoding takes any UTF-8), so this decode says where
        try:
            head.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FileFormatError(f"{what} {path}: {_not_text(head, exc, compressed)}") from None
    return encoding


@dataclass
class SpooledTable:
    """A measurement CSV copied to a :class:`Spool`: its columns (``names``, in spool order), and
    the rows of every cycle as runs of consecutive rows, in order of first appearance."""

    path: str
    names: tuple[str, ...]
    rows: Spool
    cycles: dict[int, list[tuple[int, int]]] = field(default_factory=dict)
    #: Temperature fields the file left empty that were read as the last measured (or given) one.
    temperatures_filled: int = 0

    @property
    def n_rows(self) -> int:
        return self.rows.n_rows

    def has(self, name: str) -> bool:
        return name in self.names

    def index(self, name: str) -> int:
        return self.names.index(name)

    def empty_columns(self, names: tuple[str, ...]) -> list[str]:
        """Those of ``names`` with no finite value in any row (read a block at a time)."""
        cols = [self.index(n) for n in names]
        seen = np.zeros(len(cols), dtype=bool)
        for lo in range(0, self.n_rows, BLOCK_ROWS):
            seen |= np.isfinite(self.rows.read(lo, min(lo + BLOCK_ROWS, self.n_rows))[:, cols]).any(axis=0)
            if seen.all():
                break
        return [n for n, s in zip(names, seen, strict=True) if not s]

    def add_cycles(self, start: int, cycle_ids: np.ndarray) -> None:
        """Record the cycles of rows ``start ...``, extending the last run where a cycle goes on."""
        edges = np.flatnonzero(np.diff(cycle_ids)) + 1
        for lo, hi in zip(np.r_[0, edges], np.r_[edges, len(cycle_ids)], strict=True):
            runs = self.cycles.setdefault(int(cycle_ids[lo]), [])
            if runs and runs[-1][1] == start + lo:
                runs[-1] = (runs[-1][0], start + hi)
            else:
                runs.append((start + lo, start + hi))


def spool_table(
    path: str | Path,
    directory: Path,
    required: tuple[str, ...] = REQUIRED_COLUMNS,
    options: ReadOptions = AS_WRITTEN,
) -> SpooledTable:
    """Read a measurement CSV into a spool in ``directory``, block by block, in the core's
    convention (``options``); the errors are :func:`~dosoc_ros.data.csv_table.read_table`'s
    (missing column, non-number with its line)."""
    path = Path(path)
    with open_csv_text(path) as text:
        reader, skipped, delimiter = csv_rows(text)
        try:
            header = [h.strip() for h in _next_row(reader, path)]
        except StopIteration:
            raise FileFormatError(f"input {path}: empty file (no header row)") from None
        columns = resolve_columns(header, WANTED_COLUMNS, options.required(required), path)
        told = AsTold.of(columns, header, options, path)
        names = told.names
        table = SpooledTable(str(path), names, Spool(directory / "rows.f64", len(names)))
        resets = None if "cycle" in names else TimeResets()
        repeats = RepeatedHeaders(header)
        blocks = _parsed_blocks(
            reader, columns, header, path, 1 + skipped, delimiter != ",", told.codes, repeats
        )
        for parsed in blocks:
            block = told(parsed)
            start = table.rows.append(block)
            if resets is None:
                cycle_ids = _cycle_ids(block, names, start, path, 1 + skipped)
            else:
                cycle_ids = resets.ids(block[:, names.index("time_s")])
            table.add_cycles(start, cycle_ids)
        table.temperatures_filled = told.filled
        options.note(repeats.note())
    if table.n_rows == 0:
        raise FileFormatError(f"input {path}: no data rows")
    if told.finish(0 if resets is None else resets.record):
        _resign(table, told)
    return table


def _resign(table: SpooledTable, told: AsTold) -> None:
    """Sign the spooled current by its state (:meth:`~.csv_table.AsTold.resign`), a block at a time."""
    for lo in range(0, table.n_rows, BLOCK_ROWS):
        table.rows.write_at(lo, told.resign(table.rows.read(lo, min(lo + BLOCK_ROWS, table.n_rows))))


def _next_row(reader, path: Path) -> list[str]:
    """The reader's next row; a decoding or decompression failure mid-file names the file."""
    try:
        return next(reader)
    except UnicodeDecodeError as exc:
        raise FileFormatError(
            f"input {path}: not text in the encoding its start reads in after line {reader.line_num} "
            f"({exc.encoding}: {exc.reason})"
        ) from None
    except (OSError, EOFError, zlib.error) as exc:
        raise FileFormatError(f"input {path}: gzip data is corrupt or truncated ({exc})") from exc


def _parsed_blocks(
    reader,
    columns: list[Column],
    header: list[str],
    path: Path,
    first_line: int = 1,
    decimal_comma: bool = False,
    read_state: Callable[[str], float] | None = None,
    repeats: RepeatedHeaders | None = None,
) -> Iterator[np.ndarray]:
    """Blocks of up to :data:`BLOCK_ROWS` data rows ``(n, len(columns))`` in the project's units;
    blank lines are skipped, an empty, missing or marked-missing field is NaN, and a non-number
    stops with its line and column (``first_line``: the header's line in the file;
    ``decimal_comma`` and ``read_state``: :func:`~dosoc_ros.data.csv_header.parse_row`'s); the
    header written again inside the file is skipped where ``repeats`` is given."""
    block: list[list[float]] = []
    line_no = first_line
    while True:
        try:
            row = _next_row(reader, path)
        except StopIteration:
            break
        line_no += 1
        if not row or all(not f.strip() for f in row) or (repeats is not None and repeats.skip(row, line_no)):
            continue
        block.append(parse_row(row, columns, header, line_no, path, decimal_comma, read_state))
        if len(block) == BLOCK_ROWS:
            yield in_project_units(block, columns)
            block = []
    if block:
        yield in_project_units(block, columns)


def _cycle_ids(
    block: np.ndarray, names: tuple[str, ...], start: int, path: Path, header_line: int = 1
) -> np.ndarray:
    """The ``cycle`` of every row of a block (0 without the column); a non-integer is named."""
    if "cycle" not in names:
        return np.zeros(len(block), dtype=np.int64)
    return integer_cycles(block[:, names.index("cycle")], start + header_line + 1, path)


# --- records ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecordPlan:
    """One cycle of a spooled table: its rows in the file, and its accepted samples in the kept
    spool with what the filter needs to start it (what :class:`~.records.Record` holds, less
    the arrays). ``length`` 0: no sample was accepted, the cycle's output rows stay empty."""

    cycle: int
    name: str
    runs: tuple[tuple[int, int], ...]
    n_rows: int
    offset: int
    length: int
    soh: float = 1.0
    soh_measured: bool = True
    soc0: float | None = None
    rest_before_s: float | None = None

    def file_rows(self, lo: int, hi: int) -> Iterator[tuple[int, int, int]]:
        """``(local_start, file_start, count)`` pieces of this cycle's rows ``[lo, hi)`` (row
        numbers counted within the cycle) in the file."""
        local = 0
        for start, stop in self.runs:
            a, b = max(lo, local), min(hi, local + stop - start)
            if a < b:
                yield a, start + a - local, b - a
            local += stop - start


@dataclass
class CutRecords:
    """What cutting a table gave: one plan per cycle, the accepted samples, the screen's counts."""

    plans: list[RecordPlan]
    kept: Spool
    screen: SampleScreen
    gaps_clipped: int = 0
    #: Records whose previous cycle delivered no plausible capacity (:func:`~dosoc_ros.cell.soh.soh_refused`):
    #: they took the placeholder SOH (and the profile's prior) instead.
    soh_refused: list[str] = field(default_factory=list)
    #: Records whose SOH the causal rule measured (the previous cycle's delivered charge), with it.
    soh_causal: list[tuple[str, float]] = field(default_factory=list)

    @property
    def records(self) -> list[RecordPlan]:
        """The plans of records with at least one accepted sample."""
        return [p for p in self.plans if p.length > 0]


def cut_records(
    table: SpooledTable,
    capacity_ah: float,
    limits: ScreenLimits | None,
    directory: Path,
    read_soc: SocReader | None = None,
) -> CutRecords:
    """Screen every row and cut one record per cycle, in order of first appearance: the rules of
    :func:`~dosoc_ros.data.csv_table.split_records` (``read_soc`` its), a block of rows at a time."""
    cut = CutRecords(
        [], Spool(directory / "kept.f64", len(KEPT_COLUMNS)), SampleScreen(limits or ScreenLimits())
    )
    discharged_prev_ah: float | None = None
    previous_end_s: float | None = None
    previous_low_c: float | None = None
    previous_swing = True
    stem = Path(table.path).stem
    for cycle, runs in table.cycles.items():
        name = stem + record_suffix(table.has("cycle"), cycle, len(table.cycles))
        plan, firsts = _cut_cycle(table, cut, cycle, name, runs)
        if plan.length == 0:
            cut.plans.append(plan)
            continue
        change_c = temperature_change_c(firsts["temperature_c"], previous_low_c)
        previous_low_c = firsts["low_temperature_c"]
        soh, measured = record_soh(
            firsts["soh"], discharged_prev_ah, capacity_ah, table.path, change_c, previous_swing
        )
        if firsts["soh"] is None and soh_refused(discharged_prev_ah, capacity_ah, change_c, previous_swing):
            cut.soh_refused.append(name)
        elif firsts["soh"] is None and measured:
            cut.soh_causal.append((name, soh))
        plan = _with_start(
            plan, soh, measured, firsts, rest_before_s(firsts["time_s"], previous_end_s), table.path
        )
        discharged_prev_ah = record_discharged_ah(cut.kept, plan.offset, plan.length)
        last = plan.offset + plan.length - 1
        ends = np.vstack([cut.kept.read(plan.offset, plan.offset + 1), cut.kept.read(last, last + 1)])
        previous_swing = ran_full_swing(read_soc, (ends[:, 2], ends[:, 1], ends[:, 3]), soh, plan.soc0)
        previous_end_s = float(ends[1, 0])
        cut.plans.append(plan)
    return cut


def _cut_cycle(
    table: SpooledTable, cut: CutRecords, cycle: int, name: str, runs: list[tuple[int, int]]
) -> tuple[RecordPlan, dict]:
    """Screen one cycle's rows into the kept spool; the plan (without its start) and the first
    accepted time, the first finite ``soh``, ``soc0`` and temperature among its accepted rows, and
    their lowest temperature."""
    cut.screen.reset_time()
    offset = cut.kept.n_rows
    cols = [table.index(c) for c in KEPT_COLUMNS[:4]]
    firsts: dict = {
        "time_s": None,
        "soh": None,
        "soc0": None,
        "temperature_c": None,
        "low_temperature_c": float("nan"),
    }
    last_time: float | None = None
    local = 0
    for start, stop in runs:
        for lo in range(start, stop, BLOCK_ROWS):
            rows = table.rows.read(lo, min(lo + BLOCK_ROWS, stop))
            keep = cut.screen.check_block(*(rows[:, c] for c in cols))
            if keep.any():
                kept = rows[keep]
                times = kept[:, cols[0]]
                prior = times if last_time is None else np.r_[last_time, times]
                cut.gaps_clipped += int(np.sum(np.diff(prior) > MAX_DT_S))
                last_time = float(times[-1])
                _note_firsts(firsts, table, kept)
                local_rows = local + np.flatnonzero(keep)
                cut.kept.append(np.column_stack([kept[:, cols], local_rows]))
            local += len(rows)
    runs_t = tuple(runs)
    return RecordPlan(cycle, name, runs_t, local, offset, cut.kept.n_rows - offset), firsts


def _note_firsts(firsts: dict, table: SpooledTable, kept: np.ndarray) -> None:
    """Keep the first accepted time, the first finite ``soh``, ``soc0`` and temperature, and the
    lowest temperature seen so far."""
    if firsts["time_s"] is None:
        firsts["time_s"] = float(kept[0, table.index("time_s")])
    firsts["low_temperature_c"] = float(
        np.fmin(firsts["low_temperature_c"], lowest_c(kept[:, table.index("temperature_c")]))
    )
    for name in ("soh", "soc0", "temperature_c"):
        if firsts[name] is None and table.has(name):
            firsts[name] = first_finite(kept[:, table.index(name)])


def _with_start(
    plan: RecordPlan, soh: float, measured: bool, firsts: dict, rest_s: float | None, path: str
) -> RecordPlan:
    """The plan with what starts its filter; a ``soc0`` outside [0, 1] is refused, naming the cycle."""
    soc0 = firsts["soc0"]
    if soc0 is not None and not 0.0 <= soc0 <= 1.0:
        raise FileFormatError(f"input {path}: record {plan.name}: column soc0 must lie in [0, 1], got {soc0}")
    return RecordPlan(
        plan.cycle, plan.name, plan.runs, plan.n_rows, plan.offset, plan.length, soh, measured, soc0, rest_s
    )


def record_discharged_ah(kept: Spool, offset: int, length: int) -> float:
    """The charge a record discharged (Ah), as :func:`~dosoc_ros.cell.soh.discharged_ah` gives it
    on the whole record: summed in numpy's pairwise order, :data:`SUM_BLOCK` samples at a time."""
    products = _product_reader(kept, offset)
    return _pairwise_sum(products, 0, length) / S_PER_H


def _product_reader(kept: Spool, offset: int) -> Callable[[int, int], np.ndarray]:
    """``(lo, hi) -> max(I, 0) * dt`` of samples ``[lo, hi)`` of the record at ``offset``."""

    def products(lo: int, hi: int) -> np.ndarray:
        first = max(lo - 1, 0)
        rows = kept.read(offset + first, offset + hi)
        time_s, current_a = rows[:, 0], rows[:, 1]
        dt = np.clip(np.diff(time_s, prepend=time_s[0]), 0.0, MAX_DT_S)
        if lo > 0:
            time_s, current_a, dt = time_s[1:], current_a[1:], dt[1:]
        return np.maximum(current_a, 0.0) * dt

    return products


def _pairwise_sum(values: Callable[[int, int], np.ndarray], lo: int, n: int) -> float:
    """``np.sum`` of ``n`` values from ``lo`` without holding them all: numpy splits a sum of more
    than :data:`NUMPY_PAIRWISE_BLOCK` values at ``n // 2`` rounded down to a multiple of 8, so a
    split here at the same place, down to blocks of :data:`SUM_BLOCK` that ``np.sum`` adds
    itself, adds in its order (tested against ``np.sum``)."""
    if n <= max(SUM_BLOCK, NUMPY_PAIRWISE_BLOCK):
        return float(np.sum(values(lo, lo + n)))
    half = n // 2
    half -= half % 8
    return _pairwise_sum(values, lo, half) + _pairwise_sum(values, lo + half, n - half)


# --- output ----------------------------------------------------------------------------------


class EstimateSpool:
    """The estimates of every input row (``OUTPUT_COLUMNS`` less ``time_s``), empty until written."""

    def __init__(self, directory: Path, n_rows: int):
        self.rows = Spool(directory / "estimates.f64", len(OUTPUT_COLUMNS) - 1)
        for lo in range(0, n_rows, BLOCK_ROWS):
            self.rows.write_at(lo, np.full((min(BLOCK_ROWS, n_rows - lo), self.rows.width), np.nan))

    def write_samples(self, plan: RecordPlan, rows: np.ndarray, next_row: int, values: np.ndarray) -> None:
        """Write the estimates ``values (n, 4)`` of accepted samples at the cycle's ``rows``
        (ascending, counted within the cycle), each held through the rejected rows after it up to
        ``next_row``, where the innovation is empty (``dosoc estimate``'s rule for skipped rows)."""
        for lo in range(int(rows[0]), next_row, BLOCK_ROWS):
            at = np.arange(lo, min(lo + BLOCK_ROWS, next_row))
            pos = np.searchsorted(rows, at, side="right") - 1
            block = values[pos]
            block[rows[pos] != at, 3] = np.nan
            self.write_record_rows(plan, lo, block)

    def write_record_rows(self, plan: RecordPlan, lo: int, values: np.ndarray) -> None:
        """Write ``values`` ``(n, 4)`` to the cycle's rows ``lo ... lo + n`` (counted within it)."""
        for local, file_row, count in plan.file_rows(lo, lo + len(values)):
            self.rows.write_at(file_row, values[local - lo : local - lo + count])

    def close(self) -> None:
        self.rows.close()


def write_output_csv(path: str | Path, table: SpooledTable, estimates: EstimateSpool) -> Path:
    """Format ``time_s`` and the estimates of every row as :func:`.csv_table.write_estimates` does,
    a block at a time, into a temporary file that replaces ``path`` once complete."""
    time_col = table.index("time_s")
    with atomic_output(path, "w") as handle:
        handle.write(",".join(OUTPUT_COLUMNS) + "\n")
        for lo in range(0, table.n_rows, BLOCK_ROWS):
            hi = min(lo + BLOCK_ROWS, table.n_rows)
            data = np.column_stack([table.rows.read(lo, hi)[:, time_col], estimates.rows.read(lo, hi)])
            handle.write("".join(format_row(row) for row in data))
    return Path(path)
