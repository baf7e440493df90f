"""``dosoc estimate`` on the CSVs labs and loggers write: other delimiters, comment lines before the
header, absolute times, a clock that restarts, wrong units, and cycles that measure no capacity.

Each case is made from one canonical file and compared with its run, so a form that is read
differently from the canonical one fails here.
"""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest
from test_estimate_bad_data import estimate, nasa_cycles, one_line_error
from test_estimate_cli import read_csv, scenario_columns, write_csv

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cell.soh import (
    PLAUSIBLE_SOH,
    SOH_TEMPERATURE_WINDOW_C,
    causal_soh,
    soh_refused,
    soh_was_measured,
)
from dosoc_ros.data.csv_header import parse_field, resolve_columns
from dosoc_ros.data.csv_table import REQUIRED_COLUMNS, WANTED_COLUMNS, TimeResets, read_table, split_records
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation.estimator import soc_from_voltage
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import params_dir

CELL = str(params_dir() / "synthetic" / "cell.yaml")
NASA_PARAMS = params_dir() / "nasa"
NASA_CELL = str(NASA_PARAMS / "cell.yaml")


def canonical(tmp_path, capsys) -> tuple[dict, dict]:
    """The scenario's columns and the output of its comma-separated file."""
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "canonical.csv", cols)
    assert estimate(tmp_path, src, "--cell", CELL, out="canonical_out.csv") == 0
    capsys.readouterr()
    return cols, read_csv(tmp_path / "canonical_out.csv")


@pytest.mark.parametrize(
    ("delimiter", "preamble"),
    [(";", ""), ("\t", ""), (",", "# logger: bench 3\n# cell: A17\n\n"), (";", "# exported\n")],
)
def test_semicolon_tab_and_comment_lines_read_as_the_comma_file(tmp_path, capsys, delimiter, preamble):
    cols, reference = canonical(tmp_path, capsys)
    text = (tmp_path / "canonical.csv").read_text().replace(",", delimiter)
    src = tmp_path / "other.csv"
    src.write_text(preamble + text)
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    out = read_csv(tmp_path / "out.csv")
    np.testing.assert_array_equal(out["soc"], reference["soc"])
    assert read_table(src).n_rows == len(cols["time_s"])  # the whole-file reader of train and identify too


def test_a_bad_number_after_comment_lines_names_its_line_in_the_file(tmp_path, capsys):
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", cols)
    lines = src.read_text().splitlines(keepends=True)
    lines[5] = lines[5].replace(lines[5].split(",")[0], "oops", 1)  # the 5th data row
    src.write_text("# two comment lines\n#\n" + "".join(lines))
    assert estimate(tmp_path, src, "--cell", CELL) == 2
    assert "line 8: column voltage_v is not a number: 'oops'" in one_line_error(capsys)


def test_a_time_in_a_form_not_read_names_the_forms_that_are(tmp_path, capsys):
    src = tmp_path / "us_dates.csv"
    src.write_text("DateTime,Current,Voltage,Temp\n03/01/2024 11:59:00.9 PM,1,3.7,25\n")
    assert estimate(tmp_path, src, "--cell", CELL) == 2
    line = one_line_error(capsys)
    assert "column DateTime is not a number: '03/01/2024 11:59:00.9 PM'" in line and "ISO 8601" in line


def test_absolute_times_are_written_back_exactly(tmp_path, capsys):
    _, cols = scenario_columns()
    epoch = 1_700_000_000.25 + cols["time_s"]
    src = write_csv(tmp_path / "in.csv", dict(cols, time_s=epoch))
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    out = read_csv(tmp_path / "out.csv")
    np.testing.assert_array_equal(out["time_s"], epoch)  # 9 significant digits had lost the seconds


def test_a_clock_restart_starts_a_record_and_a_glitch_does_not():
    time_s = np.r_[np.arange(1000.0), np.arange(500.0)]
    np.testing.assert_array_equal(np.bincount(TimeResets().ids(time_s)), [1000, 500])  # its first row too
    glitch = np.arange(1000.0)
    glitch[300] = 10.0  # one row off the clock, then the clock again
    np.testing.assert_array_equal(TimeResets().ids(glitch), np.zeros(1000))
    glitch[301] = 10.0  # the same value twice is no clock either
    np.testing.assert_array_equal(TimeResets().ids(glitch), np.zeros(1000))
    blocks = TimeResets()  # the same ids block by block, a block boundary next to the restart
    ids = np.concatenate([blocks.ids(time_s[:999]), blocks.ids(time_s[999:1002]), blocks.ids(time_s[1002:])])
    np.testing.assert_array_equal(ids, TimeResets().ids(time_s))
    blocks = TimeResets()  # the new clock's first row the last of a block: it stays behind
    ids = np.concatenate([blocks.ids(time_s[:1001]), blocks.ids(time_s[1001:])])
    np.testing.assert_array_equal(np.bincount(ids), [1001, 499])


def test_a_file_whose_clock_restarts_is_estimated_after_the_restart(tmp_path, capsys):
    cols, reference = canonical(tmp_path, capsys)
    joined = {k: np.r_[v, v] for k, v in cols.items()}
    src = write_csv(tmp_path / "joined.csv", joined)
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    assert "2 record(s)" in capsys.readouterr().out
    out = read_csv(tmp_path / "out.csv")
    n = len(cols["time_s"])
    np.testing.assert_array_equal(out["soc"][:n], reference["soc"])
    np.testing.assert_array_equal(out["soc"][n:], reference["soc"])  # the restart's first row starts it


@pytest.mark.parametrize("units_row", ["", "s,A,V,degC\n"])
def test_files_joined_with_their_headers_read_as_files_joined_without(tmp_path, capsys, units_row):
    _, cols = scenario_columns()
    names = {"time_s": "Time", "current_a": "Current", "voltage_v": "Voltage", "temperature_c": "Temp"}
    one = {names[k]: cols[k] for k in names}
    head, _, body = write_csv(tmp_path / "one.csv", one).read_text().partition("\n")
    plain = tmp_path / "plain.csv"
    plain.write_text(head + "\n" + units_row + body + body)
    assert estimate(tmp_path, plain, "--cell", CELL, out="plain_out.csv") == 0
    capsys.readouterr()
    joined = tmp_path / "joined.csv"
    joined.write_text(head + "\n" + units_row + body + head + "\n" + units_row + body)
    assert estimate(tmp_path, joined, "--cell", CELL) == 0
    err = capsys.readouterr().err
    line = 2 + bool(units_row) + len(cols["time_s"])
    assert f"skipped the header repeated inside the file on 1 line(s) (first at line {line})" in err
    out, reference = read_csv(tmp_path / "out.csv"), read_csv(tmp_path / "plain_out.csv")
    np.testing.assert_array_equal(out["soc"], reference["soc"])
    assert read_table(joined).n_rows == 2 * len(cols["time_s"])  # the whole-file reader too


def test_cycles_whose_clock_restarts_without_a_cycle_column_keep_their_first_row_and_soc0(tmp_path, capsys):
    """NASA cycles on each cycle's own time, one after another, no ``cycle`` column, ``soc0`` on each
    first row: every restart starts a record at its first row, as the ``cycle`` column would."""
    cols = nasa_cycles(3)
    first = np.r_[True, np.diff(cols["cycle"]) != 0]
    cols["soc0"] = np.where(first, 1.0, np.nan)
    with_cycles = write_csv(tmp_path / "cycles.csv", cols)
    assert estimate(tmp_path, with_cycles, "--cell", NASA_CELL, out="cycles_out.csv") == 0
    without = write_csv(tmp_path / "restarts.csv", {k: v for k, v in cols.items() if k != "cycle"})
    records = split_records(read_table(without), 2.0).records
    assert [r.soc0 for r in records] == [1.0, 1.0, 1.0] and [len(r) for r in records] == list(
        np.bincount(cols["cycle"])[1:]
    )
    assert estimate(tmp_path, without, "--cell", NASA_CELL) == 0
    assert "not after an earlier row's" not in capsys.readouterr().err
    out, reference = read_csv(tmp_path / "out.csv"), read_csv(tmp_path / "cycles_out.csv")
    np.testing.assert_allclose(out["soc"], reference["soc"], atol=1e-9)


def test_a_current_in_milliamperes_is_one_line_naming_the_unit(tmp_path, capsys):
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", dict(cols, current_a=1000.0 * cols["current_a"]))
    assert estimate(tmp_path, src, "--cell", CELL) == 2
    line = one_line_error(capsys)
    assert "current_a must be in amperes (a current in mA: divide by 1000)" in line


@pytest.mark.parametrize(("scale", "hint"), [(1000.0, "a time in ms"), (1 / 3600.0, "a time in hours")])
def test_a_time_not_in_seconds_is_warned_about(tmp_path, capsys, scale, hint):
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", dict(cols, time_s=scale * cols["time_s"]))
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    err = capsys.readouterr().err
    assert "time_s must be in seconds" in err and hint in err


def test_an_soh_in_percent_is_one_line(tmp_path, capsys):
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", dict(cols, soh=np.full(len(cols["soh"]), 98.0)))
    assert estimate(tmp_path, src, "--cell", CELL) == 2
    assert "column soh must be a fraction" in (line := one_line_error(capsys))
    assert "(a percentage? divide by 100)" in line


def test_the_causal_soh_takes_only_a_plausible_capacity():
    low, high = PLAUSIBLE_SOH
    assert causal_soh(1.8, 2.0) == pytest.approx(0.9) and soh_was_measured(1.8, 2.0)
    for delivered in (0.4 * low * 2.0, 1.05 * high * 2.0):  # a partial discharge; regen counted twice
        assert causal_soh(delivered, 2.0) == 1.0
        assert not soh_was_measured(delivered, 2.0) and soh_refused(delivered, 2.0)
    assert not soh_refused(None, 2.0) and not soh_refused(0.0, 2.0)  # a first record: nothing to refuse
    window = SOH_TEMPERATURE_WINDOW_C
    assert soh_was_measured(1.8, 2.0, window) and soh_was_measured(1.8, 2.0, float("nan"))  # unknown: kept
    assert causal_soh(1.8, 2.0, -1.01 * window) == 1.0 and soh_refused(1.8, 2.0, 1.01 * window)


def test_a_cycle_after_a_partial_one_takes_the_prior_with_a_warning(tmp_path, capsys):
    cols = nasa_cycles(3)
    first = cols["cycle"] == 1
    keep = ~first | (np.cumsum(first) < first.sum() // 3)  # cycle 1 stops a third of the way down
    src = write_csv(tmp_path / "in.csv", {k: v[keep] for k, v in cols.items()})
    assert estimate(tmp_path, src, "--cell", NASA_CELL) == 0
    err = capsys.readouterr().err
    assert "1 record(s) (in_c2) took the profile's SOH prior" in err and "give an soh column" in err


def test_a_cycle_after_one_that_began_part_discharged_takes_the_prior_in_the_file_and_the_stream(
    tmp_path, capsys
):
    """B0005's cycles cut at 20 % of their rows: each delivers about 0.75 of a capacity, within the
    plausible range, but no capacity (their next cycles read 13-14 % RMSE so). The voltage at a
    record's ends tells: it began at about 80 %. ``dosoc estimate`` and the stream alike refuse
    it; the whole cycles (rested full to rested empty) still measure their SOH."""
    from dosoc_ros.estimation.filter_config import FilterConfig
    from dosoc_ros.estimation.pipeline import Pipeline
    from dosoc_ros.estimation.stream import EkfStream

    whole = nasa_cycles(3)
    first_rows = np.r_[0, np.flatnonzero(np.diff(whole["cycle"])) + 1]
    lengths = np.diff(np.r_[first_rows, len(whole["cycle"])])
    cut_from = np.repeat(first_rows + lengths // 5, lengths)
    cols = {k: v[np.arange(len(v)) >= cut_from] for k, v in whole.items()}
    profile = CellProfile.load(NASA_CELL)
    reader = functools.partial(soc_from_voltage, profile)
    for data, measured in ((whole, [False, True, True]), (cols, [False, False, False])):
        src = write_csv(tmp_path / "in.csv", data)
        assert [
            r.soh_measured for r in split_records(read_table(src), 2.0, read_soc=reader).records
        ] == measured
        assert estimate(tmp_path, src, "--cell", NASA_CELL) == 0
        err = capsys.readouterr().err
        assert ("2 record(s) (in_c2, in_c3) took the profile's SOH prior" in err) == (not measured[1])
        assert "did not run from full to empty" in err or measured[1]
        pipeline = Pipeline(profile, FilterConfig.load(NASA_PARAMS / "qr.yaml"))
        stream = EkfStream(pipeline, 1, ScreenLimits(), 600.0)
        starts = np.r_[0.0, np.diff(data["cycle"])] > 0
        ends_s = np.where(np.roll(starts, -1), data["time_s"], 0.0)  # each cycle's last time
        offset_s = np.cumsum(np.where(starts, np.roll(ends_s, 1) + 3600.0, 0.0))  # an hour's rest between
        stamps_ns = np.round((data["time_s"] + offset_s + 1.0) * 1e9).astype(np.int64)
        sohs = {}
        for k, stamp in enumerate(stamps_ns.tolist()):
            step = stream.step(
                stamp, *(data[c][k : k + 1] for c in ("current_a", "voltage_v", "temperature_c"))
            )
            sohs[int(step.record_index[0])] = float(step.soh[0])
        assert stream.soh_refused == (0 if measured[1] else 2)
        assert abs(sohs[2] - sohs[1]) > 0.003 if measured[1] else sohs[2] == sohs[1]  # measured, or the prior


def test_a_cycle_after_one_at_another_temperature_takes_the_prior(tmp_path, capsys):
    """Tests at several temperatures in one file: the cold one's delivered charge is no SOH of the
    next, nor the warm one's of the cold one; a room's drift (within 5 degC) still measures one."""
    cols = nasa_cycles(3)
    for shift_c, expected in ((4.0, [False, True, True]), (-20.0, [False, False, False])):
        shifted = dict(cols, temperature_c=cols["temperature_c"] + np.where(cols["cycle"] == 2, shift_c, 0.0))
        src = write_csv(tmp_path / "in.csv", shifted)
        records = split_records(read_table(src), 2.0).records
        assert [r.soh_measured for r in records] == expected
        assert estimate(tmp_path, src, "--cell", NASA_CELL) == 0
        err = capsys.readouterr().err
        warned = "2 record(s) (in_c2, in_c3) took the profile's SOH prior" in err
        assert warned == (shift_c < -5.0) and ("ran more than 5 degC away" in err) == warned
        # what the rule took instead is said where it is far from 1 (B0005's 0.93)
        assert ("note: 2 record(s) (in_c2, in_c3) took an SOH of 0.9" in err) == (not warned)


def _with_header(tmp_path, cols: dict, names: dict[str, str], scale: dict[str, float] | None = None):
    """The scenario's CSV with its columns renamed (and scaled: the file's units)."""
    scale = scale or {}
    renamed = {names.get(k, k): np.asarray(v, dtype=float) * scale.get(k, 1.0) for k, v in cols.items()}
    return write_csv(tmp_path / "renamed.csv", renamed)


CYCLER_NAMES = {
    "time_s": "Test_Time(s)",
    "current_a": "Current(A)",
    "voltage_v": "Voltage(V)",
    "temperature_c": "Aux_Temperature_1(C)",
    "soh": "SOH",
    "extra": "Step_Time(s)",
}
UNIT_NAMES = {
    "time_s": "Time [ms]",
    "current_a": "Current (mA)",
    "voltage_v": "voltage_mV",
    "temperature_c": "Temp (K)",
}

#: A BMS's log: camel case, whose-words (pack, cell, batt) and the quantity said by its unit alone.
BMS_NAMES = {
    "time_s": "TimeStamp",
    "current_a": "PackCurrent",
    "voltage_v": "Batt_V",
    "temperature_c": "TCell",
    "extra": "Cell_Voltage_Max",
}
BMS_UNIT_NAMES = {
    "time_s": "time_ms",
    "current_a": "I_bat (mA)",
    "voltage_v": "VCell_mV",
    "temperature_c": "Tbatt",
}


@pytest.mark.parametrize(
    ("names", "scale", "kelvin", "atol"),
    [
        (CYCLER_NAMES, {}, False, 0.0),  # the same numbers: the same estimates
        (UNIT_NAMES, {"time_s": 1000.0, "current_a": 1000.0, "voltage_v": 1000.0}, True, 1e-7),
        (BMS_NAMES, {}, False, 0.0),
        (BMS_UNIT_NAMES, {"time_s": 1000.0, "current_a": 1000.0, "voltage_v": 1000.0}, False, 1e-7),
    ],
)
def test_a_cycler_header_and_its_units_are_read_as_the_project_columns(
    tmp_path, capsys, names, scale, kelvin, atol
):
    cols, reference = canonical(tmp_path, capsys)
    if kelvin:
        cols = dict(cols, temperature_c=np.asarray(cols["temperature_c"]) + 273.15)
    assert estimate(tmp_path, _with_header(tmp_path, cols, names, scale), "--cell", CELL) == 0
    out = read_csv(tmp_path / "out.csv")
    np.testing.assert_allclose(out["soc"], reference["soc"], rtol=0, atol=atol)
    np.testing.assert_array_equal(out["time_s"], reference["time_s"])  # ms / 1000 exactly, no float noise


@pytest.mark.parametrize(
    ("names", "needle"),
    [
        ({"current_a": "Current (kA)"}, "column 'Current (kA)' reads as current_a in a unit 'ka' not known"),
        (
            {"voltage_v": "Voltage", "extra": "Voltage(V)"},
            "columns ['Voltage', 'Voltage(V)'] are all voltage_v",
        ),
        ({"temperature_c": "Aux_Voltage(V)"}, "missing column(s) ['temperature_c']"),
    ],
)
def test_a_header_that_cannot_be_read_is_one_line_naming_it(tmp_path, capsys, names, needle):
    _, cols = scenario_columns()
    assert estimate(tmp_path, _with_header(tmp_path, cols, names), "--cell", CELL) == 2
    assert needle in one_line_error(capsys)


def test_a_name_with_whose_words_ranks_below_the_plain_names():
    header = [
        "Time",
        "Pack Voltage",
        "Cell Voltage",
        "Current",
        "Ambient Temp",
        "Batt Temp",
        "Charge_Current",
    ]
    taken = {c.name: header[c.index] for c in resolve_columns(header, WANTED_COLUMNS, REQUIRED_COLUMNS, "f")}
    assert taken == {
        "time_s": "Time",
        "voltage_v": "Cell Voltage",
        "current_a": "Current",
        "temperature_c": "Batt Temp",
    }
    with pytest.raises(FileFormatError, match=re.escape("column 'Pack_Current (kA)' reads as current_a")):
        resolve_columns(["t (s)", "Pack_Current (kA)", "V", "T (C)"], WANTED_COLUMNS, REQUIRED_COLUMNS, "f")
    for cells, voltage in ((["Cell1_mV"], "Cell1_mV"), (["Pack Voltage (V)", "Cell_mV"], "Cell_mV")):
        header = ["Time", *cells, "I", "T (C)"]  # a cell's number; a cell's voltage over its pack's
        columns = resolve_columns(header, WANTED_COLUMNS, REQUIRED_COLUMNS, "f")
        assert {c.name: header[c.index] for c in columns}["voltage_v"] == voltage
    for cell in ("Cell_T", "CellT"):  # whose-words make a T a temperature: no time is the cell's
        assert (
            resolve_columns(["t (s)", "I", "V", cell], WANTED_COLUMNS, REQUIRED_COLUMNS, "f")[-1].index == 3
        )


def test_missing_value_marks_and_decimal_commas_read_as_numbers(tmp_path, capsys):
    _, cols = scenario_columns()
    blank = dict(cols, temperature_c=np.asarray(cols["temperature_c"], dtype=float).copy())
    blank["temperature_c"][10:14] = np.nan  # the comma file: empty fields
    assert (
        estimate(tmp_path, write_csv(tmp_path / "blank.csv", blank), "--cell", CELL, out="blank.csv.out") == 0
    )
    capsys.readouterr()
    text = (tmp_path / "blank.csv").read_text().splitlines()
    header = text[0].split(",")
    t = header.index("temperature_c")
    rows = [line.split(",") for line in text[1:]]
    for i, mark in ((10, "NA"), (11, "null"), (12, "-"), (13, "N/A")):
        rows[i][t] = mark
    semicolon = "\n".join([";".join(header), *(";".join(f.replace(".", ",") for f in r) for r in rows)])
    src = tmp_path / "european.csv"
    src.write_text(semicolon + "\n")
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    assert "4 row(s) gave no temperature and were read at the last measured one" in capsys.readouterr().err
    reference = read_csv(tmp_path / "blank.csv.out")
    np.testing.assert_array_equal(read_csv(tmp_path / "out.csv")["soc"], reference["soc"])
    assert np.isfinite(reference["innovation_v"][10:14]).all()  # estimated, not skipped


@pytest.mark.parametrize("encoding", ["utf-16", "cp1252"])
def test_a_utf16_or_windows_text_file_reads_as_the_utf8_one(tmp_path, capsys, encoding):
    cols, reference = canonical(tmp_path, capsys)
    text = (tmp_path / "canonical.csv").read_text().replace("extra", "Cell Temp (°C) spare", 1)
    src = tmp_path / f"{encoding}.csv"
    src.write_bytes(text.encode(encoding))
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    np.testing.assert_array_equal(read_csv(tmp_path / "out.csv")["soc"], reference["soc"])
    assert read_table(src).n_rows == len(cols["time_s"])


def test_a_decimal_comma_is_read_only_where_commas_do_not_separate():
    assert parse_field("3,712", decimal_comma=True) == 3.712
    with pytest.raises(ValueError):
        parse_field("1,234")  # a quoted thousands mark in a comma-separated file is no 1.234
    assert np.isnan(parse_field(" N/A "))


def test_the_project_name_wins_over_another_column_of_its_quantity(tmp_path, capsys):
    cols, reference = canonical(tmp_path, capsys)
    src = _with_header(tmp_path, dict(cols, extra=np.full(len(cols["time_s"]), 7.0)), {"extra": "Time"})
    assert estimate(tmp_path, src, "--cell", CELL) == 0  # time_s is the time; a logger's Time column aside
    np.testing.assert_array_equal(read_csv(tmp_path / "out.csv")["soc"], reference["soc"])


def test_a_bad_cycle_after_comment_lines_names_its_line_in_the_file(tmp_path, capsys):
    _, cols = scenario_columns()
    cycle = np.ones(len(cols["time_s"]))
    cycle[3] = 1.5  # the 4th data row
    src = write_csv(tmp_path / "in.csv", dict(cols, cycle=cycle))
    src.write_text("# a comment\n# another\n" + src.read_text())
    assert estimate(tmp_path, src, "--cell", CELL) == 2
    assert "line 7: column cycle must be an integer" in one_line_error(capsys)
    with pytest.raises(FileFormatError, match="line 7: column cycle"):
        split_records(read_table(src), 2.0)


def test_a_column_empty_in_every_row_is_named(tmp_path, capsys):
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", dict(cols, temperature_c=np.full(len(cols["time_s"]), np.nan)))
    assert estimate(tmp_path, src, "--cell", CELL) == 2
    line = one_line_error(capsys)
    assert "no usable rows: temperature_c empty in every row" in line and "as a constant column" in line
