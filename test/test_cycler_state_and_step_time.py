"""Maccor's unsigned ``Amps`` signed by its ``State`` column, and Neware's and Arbin's step times:
a per-step time joined into one running time beside a step index, a test's total time or a
clock preferred over it, and a time that restarts with nothing to join it cut with a warning.

Each form is written from one canonical file (with a rest at its start) and must give its
estimates exactly; the refusals and warnings name the columns."""

from __future__ import annotations

import csv
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from test_estimate_bad_data import CELL, estimate, one_line_error
from test_estimate_cli import read_csv, scenario_columns, write_csv

from dosoc_ros.data import csv_stream
from dosoc_ros.data.csv_header import resolve_columns
from dosoc_ros.data.csv_table import WANTED_COLUMNS, ReadOptions, read_table
from dosoc_ros.data.cycler_columns import StepClock

#: Rows of each step of the Neware forms (longer than a minute, so a per-step time falls back by more).
STEP_ROWS = 150
REST_ROWS = 30


@pytest.fixture
def canonical(tmp_path, capsys):
    """The canonical file (a rest, then the scenario's charge and discharge) and its estimates."""
    _, cols = scenario_columns()
    cols = {k: np.asarray(cols[k], dtype=float).copy() for k in ("time_s", "current_a", "voltage_v")}
    cols["current_a"][:REST_ROWS] = 0.0
    cols["temperature_c"] = np.full(len(cols["time_s"]), 25.0)
    src = write_csv(tmp_path / "canonical.csv", cols)
    assert estimate(tmp_path, src, "--cell", CELL, out="canonical.out") == 0
    capsys.readouterr()
    return cols, read_csv(tmp_path / "canonical.out")["soc"]


def _write(path, columns: dict[str, list]):
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(columns))
        writer.writerows(zip(*columns.values(), strict=True))
    return path


def _states(current: np.ndarray, rest: str = "R") -> list[str]:
    return ["D" if i > 0 else "C" if i < 0 else rest for i in current]


def _maccor(cols, state="State", amps=None, states=None) -> dict[str, list]:
    """The canonical columns as a Maccor export: unsigned ``Amps`` (or ``amps``) and a state column."""
    current = cols["current_a"]
    return {
        "Rec#": list(range(1, len(current) + 1)),
        "Test (Sec)": [repr(float(t)) for t in cols["time_s"]],
        "Step (Sec)": [repr(float(t % STEP_ROWS)) for t in cols["time_s"]],
        "Amps": [repr(float(x)) for x in (np.abs(current) if amps is None else amps)],
        "Volts": [repr(float(v)) for v in cols["voltage_v"]],
        state: states or _states(current),
        "Temp 1": [repr(float(c)) for c in cols["temperature_c"]],
    }


def _run(tmp_path, name: str, columns: dict[str, list], *options: str) -> tuple[int, str, np.ndarray | None]:
    path = _write(tmp_path / f"{name}.csv", columns)
    code = estimate(tmp_path, path, "--cell", CELL, *options, out=f"{name}.out")
    out = read_csv(tmp_path / f"{name}.out")["soc"] if code != 2 else None
    return code, path, out


# --- Maccor: the state signs an unsigned current ---------------------------------------------


def test_an_unsigned_current_is_signed_by_the_state_column(tmp_path, canonical, capsys):
    cols, want = canonical
    for name, columns, options in (
        ("state", _maccor(cols), ()),
        ("md", _maccor(cols, state="MD"), ()),
        ("other_at_rest", _maccor(cols, states=_states(cols["current_a"], rest="O")), ()),
        ("option", _maccor(cols), ("--current-positive", "charge")),
    ):
        code, _, got = _run(tmp_path, name, columns, *options)
        assert code == 0, name
        np.testing.assert_array_equal(got, want, err_msg=name)
        err = capsys.readouterr().err
        assert (
            "dosoc estimate: note: current column Amps has no sign (its charge rows are not negative)" in err
        ), name
        assert ("--current-positive charge does not apply" in err) == (name == "option"), name


def test_the_whole_file_reader_of_the_training_commands_signs_it_the_same_way(tmp_path, canonical):
    cols, _ = canonical
    told = []
    path = _write(tmp_path / "maccor.csv", _maccor(cols))
    table = read_table(path, options=ReadOptions(tell=lambda kind, text: told.append(kind)))
    np.testing.assert_array_equal(table.columns["current_a"], cols["current_a"])
    np.testing.assert_array_equal(table.columns["time_s"], cols["time_s"])
    assert told == ["note"]


def test_a_state_that_signs_nothing_on_a_flowing_row_is_refused_naming_it(tmp_path, canonical, capsys):
    cols, _ = canonical
    states = _states(cols["current_a"])
    states[100] = states[101] = "O"
    code, _, _ = _run(tmp_path, "other", _maccor(cols, states=states))
    assert code == 2
    line = one_line_error(capsys)
    assert "column State says ['O'] on 2 row(s) where current flows" in line
    assert "Amps has no sign" in line


def test_a_stray_negative_row_leaves_an_unsigned_current_unsigned(tmp_path, canonical, capsys):
    cols, want = canonical
    amps = np.abs(cols["current_a"])
    amps[5] = -0.002  # a rest row's noise, below -1 mA
    code, _, got = _run(tmp_path, "stray", _maccor(cols, amps=amps))
    assert code == 0
    # the charge rows are charge (read as discharge they would move the SOC by points, not by
    # the stray row's 2 mA for a second)
    np.testing.assert_allclose(got, want, atol=1e-4, rtol=0.0)
    assert "Amps has no sign" in capsys.readouterr().err


def test_an_empty_state_on_a_flowing_row_is_refused_naming_it(tmp_path, canonical, capsys):
    cols, _ = canonical
    states = _states(cols["current_a"])
    states[200] = ""
    code, _, _ = _run(tmp_path, "blank", _maccor(cols, states=states))
    assert code == 2
    assert "column State is empty on 1 row(s) where current flows" in one_line_error(capsys)


def test_a_signed_current_is_not_flipped_by_the_state(tmp_path, canonical, capsys):
    cols, want = canonical
    signed = _maccor(cols, amps=cols["current_a"])
    code, _, got = _run(tmp_path, "signed", signed)
    assert code == 0
    np.testing.assert_array_equal(got, want)
    assert "State" not in capsys.readouterr().err
    swapped = _maccor(cols, amps=cols["current_a"], states=_states(-cols["current_a"]))
    code, _, got = _run(tmp_path, "swapped", swapped)
    np.testing.assert_array_equal(got, want)
    err = capsys.readouterr().err
    assert "warning: column State contradicts the sign of Amps on 870 of 870 row(s)" in err
    assert "--current-positive charge reads it so" in err


def test_a_numeric_state_column_is_no_cycler_state(tmp_path, canonical, capsys):
    cols, want = canonical
    numeric = _maccor(cols, amps=cols["current_a"], states=["3"] * len(cols["time_s"]))
    code, _, got = _run(tmp_path, "numeric", numeric)
    assert code == 0
    np.testing.assert_array_equal(got, want)
    assert "State" not in capsys.readouterr().err


# --- Neware and Arbin: a step's own time -----------------------------------------------------


def _clock(seconds: float) -> str:
    whole = int(seconds)
    return f"{whole // 3600:02d}:{whole // 60 % 60:02d}:{whole % 60:02d}"


def _neware(cols, time="Time", clock=False, step="Step", **extra) -> dict[str, list]:
    """The canonical columns as a Neware export: a time restarting at every step of
    :data:`STEP_ROWS` rows (in seconds, or as ``hh:mm:ss``), a step index, and ``extra`` columns."""
    n = len(cols["time_s"])
    steps = np.arange(n) // STEP_ROWS
    starts = cols["time_s"][steps * STEP_ROWS]
    per_step = cols["time_s"] - starts
    out = {"DataPoint": list(range(1, n + 1))}
    out |= {step: [int(s) + 1 for s in steps]} if step else {}
    out[time] = [_clock(t) if clock else repr(float(t)) for t in per_step]
    out |= extra
    out["Current(A)"] = [repr(float(x)) for x in cols["current_a"]]
    out["Voltage(V)"] = [repr(float(v)) for v in cols["voltage_v"]]
    out["Temperature(C)"] = [repr(float(c)) for c in cols["temperature_c"]]
    return out


def test_a_per_step_time_beside_a_step_index_runs_on_as_one_time(tmp_path, canonical, capsys, monkeypatch):
    cols, want = canonical
    origin = datetime(2024, 3, 1, 8, 0, tzinfo=UTC)
    for name, columns, note in (
        ("seconds", _neware(cols), True),
        ("clock", _neware(cols, clock=True), True),
        ("arbin_step", _neware(cols, time="Step_Time(s)", step="Step_Index"), True),
        ("total", _neware(cols, **{"Total Time": [repr(float(t)) for t in cols["time_s"]]}), False),
        (  # a bare Time over a date-time (often written to the second only), joined by the steps
            "realtime",
            _neware(
                cols, Realtime=[(origin + timedelta(seconds=float(t))).isoformat() for t in cols["time_s"]]
            ),
            True,
        ),
        (
            "arbin",
            _neware(cols, "Step_Time(s)", step="Step_Index", **{"Test_Time(s)": list(cols["time_s"])}),
            False,
        ),
    ):
        code, path, got = _run(tmp_path, name, columns)
        assert code == 0, name
        np.testing.assert_allclose(got, want, atol=1e-12, rtol=0.0, err_msg=name)
        captured = capsys.readouterr()
        assert "1 record(s)" in captured.out, name
        joined = f"restarts at each step (column {'Step_Index' if 'arbin' in name else 'Step'})"
        assert (joined in captured.err) == note, (name, captured.err)
        assert (
            "each of 5 step(s) starting one sample period (1 s, the median interval)" in captured.err
            or not note
        )
        table = read_table(path)  # the whole-file reader of the training commands
        np.testing.assert_array_equal(table.columns["time_s"] - table.columns["time_s"][0], cols["time_s"])
    monkeypatch.setattr(csv_stream, "BLOCK_ROWS", 64)  # the running time carried from block to block
    code, _, got = _run(tmp_path, "blocks", _neware(cols))
    np.testing.assert_array_equal(got, want)


def test_a_per_step_time_without_a_step_index_is_cut_into_records_with_a_warning(tmp_path, canonical, capsys):
    cols, _ = canonical
    code, _, _ = _run(tmp_path, "no_step", _neware(cols, step=None))
    assert code == 0
    captured = capsys.readouterr()
    assert "6 record(s)" in captured.out
    assert (
        "warning: time column Time falls back by more than 60 s 5 time(s): the file is read as 6 records"
        in captured.err
    )
    assert "or the step index (Step, Step_Index) beside it" in captured.err


def test_a_tests_own_time_beside_a_step_index_is_cut_where_a_second_test_is_joined_on(
    tmp_path, canonical, capsys
):
    cols, _ = canonical
    columns = _neware(cols, **{"Time": [repr(float(t)) for t in cols["time_s"]]})
    twice = {k: v + v for k, v in columns.items()}  # the same test written twice, end to end
    twice["Step"] = columns["Step"] + [s + max(columns["Step"]) for s in columns["Step"]]
    code, _, _ = _run(tmp_path, "twice", twice)
    assert code == 0
    captured = capsys.readouterr()
    assert "2 record(s)" in captured.out
    assert "restarts at each step" not in captured.err


def test_a_step_column_of_names_tells_no_step_change(tmp_path, canonical):
    cols, _ = canonical
    columns = _neware(cols, **{"Total Time": [repr(float(t)) for t in cols["time_s"]]})
    columns["Step"] = ["CC_DChg" if i > 0 else "CC_Chg" for i in cols["current_a"]]
    table = read_table(_write(tmp_path / "named.csv", columns))
    assert np.isnan(table.columns["step"]).all()
    np.testing.assert_array_equal(table.columns["time_s"], cols["time_s"])


def test_the_step_clock_gives_the_same_times_however_the_file_is_blocked():
    rng = np.random.default_rng(3)
    steps = np.repeat(np.arange(40), rng.integers(2, 30, size=40)).astype(float)
    time_s = np.concatenate([0.5 * np.arange(np.count_nonzero(steps == s)) for s in np.unique(steps)])
    time_s[7] = np.nan
    whole = StepClock()(time_s, steps)
    assert np.all(np.diff(whole[np.isfinite(whole)]) > 0.0)
    blocked = StepClock()
    parts = [blocked(time_s[lo : lo + 13], steps[lo : lo + 13]) for lo in range(0, len(time_s), 13)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


@pytest.mark.parametrize(
    ("header", "want"),
    [
        (  # Neware BTS: a step's Time beside the test's Total Time
            ["DataPoint", "Cycle Index", "Step Index", "Step Type", "Time", "Total Time", "Current(A)"],
            {"time_s": "Total Time", "step": "Step Index", "current_a": "Current(A)"},
        ),
        (  # a bare Time over a date-time, beside a step index too (the steps join it)
            ["Step", "Time", "Realtime", "Current(A)"],
            {"time_s": "Time", "step": "Step", "current_a": "Current(A)"},
        ),
        (["Time", "Realtime", "Current(A)"], {"time_s": "Time", "current_a": "Current(A)"}),
        (  # Maccor: the test's time over the step's, the step index without a unit; State over MD
            ["Step", "Test (Sec)", "Step (Sec)", "Amps", "MD", "State"],
            {"time_s": "Test (Sec)", "step": "Step", "current_a": "Amps", "state": "State"},
        ),
        (["Step (Sec)", "Amps", "MD"], {"time_s": "Step (Sec)", "current_a": "Amps", "state": "MD"}),
        (  # Arbin
            ["Date_Time", "Test_Time(s)", "Step_Time(s)", "Step_Index", "Current(A)"],
            {"time_s": "Test_Time(s)", "step": "Step_Index", "current_a": "Current(A)"},
        ),
        (  # two step indices are no error: either tells where the steps change
            ["Step_Index", "Steps", "Time", "Current(A)"],
            {"time_s": "Time", "step": "Step_Index", "current_a": "Current(A)"},
        ),
    ],
)
def test_cycler_time_step_and_state_columns_are_named(header, want):
    columns = resolve_columns(header, WANTED_COLUMNS, ("time_s", "current_a"), "in.csv")
    assert {c.name: header[c.index] for c in columns} == want
