"""Which column of a measurement CSV is which, and in which unit: the header as labs write it.

The project's own names (``time_s``, ``current_a``, ``voltage_v``, ``temperature_c``, and the
optional ``soh``, ``cycle``, ``soc0``, ``soc_true``) are taken in any case (a cycler's ``Cycle``
column splits the records, as ``cycle`` does; Arbin's ``Cycle_Index`` is not taken). Other headers are
read the way cyclers and loggers write them: any case, the unit in brackets or after an
underscore (``Voltage(V)``, ``Current [mA]``, ``Test_Time(s)``, ``Aux_Temperature_1(C)``,
``time_ms``), with a few common names for each quantity. A unit other than the project's is
converted on reading (mA, mV, ms, min, h, K); a unit that is not known, two columns for one
quantity, or a missing one stop with an error that names the header cells. A current is read
as the file gives it: the sign is ``current_a``'s (positive on discharge), and a file counting
discharge negative is told by the run's sign check, not by its header.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from dosoc_ros.files import FileFormatError

#: Field texts read as a missing value (NaN), compared in lower case.
MISSING_TOKENS = frozenset({"", "nan", "na", "n/a", "null", "none", "-", "--"})
#: Names (lower case, words joined by ``_``) that mean each quantity, besides the project's own.
ALIASES = {
    "time_s": ("time", "test_time", "elapsed_time", "total_time", "time_elapsed"),
    "current_a": ("current", "cell_current", "battery_current"),
    "voltage_v": ("voltage", "cell_voltage", "battery_voltage"),
    "temperature_c": (
        "temperature",
        "temp",
        "cell_temperature",
        "battery_temperature",
        "aux_temperature",
        "aux_temperature_1",
    ),
}
#: Units of each quantity as ``(multiplier, divisor, offset)`` to the project's unit
#: (``value * multiplier / divisor + offset``: a division by 1000 is exact where a product by 1e-3 is not).
UNITS = {
    "time_s": {
        "s": (1.0, 1.0, 0.0),
        "sec": (1.0, 1.0, 0.0),
        "ms": (1.0, 1000.0, 0.0),
        "min": (60.0, 1.0, 0.0),
        "h": (3600.0, 1.0, 0.0),
        "hr": (3600.0, 1.0, 0.0),
    },
    "current_a": {"a": (1.0, 1.0, 0.0), "ma": (1.0, 1000.0, 0.0)},
    "voltage_v": {"v": (1.0, 1.0, 0.0), "mv": (1.0, 1000.0, 0.0)},
    "temperature_c": {
        "c": (1.0, 1.0, 0.0),
        "degc": (1.0, 1.0, 0.0),
        "deg c": (1.0, 1.0, 0.0),
        "°c": (1.0, 1.0, 0.0),
        "℃": (1.0, 1.0, 0.0),
        "celsius": (1.0, 1.0, 0.0),
        "k": (1.0, 1.0, -273.15),
    },
}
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
    over other names of its quantity); a ``required`` one missing, two other header cells for one
    name, or an unknown unit raise ``FileFormatError`` naming the header."""
    found: dict[str, list[tuple[int, float, float, float]]] = {}
    for index, cell in enumerate(header):
        match = _match(cell.strip(), wanted, header, path)
        if match is not None:
            name, *conversion = match
            found.setdefault(name, []).append((index, *conversion))
    for name, hits in found.items():  # the project's own name, where the file has it, is the one
        exact = [hit for hit in hits if header[hit[0]].strip() == name]
        if exact:
            found[name] = exact
    twice = {name: [header[hit[0]] for hit in hits] for name, hits in found.items() if len(hits) > 1}
    if twice:
        name, cells = next(iter(twice.items()))
        raise FileFormatError(f"input {path}: columns {cells} are all {name}; keep one (header is {header})")
    missing = [c for c in required if c not in found]
    if missing:
        raise FileFormatError(f"input {path}: missing column(s) {missing}; header is {header}")
    return [Column(name, *found[name][0]) for name in wanted if name in found]


def _match(
    cell: str, wanted: tuple[str, ...], header: list[str], path
) -> tuple[str, float, float, float] | None:
    """Which wanted name a header cell is, with its unit's conversion; None if it is none of them."""
    if cell.lower() in wanted:  # the project's names are lower case
        return cell.lower(), 1.0, 1.0, 0.0
    base, unit = _split_unit(cell)
    for name, aliases in ALIASES.items():
        if name not in wanted:
            continue
        if base in aliases and unit is None:
            return name, 1.0, 1.0, 0.0
        stem = name.rsplit("_", 1)[0]
        if base in (*aliases, stem, name) and unit is not None:
            units = UNITS[name]
            if unit not in units:
                raise FileFormatError(
                    f"input {path}: column {cell!r} reads as {name} in a unit {unit!r} not known "
                    f"(known: {', '.join(units)}); header is {header}"
                )
            return name, *units[unit]
    return None


def _split_unit(cell: str) -> tuple[str, str | None]:
    """A header cell's name (lower case, words joined by ``_``) and its unit (lower case) if it says one:
    in brackets (``Voltage (V)``), or as a last word after ``_`` that is a known unit (``time_ms``)."""
    unit = None
    bracketed = _UNIT_IN_BRACKETS.match(cell)
    if bracketed:
        cell, unit = bracketed["name"], bracketed["unit"].strip().lower()
    base = re.sub(r"[\s\-]+", "_", cell.strip().lower()).strip("_")
    if unit is None and "_" in base:
        head, last = base.rsplit("_", 1)
        if any(last in units for units in UNITS.values()) and head:
            base, unit = head, last
    return base, unit


def parse_row(
    row: list[str], columns: list[Column], header: list[str], line_no: int, path, decimal_comma: bool = False
) -> list[float]:
    """The values of ``columns`` in one row, in the file's units (NaN where the row is short or the
    field is empty or marked missing; ``decimal_comma``: :func:`parse_field`'s); a field that is no
    number stops with its line and column."""
    values = []
    for column in columns:
        if column.index >= len(row):
            values.append(math.nan)
            continue
        try:
            values.append(parse_field(row[column.index], decimal_comma))
        except ValueError:
            raise FileFormatError(
                f"input {path}, line {line_no}: column {header[column.index].strip()} is not a number: "
                f"{row[column.index]!r}"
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
