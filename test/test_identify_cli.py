"""``dosoc identify`` on tiny files of the synthetic cell: the fit it reports per file and
temperature (validation files included), its warnings, and what it says about the capacity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tiny_cells import cycle_columns, write_cycles

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data.csv_table import read_table, split_records
from dosoc_ros.training.capacity_check import measure_capacity
from dosoc_ros.training.fit_quality import (
    FitRow,
    VoltageFitTable,
    error_warnings,
    fit_warnings,
    voltage_fit_table,
)
from dosoc_ros.training.identify import identify_profile


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Two cycles each at 25 and 0 degC ambient for training, one of each for validation."""
    root = tmp_path_factory.mktemp("cell")
    return {
        "hot": write_cycles(root / "hot.csv", 25.0, cycles=2, seed=1),
        "cold": write_cycles(root / "cold.csv.gz", 0.0, cycles=2, seed=2),
        "val": write_cycles(root / "val.csv", 25.0, seed=3),
        "valcold": write_cycles(root / "valcold.csv", 0.0, seed=4),
    }


def identify(files, train, val, tmp_path, *extra):
    out = tmp_path / "cell.yaml"
    args = ["identify", "--train", *(str(files[k]) for k in train), "-o", str(out), *extra]
    args += ["--val", *(str(files[k]) for k in val)] if val else []
    assert main(args) == 0
    return out


def records(path, capacity_ah=2.0):
    return split_records(read_table(path), capacity_ah).records


def test_the_fit_is_scored_per_file_and_temperature_on_training_and_validation(files, tmp_path, capsys):
    out = identify(files, ["hot", "cold"], ["val", "valcold"], tmp_path)
    text = capsys.readouterr().out
    assert "voltage fit RMSE (mV)" in text and "training  validation" in text
    for label in ("file hot.csv", "file cold.csv", "file val.csv", "file valcold.csv", "5 degC", "30 degC"):
        assert label in text, label
    assert "Validation voltage RMSE:" in out.read_text()


def test_the_table_scores_training_records_as_the_fit_did(files):
    train = records(files["hot"]) + records(files["cold"])
    result = identify_profile(train, 2.0)
    table = voltage_fit_table(result.profile, train, records(files["val"]))
    assert table.total.train_rmse_v == pytest.approx(result.rmse_v, rel=1e-6)
    assert np.isfinite(table.total.val_rmse_v) and np.isnan(table.by_file[0].val_rmse_v)


def test_a_profile_that_does_not_carry_over_is_warned_about(files, tmp_path, capsys):
    identify(files, ["hot"], ["valcold"], tmp_path)
    err = capsys.readouterr().err
    assert "warning: validation voltage RMSE" in err and "does not carry over" in err
    identify(files, ["hot", "cold"], [], tmp_path, "--activation-k", "0")
    err = capsys.readouterr().err
    assert "temperature coefficient +2.5" in err and "more temperatures" in err
    assert "no --val files" in err


def test_records_at_two_temperatures_fit_the_resistances_arrhenius_law(files, tmp_path, capsys):
    """The tiny cell's resistances rise 3 % per degC below 25 (R0 x1.75 at 0 degC): held constant,
    the fit puts that in an implausible +2.5 mV/degC OCV coefficient and misses by 9.8 mV; with the
    law it finds B 2000 K (x1.85 at 0 degC) and fits to 2.6 mV."""
    out = identify(files, ["hot", "cold"], [], tmp_path)
    captured = capsys.readouterr()
    assert "Arrhenius with B 2000 K (E_a 17 kJ/mol, fitted)" in captured.out
    assert "mV/degC" not in captured.err and "not measured" not in captured.err
    profile = CellProfile.load(out)
    assert profile.resistance_activation_k == 2000.0 and abs(profile.temp_coeff_v_per_c) < 2e-4
    assert profile.fit_temperature_c[0] < 5.0 and profile.fit_temperature_c[1] > 25.0
    held = identify_profile(records(files["hot"]) + records(files["cold"]), 2.0, activation_k=0.0)
    law = identify_profile(records(files["hot"]) + records(files["cold"]), 2.0)
    assert law.rmse_v < 0.3 * held.rmse_v


def test_records_at_one_temperature_assume_a_typical_law_and_say_so(files, tmp_path, capsys):
    out = identify(files, ["hot"], [], tmp_path)
    err = capsys.readouterr().err
    assert "warning: the records lie at" in err and "spread over" in err
    assert "assumed an Arrhenius law with B 3000 K" in err and "--activation-k sets it" in err
    assert CellProfile.load(out).resistance_activation_k == 3000.0
    out = identify(files, ["hot"], [], tmp_path, "--activation-k", "0")
    assert "assumed" not in capsys.readouterr().err
    assert CellProfile.load(out).resistance_activation_k == 0.0
    assert "resistance_activation_k" not in out.read_text()
    with pytest.raises(SystemExit):
        main(["identify", "--train", str(files["hot"]), "-o", str(out), "--activation-k", "-1"])
    assert "must be auto or 0 to 10000 K" in capsys.readouterr().err
    args = ["identify", "--train", str(files["hot"]), str(files["cold"]), "-o", str(out)]
    assert main([*args, "--by-temperature", "drive", "--activation-k", "2000"]) == 2
    assert "the tables carry" in capsys.readouterr().err


def test_each_implausible_fit_gets_a_line_naming_the_data_that_would_fix_it(files):
    result = identify_profile(records(files["hot"]), 2.0)
    flat = list(result.profile.ocv_v)
    flat[5:10] = [flat[5]] * 5
    poor = dataclasses.replace(
        result,
        profile=result.profile.replace(temp_coeff_v_per_c=0.0076, ocv_v=tuple(flat)),
        at_bounds=("r0_ohm", "rc_time_constant_s"),
    )
    table = VoltageFitTable([], [], FitRow("all records", 0.094, float("nan")))
    lines = fit_warnings(poor, table)
    assert len(lines) == 5
    for needle in ("94.0 mV", "+7.60 mV/degC", "R0 =", "RC time constant", "OCV is flat"):
        assert any(needle in line for line in lines), needle
    assert sum("HPPC" in line for line in lines) == 3 and sum("OCV test" in line for line in lines) == 2
    assert fit_warnings(result, voltage_fit_table(result.profile, records(files["hot"]), [])) == []


def test_a_capacity_the_data_contradict_is_said_in_one_line(files, tmp_path, capsys):
    out = identify(files, ["hot", "cold"], [], tmp_path, "--capacity-ah", "1.1")
    err = capsys.readouterr().err.splitlines()
    line = next(x for x in err if "capacity:" in x)
    measured = measure_capacity(records(files["hot"]) + records(files["cold"])).capacity_ah
    assert measured == pytest.approx(1.92, abs=0.03)
    assert line.startswith("dosoc identify: note: capacity: given 1.100 Ah, the data deliver")
    assert f"{measured:.3f} Ah" in line and "SOH prior 1.7" in line and "--capacity-ah auto" in line
    # 1.75 is beyond cell.soh.PLAUSIBLE_SOH, so the later records take the prior too: its median
    # runs over all of them, within 1e-3 of the capacity of them all
    assert CellProfile.load(out).soh_prior == pytest.approx(measured / 1.1, rel=1e-3)


def test_a_dropped_prior_gives_its_reason_and_auto_takes_the_data_capacity(files, tmp_path, capsys):
    out = identify(files, ["hot", "cold"], [], tmp_path, "--capacity-ah", "0.9")
    err = capsys.readouterr().err
    assert "warning: capacity: given 0.900 Ah" in err and "no first records" not in err
    assert "2.14 times capacity_ah 0.9 Ah, beyond the 2 a profile accepts" in err
    assert "first record counts 0.900 Ah, 47 %" in err
    assert "2.14 times" in out.read_text() and CellProfile.load(out).soh_prior == 1.0
    out = identify(files, ["hot", "cold"], [], tmp_path, "--capacity-ah", "auto")
    profile = CellProfile.load(out)
    assert profile.capacity_ah == pytest.approx(1.92, abs=0.03) and profile.soh_prior == pytest.approx(1.0)
    assert "note: capacity: capacity_ah" in capsys.readouterr().err


def test_auto_capacity_is_refused_where_nothing_measures_it(tmp_path, capsys):
    assert (
        main(["identify", "--dataset", "nasa", "--capacity-ah", "auto", "-o", str(tmp_path / "c.yaml")]) == 2
    )
    assert "CSV training files" in capsys.readouterr().err
    assert main(["data", "synthetic", "--scenarios", "0-1", "-o", str(tmp_path / "s.csv")]) == 0
    args = [
        "identify",
        "--train",
        str(tmp_path / "s.csv"),
        "--capacity-ah",
        "auto",
        "-o",
        str(tmp_path / "c.yaml"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "do not measure a capacity (no record discharges over 80 % of SOC)" in err


def _variant(tmp_path, name, drop=(), **change):
    """The tiny 25 degC file with some columns changed (``change``: column -> function of columns)
    and some left out (``drop``)."""
    cols = cycle_columns(25.0, 2, 1)
    cols = {k: v for k, v in {**cols, **{k: f(cols) for k, f in change.items()}}.items() if k not in drop}
    lines = [",".join(cols)] + [",".join(f"{v:.9g}" for v in row) for row in zip(*cols.values(), strict=True)]
    path = tmp_path / f"{name}.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"soc_true": lambda c: 100.0 * c["soc_true"]}, "soc_true reaches 100; it must be a fraction"),
        (
            {"current_a": lambda c: 1000.0 * c["current_a"]},
            "times the capacity (2 Ah): give the cell's capacity",
        ),
        ({"time_s": lambda c: 1000.0 * c["time_s"]}, "the columns' units are off (current_a in mA"),
        (
            {"voltage_v": lambda c: 1000.0 * c["voltage_v"]},
            "one cell's voltage in volts (in mV? divide by 1000)",
        ),
        ({"current_a": lambda c: -c["current_a"]}, "current_a must be positive on discharge"),
    ],
)
def test_a_unit_or_sign_slip_is_refused_naming_the_column(tmp_path, capsys, change, expected):
    src = _variant(tmp_path, "slip", **change)
    assert main(["identify", "--train", str(src), "-o", str(tmp_path / "c.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "slip.csv: record slip_c1" in err and expected in err
    assert not (tmp_path / "c.yaml").exists()


def test_what_the_data_leave_out_is_warned_about_and_too_little_is_refused(tmp_path, capsys):
    keep = {k: v for k, v in cycle_columns(25.0, 1, 1).items()}
    rows = (keep["soc_true"] > 0.4) & (keep["soc_true"] < 0.8)
    mid = tmp_path / "band.csv"
    mid.write_text(
        "\n".join(
            [",".join(keep)]
            + [
                ",".join(f"{v:.9g}" for v in row)
                for row in zip(*(v[rows] for v in keep.values()), strict=True)
            ]
        )
        + "\n"
    )
    assert main(["identify", "--train", str(mid), "-o", str(tmp_path / "c.yaml")]) == 0
    err = capsys.readouterr().err
    assert "cover reference SOC 0.40-0.80 only" in err and "reach full and empty" in err
    assert "capacity_ah is the default 2 Ah" in err and "give the cell's capacity with --capacity-ah" in err
    constant = _variant(tmp_path, "cc", current_a=lambda c: np.full(len(c["current_a"]), 0.2))
    args = ["identify", "--train", str(constant), "--capacity-ah", "2", "-o", str(tmp_path / "c.yaml")]
    assert main(args) == 2  # soc_true still falls as the 4 A pulses took it: 20 times faster
    assert "times the capacity (2 Ah)" in capsys.readouterr().err
    constant = _variant(
        tmp_path, "cc", drop=("soc_true",), current_a=lambda c: np.full(len(c["current_a"]), 0.2)
    )
    assert main([*args, "--reference-soc0", "1"]) == 0
    assert "never steps by 0.2 A (C/10)" in capsys.readouterr().err
    short = _variant(tmp_path, "short", time_s=lambda c: c["time_s"])
    short.write_text("\n".join(short.read_text().splitlines()[:40]) + "\n")
    assert main(["identify", "--train", str(short), "-o", str(tmp_path / "c.yaml")]) == 2
    assert "hold 39 samples to fit, fewer than the 100" in capsys.readouterr().err


def test_hysteresis_from_records_that_never_charge_is_left_at_zero(files, tmp_path, capsys):
    out = identify(files, ["hot"], [], tmp_path, "--hysteresis")
    assert "the half-gap is not identifiable: it is left at 0" in capsys.readouterr().err
    assert CellProfile.load(out).hysteresis_v == 0.0


def test_a_large_cell_is_fitted_with_bounds_of_its_size(tmp_path):
    """The 2 Ah file as a 200 Ah cell (100 times the current, the same voltages): the same fit, with
    resistances a hundredth (the bounds go as one over the capacity; a fixed 1 mOhm floor held
    R0 there)."""
    small, large = tmp_path / "small.yaml", tmp_path / "large.yaml"
    src = _variant(tmp_path, "cell", current_a=lambda c: c["current_a"])
    big = _variant(tmp_path, "big", current_a=lambda c: 100.0 * c["current_a"])
    assert main(["identify", "--train", str(src), "--capacity-ah", "2", "-o", str(small)]) == 0
    assert main(["identify", "--train", str(big), "--capacity-ah", "200", "-o", str(large)]) == 0
    a, b = CellProfile.load(small), CellProfile.load(large)
    assert b.r0_ohm == pytest.approx(a.r0_ohm / 100.0, rel=0.02) and b.r0_ohm < 1e-3
    assert b.r1_ohm == pytest.approx(a.r1_ohm / 100.0, rel=0.02)


def test_a_file_logged_more_slowly_than_the_clip_is_warned_about(tmp_path, capsys):
    # one row every 61 s, at a 61st of the current: the same charge per row, 1/61 of it clipped
    src = _variant(
        tmp_path, "slow", time_s=lambda c: 61.0 * c["time_s"], current_a=lambda c: c["current_a"] / 61.0
    )
    assert main(["identify", "--train", str(src), "--capacity-ah", "2", "-o", str(tmp_path / "c.yaml")]) == 0
    err = capsys.readouterr().err
    assert (
        "gap(s) longer than 60 s in 1 file(s) (" in err
        and "the charge beyond that in each is not counted" in err
    )


def test_a_poor_validation_fit_is_named_for_what_it_is(tmp_path, capsys):
    worse = error_warnings(VoltageFitTable([], [], FitRow("all records", 0.020, 0.045)))
    assert any("45.0 mV against 20.0 mV on training: the profile does not carry over" in w for w in worse)
    both = error_warnings(VoltageFitTable([], [], FitRow("all records", 0.060, 0.045)))
    assert any(
        "45.0 mV against 60.0 mV on training: the profile fits the validation files no better" in w
        for w in both
    )
    src = _variant(tmp_path, "notemp", temperature_c=lambda c: np.full(len(c["temperature_c"]), np.nan))
    assert main(["identify", "--train", str(src), "-o", str(tmp_path / "c.yaml")]) == 2
    assert "temperature_c is empty in every row" in capsys.readouterr().err


def test_the_temperature_coefficient_needs_a_spread_of_temperatures(files):
    """One ambient (the cell heats by a few degrees under load) measures no k_T; two do."""
    one = identify_profile(records(files["hot"]), 2.0)
    assert not one.fitted_temp_coeff and one.profile.temp_coeff_v_per_c == 0.0
    assert identify_profile(records(files["hot"]) + records(files["cold"]), 2.0).fitted_temp_coeff


def test_auto_capacity_with_a_soh_column_is_the_capacity_its_values_are_fractions_of(tmp_path, capsys):
    """Records an aged cell delivered, with their SOH given (as a NASA export gives it): auto takes
    the capacity those SOHs refer to, not what the first record delivers."""
    cols = cycle_columns(25.0, 2, 1, soh=0.8)
    cols["soh"] = np.full(len(cols["time_s"]), 0.8)
    src = tmp_path / "aged.csv"
    src.write_text(
        "\n".join(
            [",".join(cols), *(",".join(f"{v:.9g}" for v in row) for row in zip(*cols.values(), strict=True))]
        )
        + "\n"
    )
    out = tmp_path / "c.yaml"
    assert main(["identify", "--train", str(src), "--capacity-ah", "auto", "-o", str(out)]) == 0
    assert "whose soh the files give" in capsys.readouterr().err
    delivered = measure_capacity(records(src, 2.0)).capacity_ah
    assert CellProfile.load(out).capacity_ah == pytest.approx(delivered, rel=1e-6)
    assert delivered == pytest.approx(1.92, abs=0.05)  # 0.8 of it delivered, over SOH 0.8


def test_the_checks_read_past_empty_reference_rows(tmp_path, capsys):
    """Empty soc_true fields (a logger's gap) are skipped by the checks, as by the fit; a record
    with none at all is refused by name."""
    gappy = _variant(
        tmp_path,
        "gappy",
        soc_true=lambda c: np.where(np.arange(len(c["soc_true"])) % 7 == 0, np.nan, c["soc_true"]),
    )
    assert main(["identify", "--train", str(gappy), "-o", str(tmp_path / "c.yaml")]) == 0
    empty = _variant(tmp_path, "empty", soc_true=lambda c: np.full(len(c["soc_true"]), np.nan))
    assert main(["identify", "--train", str(empty), "-o", str(tmp_path / "c.yaml")]) == 2
    assert "record empty_c1: soc_true is empty in every row" in capsys.readouterr().err


def test_auto_capacity_is_refused_over_gaps_whose_charge_is_not_counted(tmp_path, capsys):
    src = _variant(
        tmp_path, "slow", time_s=lambda c: 61.0 * c["time_s"], current_a=lambda c: c["current_a"] / 61.0
    )
    assert (
        main(["identify", "--train", str(src), "--capacity-ah", "auto", "-o", str(tmp_path / "c.yaml")]) == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gap(s) longer than 60 s in" in err and "would come out short" in err


def test_a_capacity_far_too_large_is_told_by_the_ocv_slope_it_makes(files, tmp_path, capsys):
    """Counted against 10 times the cell's capacity, the records move the reference SOC a tenth
    as far, and the fitted OCV falls ten times too steeply over it: a warning says so, with the
    charge the records delivered."""
    import csv

    with open(files["hot"], newline="") as fh:
        rows = list(csv.reader(fh))
    drop = rows[0].index("soc_true")
    bare = tmp_path / "bare.csv"
    with open(bare, "w", newline="") as fh:
        csv.writer(fh).writerows([[c for j, c in enumerate(r) if j != drop] for r in rows])
    out = str(tmp_path / "cell.yaml")
    args = ["identify", "--train", str(bare), "--reference-soc0", "1", "-o", out, "--activation-k", "0"]
    assert main([*args, "--capacity-ah", "20"]) == 0
    err = capsys.readouterr().err
    assert "capacity_ah 20 Ah is likely too large for this cell" in err and "it delivered about 1." in err
    assert main([*args, "--capacity-ah", "2"]) == 0
    assert "likely too large" not in capsys.readouterr().err
