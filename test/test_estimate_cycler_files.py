"""``dosoc estimate`` on files as cyclers export them: Maccor, BioLogic and Digatron headers, a
units row under the header, clock and ISO 8601 times, a file counting charge positive, no
temperature column or gaps in it, a 0 V dropout, and a file most of whose rows no cell makes.

Each form is written from one canonical file and must give its estimates exactly (or, for a
clock rounded to the second, to what the rounding moves)."""

from __future__ import annotations

import csv
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from test_estimate_bad_data import CELL, estimate
from test_estimate_cli import read_csv, scenario_columns, write_csv

from dosoc_ros.data.csv_header import parse_time_field, resolve_columns
from dosoc_ros.data.screening import ScreenLimits

WANTED = ("time_s", "current_a", "voltage_v", "temperature_c", "soh", "cycle", "soc0", "soc_true")
REQUIRED = ("time_s", "current_a", "voltage_v")


def read_as(header: list[str]) -> dict[str, tuple[str, float, float, float]]:
    columns = resolve_columns(header, WANTED, REQUIRED, "in.csv")
    return {c.name: (header[c.index], c.multiplier, c.divisor, round(c.offset, 4)) for c in columns}


@pytest.mark.parametrize(
    ("header", "want"),
    [
        (  # Maccor: the unit implied by the name
            ["Rec#", "Test (Sec)", "Step (Sec)", "Amps", "Volts", "State", "Temp 1"],
            {"time_s": "Test (Sec)", "current_a": "Amps", "voltage_v": "Volts", "temperature_c": "Temp 1"},
        ),
        (  # BioLogic: the unit after a slash
            ["mode", "time/s", "Ewe/V", "<I>/mA", "Q charge/discharge/mA.h"],
            {"time_s": "time/s", "current_a": "<I>/mA", "voltage_v": "Ewe/V"},
        ),
        (  # a plot's symbols, T told by its unit; E in Wh is no voltage
            ["T [s]", "I [mA]", "U [V]", "T [°C]", "E (Wh)"],
            {"time_s": "T [s]", "current_a": "I [mA]", "voltage_v": "U [V]", "temperature_c": "T [°C]"},
        ),
        (  # an ambient temperature only where no cell temperature is logged
            ["Time (h)", "Current (A)", "Voltage (V)", "Ambient Temperature (C)"],
            {"time_s": "Time (h)", "current_a": "Current (A)", "voltage_v": "Voltage (V)"}
            | {"temperature_c": "Ambient Temperature (C)"},
        ),
        (
            ["Time (h)", "Current (A)", "Voltage (V)", "Ambient Temperature (C)", "Cell Temperature (C)"],
            {"time_s": "Time (h)", "current_a": "Current (A)", "voltage_v": "Voltage (V)"}
            | {"temperature_c": "Cell Temperature (C)"},
        ),
        (  # a clock column where no elapsed time is
            ["Date_Time", "Current(A)", "Voltage(V)"],
            {"time_s": "Date_Time", "current_a": "Current(A)", "voltage_v": "Voltage(V)"},
        ),
    ],
)
def test_cycler_headers_name_the_columns(header, want):
    assert {name: cell for name, (cell, *_) in read_as(header).items()} == want


def test_units_are_converted_whatever_their_spelling():
    got = read_as(["Time (hours)", "Current (uA)", "Voltage (volts)", "Temperature (°F)"])
    assert got["time_s"][1:3] == (3600.0, 1.0) and got["current_a"][1:3] == (1.0, 1.0e6)
    assert got["voltage_v"][1:3] == (1.0, 1.0)
    _, multiplier, divisor, offset = got["temperature_c"]
    assert 212.0 * multiplier / divisor + offset == pytest.approx(100.0)
    assert read_as(["Prog Time (h:m:s)", "I (A)", "V (V)"])["time_s"][1:] == (1.0, 1.0, 0.0)


def test_clock_and_iso_times_read_as_seconds():
    assert parse_time_field("1:02:03.5") == 3723.5
    assert parse_time_field("2-00:00:10") == 2 * 86400 + 10
    assert parse_time_field("0:00:01,25", decimal_comma=True) == 1.25
    start = parse_time_field("2024-03-01T12:00:00")
    assert parse_time_field("2024-03-01 12:00:09.5") - start == 9.5
    assert parse_time_field("2024-03-01T13:00:00+01:00") == start
    with pytest.raises(ValueError, match="not a time"):
        parse_time_field("yesterday")


def _rewrite(src, dst, header=None, units=None, time=None, sign=1.0, drop=()):
    """``src`` (canonical names) written again with other names (``header``: canonical name to
    new), a units row (``units``: canonical name to unit), another time format, the current
    negated, or columns dropped."""
    with open(src, newline="") as fh:
        rows = list(csv.reader(fh))
    names = rows[0]
    keep = [j for j, n in enumerate(names) if n not in drop]
    t, i = names.index("time_s"), names.index("current_a")
    out = [[(header or {}).get(names[j], names[j]) for j in keep]]
    out += [[units[names[j]] for j in keep]] if units else []
    for row in rows[1:]:
        row = list(row)
        row[i] = repr(sign * float(row[i]))
        row[t] = time(float(row[t])) if time else row[t]
        out.append([row[j] for j in keep])
    with open(dst, "w", newline="") as fh:
        csv.writer(fh).writerows(out)
    return dst


@pytest.fixture
def canonical(tmp_path):
    _, cols = scenario_columns()
    cols = {k: v for k, v in cols.items() if k in ("time_s", "current_a", "voltage_v", "temperature_c")}
    src = write_csv(tmp_path / "canonical.csv", cols)
    assert estimate(tmp_path, src, "--cell", CELL, out="canonical.out") == 0
    return src, read_csv(tmp_path / "canonical.out")


def test_a_units_row_a_clock_and_a_charge_positive_current_give_the_canonical_estimates(
    tmp_path, canonical, capsys
):
    src, want = canonical
    origin = datetime(2024, 3, 1, 8, 0, tzinfo=UTC)
    names = {"time_s": "Time", "current_a": "Current", "voltage_v": "Voltage", "temperature_c": "Temp"}
    units = {"time_s": "s", "current_a": "A", "voltage_v": "V", "temperature_c": "°C"}
    forms = {
        "units_row": ({"header": names, "units": units}, ()),
        "iso": ({"time": lambda s: (origin + timedelta(seconds=s)).isoformat()}, ()),
        "charge_positive": ({"sign": -1.0}, ("--current-positive", "charge")),
    }
    for name, (change, options) in forms.items():
        path = _rewrite(src, tmp_path / f"{name}.csv", **change)
        assert estimate(tmp_path, path, "--cell", CELL, *options, out=f"{name}.out") == 0, name
        got = read_csv(tmp_path / f"{name}.out")["soc"]
        np.testing.assert_allclose(got, want["soc"], atol=1e-12, err_msg=name)
    capsys.readouterr()


def test_a_file_without_temperatures_needs_one_and_gaps_hold_the_last(tmp_path, canonical, capsys):
    src, _ = canonical
    bare = _rewrite(src, tmp_path / "bare.csv", drop=("temperature_c",))
    assert estimate(tmp_path, bare, "--cell", CELL) == 2
    err = capsys.readouterr().err
    assert "missing column(s) ['temperature_c']" in err and "or --temperature-c" in err
    assert estimate(tmp_path, bare, "--cell", CELL, "--temperature-c", "25") == 0
    assert "900 row(s) gave no temperature" in capsys.readouterr().err
    assert np.isfinite(read_csv(tmp_path / "out.csv")["soc"]).all()


def test_a_0_v_dropout_is_refused_by_the_screen_whatever_the_margin():
    limits = ScreenLimits.around_ocv(2.0, 4.2, 2.0, 10.0)
    assert limits.voltage_min_v == pytest.approx(0.8) and limits.voltage_max_v == pytest.approx(6.2)
    assert ScreenLimits.around_ocv(3.0, 4.2, 1.6, 10.0).voltage_min_v == pytest.approx(1.4)


def test_a_file_most_of_whose_rows_are_rejected_fails_but_keeps_its_output(tmp_path, canonical, capsys):
    src, _ = canonical
    with open(src, newline="") as fh:
        rows = list(csv.reader(fh))
    v = rows[0].index("voltage_v")
    for row in rows[1 : 1 + 2 * len(rows) // 3]:
        row[v] = repr(2 * float(row[v]))  # two cells in series, for two thirds of the file
    path = tmp_path / "series.csv"
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    assert estimate(tmp_path, path, "--cell", CELL) == 1
    err = capsys.readouterr().err
    assert "rows were rejected" in err and "does not read as one cell of this profile" in err
    assert len(read_csv(tmp_path / "out.csv")["soc"]) == len(rows) - 1


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--voltage-margin-v", "nan"], "must be positive"),
        (["--current-max-abs-a", "0"], "must be positive"),
        (["--temperature-c", "inf"], "must be a finite number"),
    ],
)
def test_option_values_no_run_can_use_are_refused(tmp_path, canonical, capsys, option, message):
    src, _ = canonical
    with pytest.raises(SystemExit):
        estimate(tmp_path, src, "--cell", CELL, *option)
    assert message in capsys.readouterr().err
    assert estimate(tmp_path, src, "--cell", CELL, "--temperature-range-c", "100", "-50") == 2
    assert "LOW must be below HIGH" in capsys.readouterr().err


def test_the_training_commands_read_such_files_the_same_way(tmp_path, capsys):
    """``dosoc identify`` on a file counting charging current positive, with no temperature
    column, fits with the options the profile it fits on the canonical file."""
    from tiny_cells import write_cycles

    from dosoc_ros.cell.profile import CellProfile
    from dosoc_ros.cli import main

    src = write_cycles(tmp_path / "hot.csv", 25.0, cycles=2, seed=1)
    flat = _rewrite(src, tmp_path / "flat.csv", time=lambda s: repr(s))
    with open(flat, newline="") as fh:
        rows = list(csv.reader(fh))
    t = rows[0].index("temperature_c")
    for row in rows[1:]:
        row[t] = "25.0"
    with open(flat, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    other = _rewrite(flat, tmp_path / "other.csv", sign=-1.0, drop=("temperature_c",))
    for name, path, options in (
        ("canonical", flat, ()),
        ("other", other, ("--current-positive", "charge", "--temperature-c", "25")),
    ):
        args = ["identify", "--train", str(path), "--activation-k", "0", "-o", str(tmp_path / f"{name}.yaml")]
        assert main([*args, *options]) == 0, name
    capsys.readouterr()
    want, got = (CellProfile.load(tmp_path / f"{n}.yaml") for n in ("canonical", "other"))
    assert got.replace(name=want.name) == want
