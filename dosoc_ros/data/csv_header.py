"""Which column of a measurement CSV is which, and in which unit: the header as labs write it.

The project's own names (``time_s``, ``current_a``, ``voltage_v``, ``temperature_c``, and the
optional ``soh``, ``cycle``, ``soc0``, ``soc_true``) are taken in any case (a cycler's ``Cycle``
column splits the records, as ``cycle`` does; Arbin's ``Cycle_Index`` is not taken). Other headers are
read the way cyclers and loggers write them: any case, the unit in brackets or after an
underscore (``Voltage(V)``, ``Current [mA]``, ``Test_Time(s)``, ``Aux_Temperature_1(C)``,
``time_ms``), with a few common names for each quantity, and a BMS's camel case and words that say
whose the quantity is (``PackCurrent``, ``Batt_V``, ``TCell``: :data:`QUALIFIERS`). A unit other
than the project's is converted on reading (mA, mV, ms, min, h, K); a unit that is not known,
two columns for one quantity, or a missing one stop with an error that names the header cells.
A current is read as the file gives it: the sign is ``current_a``'s (positive on discharge), and
a file counting discharge negative is told by the run's sign check, not by its header.

Two cycler columns are taken besides (:mod:`.cycler_columns` reads them): a ``state`` (Maccor's
``State`` or ``MD``, ``C``/``D``/``R``), which signs a current the file writes unsigned, and a
step index (``Step``, ``Step Index``, ``Step_Index``; a ``Step`` with a time unit is Maccor's
step time). Of several time columns the one that counts the whole test is taken
(:data:`TIME_RANKS`): ``Total Time`` over a bare ``Time`` (a step's in some Neware exports, which
a step index beside it then joins: :class:`~.cycler_columns.StepClock`), a bare ``Time`` over a
date-time (often written to the second only), and a step's own time (``Step Time``) only where
nothing else gives one. The header written again inside the data (logs joined end to end) is
skipped: :class:`RepeatedHeaders`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from dosoc_ros.files import FileFormatError

#: What a file without any cell temperature can do (every command that reads one takes the option).
NO_TEMPERATURE_HINT = (
    "without a temperature sensor, give the ambient temperature as a constant column, or --temperature-c"
)
#: Field texts read as a missing value (NaN), compared in lower case.
MISSING_TOKENS = frozenset({"", "nan", "na", "n/a", "null", "none", "-", "--"})
#: Names (lower case, words joined by ``_``) that mean each quantity, besides the project's own:
#: the long names cyclers and loggers write, Maccor's (``Test (Sec)``, ``Amps``, ``Volts``,
#: ``Temp 1``), BioLogic's (``time/s``, ``Ewe/V``, ``<I>/mA``), the symbols of a plot's axis and
#: a BMS's one-word names (``VBat``, ``Ibatt``, ``Tcell``).
ALIASES = {
    "time_s": ("time", "test_time", "elapsed_time", "total_time", "time_elapsed", "test", "prog_time", "t"),
    "current_a": (
        *("current", "cell_current", "battery_current", "amps", "amp", "i", "<i>"),
        *("curr", "ibat", "ibatt", "icell", "ipack"),
    ),
    "voltage_v": (
        "voltage",
        "cell_voltage",
        "battery_voltage",
        "terminal_voltage",
        "volts",
        "potential",
        "ewe",
        "ecell",
        "u",
        "v",
        "e",
        *("volt", "vbat", "vbatt", "vcell", "vpack"),
    ),
    "temperature_c": (
        "temperature",
        "temp",
        "cell_temperature",
        "battery_temperature",
        "aux_temperature",
        "aux_temperature_1",
        "temperature_1",
        "temp_1",
        "temp1",
        "t1",
        "t",
        *("tbat", "tbatt", "tcell", "tpack"),
    ),
    "state": ("state",),
    "step": ("step", "step_index", "step_id", "step_no", "step_number", "steps"),
}
#: Words that say whose quantity a column is, not which (a BMS's ``Pack_Current``, ``V_cell``,
#: ``BattTemp``, ``Cell1_mV``: a cell's number too): a name is read without them too, ranked below
#: the names of :data:`ALIASES` themselves, a cell's above a pack's, so ``Cell_mV`` is taken over
#: ``Pack Voltage`` and either where it is alone.
CELL_QUALIFIERS = frozenset({"cell", "battery", "batt", "bat", "measured", "meas", "sensor"})
PACK_QUALIFIERS = frozenset({"pack", "bms", "module"})
QUALIFIERS = CELL_QUALIFIERS | PACK_QUALIFIERS
#: Units that name their quantity where a name says only whose it is (``Batt_V``, ``Cell_mV``,
#: ``Pack_A``): a letter that is a unit of time or temperature too (``C``, ``K``) is left out.
QUANTITY_UNITS = {
    "voltage_v": ("v", "volt", "volts", "mv"),
    "current_a": ("a", "amp", "amps", "ma"),
    "temperature_c": ("degc", "deg c", "°c", "℃", "celsius"),
}
#: Names of one quantity taken only where the file has none of :data:`ALIASES` for it: an ambient
#: temperature stands in for the cell's where the cell's is not logged.
#: A clock column (``Date_Time``, ISO 8601 values) stands in for an elapsed time the same way.
FALLBACK_ALIASES = {
    "time_s": ("timestamp", "time_stamp", "date_time", "datetime", "realtime", "real_time", "absolute_time"),
    "temperature_c": ("ambient_temperature", "ambient_temp", "chamber_temperature", "room_temperature"),
    "state": ("md",),
}
#: Columns of which the first is taken where the header has two of one rank: any step index tells
#: where the steps change.
FIRST_TAKEN = frozenset({"step"})
#: A step's own time, restarting at every step: time taken only where no other column gives one
#: (``step`` only with a time unit: Maccor's ``Step (Sec)``; without one it is the step index).
STEP_TIME_ALIASES = ("step_time", "relative_time", "step")
#: Time names by rank, best first: a test's total time, a bare ``time`` (the test's in most files,
#: a step's in some Neware exports), a clock (:data:`FALLBACK_ALIASES`), a step's own time. Beside
#: a step index a clock ranks above a bare ``time``, which may restart at each step there.
TIME_RANKS = (
    ("time_s", "test_time", "total_time", "elapsed_time", "time_elapsed", "test", "prog_time"),
    ("time", "t"),
    FALLBACK_ALIASES["time_s"],
    STEP_TIME_ALIASES,
)
#: What a time field may be, for the error where one is none of them.
TIME_FORMS_HINT = (
    " (times read as seconds, clocks or durations H:MM:SS[.fff], or ISO 8601 dates such as "
    "2024-03-01T12:00:09.5 or 2024-03-01 12:00:09; a date and a time in two columns, or a US "
    "03/01/2024 11:59:00 PM, are not read: write one ISO column or an elapsed time)"
)
#: A time value written as a clock or a duration, ``[D-]H:MM:SS[.fff]`` (a day count may lead).
_CLOCK = re.compile(
    r"^(?:(?P<days>\d+)(?:\s*d\s*|[-\s]))?(?P<h>\d+):(?P<m>\d{1,2}):(?P<s>\d{1,2}(?:[.,]\d*)?)$"
)
#: Names that mean two quantities (``T``: time or temperature) need a unit to tell which.
_UNIT_REQUIRED = frozenset({"t"})
#: Symbols and short names other quantities use too: with a unit not of this quantity, not it.
_LOOSE = frozenset(
    {"test", "prog_time", "t", "t1", "amps", "amp", "i", "<i>", "volts", "potential", "u", "v", "e", "step"}
)
#: Units of each quantity as ``(multiplier, divisor, offset)`` to the project's unit
#: (``value * multiplier / divisor + offset``: a division by 1000 is exact where a product by 1e-3 is not).
UNITS = {
    "time_s": {
        **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), (1.0, 1.0, 0.0)),
        "ms": (1.0, 1000.0, 0.0),
        **dict.fromkeys(("min", "mins", "minute", "minutes"), (60.0, 1.0, 0.0)),
        **dict.fromkeys(("h", "hr", "hrs", "hour", "hours"), (3600.0, 1.0, 0.0)),
        **dict.fromkeys(("d", "day", "days"), (86400.0, 1.0, 0.0)),
    },
    "current_a": {
        **dict.fromkeys(("a", "amp", "amps"), (1.0, 1.0, 0.0)),
        "ma": (1.0, 1000.0, 0.0),
        **dict.fromkeys(("ua", "µa", "μa"), (1.0, 1.0e6, 0.0)),
    },
    "voltage_v": {**dict.fromkeys(("v", "volt", "volts"), (1.0, 1.0, 0.0)), "mv": (1.0, 1000.0, 0.0)},
    "temperature_c": {
        "c": (1.0, 1.0, 0.0),
        "degc": (1.0, 1.0, 0.0),
        "deg c": (1.0, 1.0, 0.0),
        "°c": (1.0, 1.0, 0.0),
        "℃": (1.0, 1.0, 0.0),
        "celsius": (1.0, 1.0, 0.0),
        "k": (1.0, 1.0, -273.15),
        **dict.fromkeys(("f", "degf", "deg f", "°f", "℉", "fahrenheit"), (5.0, 9.0, -160.0 / 9.0)),
    },
}
#: Where a name written in camel case (``PackCurrent``, ``BMSVoltage``) starts a word.
_CAMEL_CASE = re.compile(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])")
_UNIT_IN_BRACKETS = re.compile(r"^(?P<name>.*?)\s*[\(\[](?P<unit>[^\)\]]*)[\)\]]\s*$")


@dataclass(frozen=True)
class Column:
    """A column of the file taken as one of the project's: its position and the unit conversion."""

    name: str
    index: int
    multiplier: float = 1.0
    divisor: float = 1.0
    offset: float = 0.0


def parse_field(text: str, decimal_comma: bool = False) -> float:
    """A field as a number; empty and the usual missing-value marks (``NA``, ``null``, ``-``) are NaN.
    ``decimal_comma`` (a file separated by semicolons or tabs, as European exports are): a comma
    reads as a decimal point (in a comma-separated file a quoted ``"1,234"`` is a thousands mark).

    Raises ``ValueError`` for any other text that is not a number.
    """
    stripped = text.strip()
    if stripped.lower() in MISSING_TOKENS:
        return math.nan
    try:
        return float(stripped)
    except ValueError:
        if decimal_comma and stripped.count(",") == 1 and "." not in stripped:  # 3,712
            return float(stripped.replace(",", "."))
        raise


def resolve_columns(
    header: list[str], wanted: tuple[str, ...], required: tuple[str, ...], path
) -> list[Column]:
    """The columns of ``wanted`` the header has, in ``wanted`` order (a project name spelt exactly wins
    over other names of its quantity, a name of better rank over one of worse: :func:`_rank`); a
    ``required`` one missing, two other header cells of one rank for one name (but
    :data:`FIRST_TAKEN`'s), or an unknown unit raise ``FileFormatError`` naming the header."""
    matches = [(index, _match(cell.strip(), wanted, header, path)) for index, cell in enumerate(header)]
    found: dict[str, list[tuple[int, int, float, float, float]]] = {}
    for index, match in matches:
        if match is not None:
            name, base, *conversion = match
            found.setdefault(name, []).append((index, _rank(name, base, header[index]), *conversion))
    for name, hits in found.items():
        best = min(rank for _, rank, *_ in hits)
        found[name] = [hit for hit in hits if hit[1] == best]
    twice = {
        name: [header[hit[0]] for hit in hits]
        for name, hits in found.items()
        if len(hits) > 1 and name not in FIRST_TAKEN
    }
    if twice:
        name, cells = next(iter(twice.items()))
        raise FileFormatError(f"input {path}: columns {cells} are all {name}; keep one (header is {header})")
    missing = [c for c in required if c not in found]
    if missing:
        names = "; ".join(f"{c}: {', '.join(ALIASES[c][:4])}, ..." for c in missing if c in ALIASES)
        hint = f"; {NO_TEMPERATURE_HINT}" if "temperature_c" in missing else ""
        raise FileFormatError(
            f"input {path}: missing column(s) {missing}; header is {header} (names taken besides the "
            f"project's, any case, with the unit in brackets, after '/' or '_': {names}){hint}"
        )
    return [Column(name, found[name][0][0], *found[name][0][2:]) for name in wanted if name in found]


def _rank(name: str, base: str, cell: str) -> float:
    """How good a header cell is as column ``name``, lower is better: the project's name spelt
    exactly, then one of :data:`ALIASES`, then one with :data:`QUALIFIERS` words, then one of
    :data:`FALLBACK_ALIASES`; a time by :data:`TIME_RANKS`."""
    if cell.strip() == name:
        return -1
    if name != "time_s":
        if base in (*ALIASES.get(name, ()), name.rsplit("_", 1)[0], name):
            return 0
        if _unqualified(base) == base:
            return 1
        return 0.75 if any(word in PACK_QUALIFIERS for word in base.split("_")) else 0.5
    return next(i for i, names in enumerate(TIME_RANKS) if base in names)


def restarts_per_step(cell: str) -> bool:
    """Whether a time column of this header cell may restart at every step (where the file has a
    step index): a bare ``Time`` or a step's own time, not a test's total time or a clock."""
    base = _split_unit(cell.strip())[0]
    return base in (*TIME_RANKS[1], *STEP_TIME_ALIASES)


def _match(
    cell: str, wanted: tuple[str, ...], header: list[str], path
) -> tuple[str, str, float, float, float] | None:
    """Which wanted name a header cell is, its name as :func:`_split_unit` reads it, and its unit's
    conversion; None if it is none of them. A name two quantities share (``T``) is the one its unit
    belongs to; a unit not known stops with an error for a long name (``Current (kA)``), and means
    "another quantity" for a symbol, a loose name or a name without units (``E (Wh)``,
    ``Test (ID)``, ``State (x)``)."""
    if cell.lower() in wanted:  # the project's names are lower case
        return cell.lower(), cell.lower(), 1.0, 1.0, 0.0
    base, unit = _split_unit(cell)
    candidates = _candidates(base, unit, wanted)
    if not candidates:
        return _qualified_match(base, unit, wanted, cell, header, path)
    if unit is None and base in _UNIT_REQUIRED:
        return None
    return _in_unit(candidates, base, unit, base in _LOOSE, cell, header, path)


def _in_unit(
    candidates: list[str], base: str, unit: str | None, loose: bool, cell: str, header: list[str], path
) -> tuple[str, str, float, float, float] | None:
    """:func:`_match`'s answer for a name that may be any of ``candidates``: the first without a
    unit, else the first ``unit`` belongs to; a unit of none of them means another quantity for a
    ``loose`` name (or one without units) and stops with an error for a long one."""
    if unit is None:
        return candidates[0], base, 1.0, 1.0, 0.0
    known = [(c, conversion) for c in candidates if (conversion := _conversion(c, unit)) is not None]
    if known:
        return (known[0][0], base, *known[0][1])
    name = candidates[0]
    if loose or name not in UNITS:
        return None
    raise FileFormatError(
        f"input {path}: column {cell!r} reads as {name} in a unit {unit!r} not known "
        f"(known: {', '.join(UNITS[name])}); header is {header}"
    )


def _qualified_match(
    base: str, unit: str | None, wanted: tuple[str, ...], cell: str, header: list[str], path
) -> tuple[str, str, float, float, float] | None:
    """:func:`_match` of a name that says whose quantity it is (:data:`QUALIFIERS`): the rest of
    the name (``Pack_Current``), or the unit where nothing else is left (``Batt_V``). Only a
    voltage, a current or a temperature is so named; the name kept is the whole, for
    :func:`_rank`."""
    bare = _unqualified(base)
    if bare == base:
        return None
    among = tuple(n for n in wanted if n in QUANTITY_UNITS)
    if not bare:
        named = [n for n in among if unit in QUANTITY_UNITS[n]]
        return (named[0], base, *_conversion(named[0], unit)) if named else None
    candidates = _candidates(bare, unit, among)
    return _in_unit(candidates, base, unit, bare in _LOOSE, cell, header, path) if candidates else None


def _unqualified(base: str) -> str:
    """A header name without its :data:`QUALIFIERS` words, numbered or not (``pack_current``:
    ``current``; ``cell1``: nothing)."""
    return "_".join(word for word in base.split("_") if word.rstrip("0123456789") not in QUALIFIERS)


def _candidates(base: str, unit: str | None, wanted: tuple[str, ...]) -> list[str]:
    """The wanted names a header cell's name may be, in ``wanted`` order (a ``step`` is a time only
    with a unit: without one it is the step index)."""
    candidates = []
    for name in (n for n in wanted if n in ALIASES):
        names = (*ALIASES[name], name.rsplit("_", 1)[0], name, *FALLBACK_ALIASES.get(name, ()))
        if name == "time_s":
            names += STEP_TIME_ALIASES if unit is not None else STEP_TIME_ALIASES[:-1]
        if base in names:
            candidates.append(name)
    return candidates


def _split_unit(cell: str) -> tuple[str, str | None]:
    """A header cell's name (lower case, words joined by ``_``, camel case too) and its unit (lower
    case) if it says one: in brackets (``Voltage (V)``), after a ``/`` (``Ewe/V``), or as a last
    word after ``_`` or a space that is a known unit (``time_ms``)."""
    unit = None
    bracketed = _UNIT_IN_BRACKETS.match(cell)
    if bracketed:
        cell, unit = bracketed["name"], bracketed["unit"].strip().lower()
    elif "/" in cell:
        head, _, last = cell.rpartition("/")
        if head.strip() and _is_unit(last.strip().lower()):
            cell, unit = head, last.strip().lower()
    name = re.sub(r"[\s\-]+", "_", cell.strip()).strip("_")
    if unit is None and "_" in name:
        head, last = name.rsplit("_", 1)
        if _is_unit(last.lower()) and head:
            name, unit = head, last.lower()
    return _CAMEL_CASE.sub("_", name).lower(), unit


def merge_units_row(header: list[str], row: list[str]) -> list[str] | None:
    """The header with a units row under it (``s, A, V, °C``, as Digatron and many loggers write)
    merged in as ``Name (unit)``; None where ``row`` is no units row (a field is a number, or no
    field is a known unit). A header cell that already says its unit keeps it."""
    fields = [f.strip() for f in row]
    if not any(fields) or any(_is_number(f) for f in fields if f):
        return None
    units = [f.strip("()[] ") for f in fields]
    if not any(_is_unit(u.lower()) for u in units if u):
        return None
    units += [""] * (len(header) - len(units))
    return [
        f"{cell} ({unit})" if unit and _split_unit(cell)[1] is None else cell
        for cell, unit in zip(header, units, strict=False)
    ]


class RepeatedHeaders:
    """The header written again inside the data, as logs joined end to end each bring their own (and
    their units row under it, where they had one): such lines are skipped and counted, where they
    would otherwise stop the read as a field that is no number. A line is the header again where
    its names are the header's, cell by cell (units aside: ``Voltage`` is ``Voltage (V)``)."""

    def __init__(self, header: list[str]):
        self.header = header
        self._names = _names(header)
        self.lines: list[int] = []
        self._after_header = False

    def skip(self, row: list[str], line_no: int) -> bool:
        """Whether ``row`` (at ``line_no``) is the header again, or the units row right under one."""
        first = row[0].strip() if row else ""
        if _is_number(first):  # a data row, read at the cost of one float()
            self._after_header = False
            return False
        if _split_unit(first)[0] == self._names[0] and _names(row) == self._names:
            self.lines.append(line_no)
            self._after_header = True
            return True
        units_row = self._after_header and merge_units_row(self.header, row) is not None
        self._after_header = False
        return units_row

    def note(self) -> str | None:
        """What was skipped (None: nothing)."""
        if not self.lines:
            return None
        return (
            f"skipped the header repeated inside the file on {len(self.lines)} line(s) (first at line "
            f"{self.lines[0]}): files joined end to end? where the time restarts there, a new record starts"
        )


def _names(row: list[str]) -> tuple[str, ...]:
    """A row's cells as header names (:func:`_split_unit`'s), trailing empty cells dropped."""
    cells = [cell.strip() for cell in row]
    while cells and not cells[-1]:
        cells.pop()
    return tuple(_split_unit(cell)[0] for cell in cells)


def _is_number(text: str) -> bool:
    try:
        float(text.replace(",", "."))
    except ValueError:
        return False
    return True


def _conversion(name: str, unit: str) -> tuple[float, float, float] | None:
    """``unit``'s conversion to ``name``'s unit; a clock format (``h:m:s``) is seconds (the values
    are read by :func:`parse_time_field`); None where it is not a unit of ``name``."""
    if name == "time_s" and ":" in unit:
        return 1.0, 1.0, 0.0
    return UNITS.get(name, {}).get(unit)


def _is_unit(text: str) -> bool:
    """Whether ``text`` is a unit of any quantity (:data:`UNITS`)."""
    return any(text in units for units in UNITS.values())


def parse_time_field(text: str, decimal_comma: bool = False) -> float:
    """A time field in seconds: a number (:func:`parse_field`), a clock or duration
    ``[D-]H:MM:SS[.fff]`` (seconds since 0:00:00), or an ISO 8601 date and time (seconds since the
    epoch; UTC where it names no zone). Only differences of times count, so either origin does.

    Raises ``ValueError`` for any other text.
    """
    try:
        return parse_field(text, decimal_comma)
    except ValueError:
        pass
    stripped = text.strip()
    clock = _CLOCK.match(stripped)
    if clock:
        days = int(clock["days"] or 0)
        return (
            days * 86400.0
            + int(clock["h"]) * 3600.0
            + int(clock["m"]) * 60.0
            + float(clock["s"].replace(",", "."))
        )
    try:
        stamp = datetime.fromisoformat(stripped)
    except ValueError:
        raise ValueError(f"not a time: {text!r}") from None
    return (stamp if stamp.tzinfo else stamp.replace(tzinfo=UTC)).timestamp()


def parse_row(
    row: list[str],
    columns: list[Column],
    header: list[str],
    line_no: int,
    path,
    decimal_comma: bool = False,
    read_state: Callable[[str], float] | None = None,
) -> list[float]:
    """The values of ``columns`` in one row, in the file's units (NaN where the row is short or the
    field is empty or marked missing; ``decimal_comma``: :func:`parse_field`'s); a field that is no
    number stops with its line and column. A ``state`` column's text is ``read_state``'s number
    (:class:`~.cycler_columns.StateCodes`; NaN without it); a ``step`` that is no number (a step's
    name) is NaN: that row tells no step change."""
    values = []
    for column in columns:
        if column.index >= len(row):
            values.append(math.nan)
            continue
        if column.name == "state":
            values.append(read_state(row[column.index]) if read_state is not None else math.nan)
            continue
        parse = parse_time_field if column.name == "time_s" else parse_field
        try:
            values.append(parse(row[column.index], decimal_comma))
        except ValueError:
            if column.name == "step":
                values.append(math.nan)
                continue
            hint = TIME_FORMS_HINT if column.name == "time_s" else ""
            raise FileFormatError(
                f"input {path}, line {line_no}: column {header[column.index].strip()} is not a number: "
                f"{row[column.index]!r}{hint}"
            ) from None
    return values


def in_project_units(rows: list[list[float]], columns: list[Column]) -> np.ndarray:
    """Parsed rows ``(n, len(columns))`` of :func:`parse_row` as an array in the project's units."""
    data = np.asarray(rows, dtype=np.float64).reshape(len(rows), len(columns))
    for j, column in enumerate(columns):
        if column.multiplier != 1.0 or column.divisor != 1.0 or column.offset != 0.0:
            data[:, j] = data[:, j] * column.multiplier / column.divisor + column.offset
    return data


def integer_cycles(cycle: np.ndarray, first_line: int, path) -> np.ndarray:
    """A ``cycle`` column as integers; the first value that is none stops with its line in the file
    (``first_line``: the line of ``cycle[0]``)."""
    bad = ~np.isfinite(cycle) | (cycle != np.round(cycle))
    if bad.any():
        line = first_line + int(np.flatnonzero(bad)[0])
        raise FileFormatError(f"input {path}, line {line}: column cycle must be an integer")
    return cycle.astype(np.int64)
