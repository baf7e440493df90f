"""``dosoc identify`` on tiny files of the synthetic cell: the fit it reports per file and
temperature (validation files included), its warnings, and what it says about the capacity."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tiny_cells import write_cycles

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data.csv_table import read_table, split_records
from dosoc_ros.training.capacity_check import measure_capacity
from dosoc_ros.training.fit_quality import FitRow, VoltageFitTable, fit_warnings, voltage_fit_table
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
    identify(files, ["hot", "cold"], [], tmp_path)
    err = capsys.readouterr().err
    assert "temperature coefficient +2.5" in err and "more temperatures" in err
    assert "no --val files" in err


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
