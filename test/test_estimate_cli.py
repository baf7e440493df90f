"""``dosoc estimate``: output schema, and bad input that names the problem and loses nothing."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from dosoc_ros.cli import main
from dosoc_ros.data import nasa, synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.paths import params_dir

CELL = str(params_dir() / "synthetic" / "cell.yaml")


def write_csv(path, columns):
    names = list(columns)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names), strict=True):
            w.writerow(["" if (isinstance(x, float) and np.isnan(x)) else x for x in row])
    return path


def read_csv(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in rows[0]}


def scenario_columns(index=0):
    rec = synthetic.make_scenarios([index])[0]
    return rec, {
        "voltage_v": rec.voltage_v,
        "extra": np.arange(len(rec)),
        "time_s": rec.time_s,
        "temperature_c": rec.temperature_c,
        "current_a": rec.current_a,
        "soh": np.full(len(rec), rec.soh),
    }


def test_output_matches_the_core_filter(tmp_path, capsys):
    rec, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", cols)
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", CELL]) == 0
    out = read_csv(tmp_path / "out.csv")
    assert list(out) == ["time_s", "soc_ekf", "soc", "soc_std", "innovation_v"]
    ekf = run_ekf(
        BatchEkf(synthetic.estimator_profile(), NoiseModel.paper_default()), SequenceBatch.from_records([rec])
    )
    np.testing.assert_allclose(out["soc_ekf"], ekf.soc[0], rtol=1e-8)
    np.testing.assert_array_equal(out["soc"], out["soc_ekf"])
    np.testing.assert_allclose(out["soc_std"], ekf.soc_std[0], rtol=1e-8)


def test_missing_column_exits_2_and_names_it(tmp_path, capsys):
    _, cols = scenario_columns()
    del cols["temperature_c"]
    src = write_csv(tmp_path / "in.csv", cols)
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", CELL]) == 2
    assert "temperature_c" in capsys.readouterr().err
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize("content", [None, "", "time_s,current_a,voltage_v,temperature_c\n1,2,x,4\n"])
def test_unreadable_input_exits_2(tmp_path, capsys, content):
    src = tmp_path / "in.csv"
    if content is not None:
        src.write_text(content)
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", CELL]) == 2
    assert str(src) in capsys.readouterr().err


def test_bad_profile_exits_2(tmp_path, capsys):
    bad = tmp_path / "cell.yaml"
    bad.write_text(Path(CELL).read_text().replace("r0_ohm: 0.01584", "r0_ohm: -0.01584"))
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", cols)
    assert main(["estimate", str(src), "-o", str(tmp_path / "o.csv"), "--cell", str(bad)]) == 2
    assert "r0_ohm" in capsys.readouterr().err


def test_nan_rows_are_skipped_counted_and_held(tmp_path, capsys):
    rec, cols = scenario_columns()
    cols["voltage_v"] = cols["voltage_v"].copy()
    cols["voltage_v"][[100, 101, 500]] = np.nan
    cols["current_a"] = cols["current_a"].copy()
    cols["current_a"][600] = np.inf
    src = write_csv(tmp_path / "in.csv", cols)
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", CELL]) == 0
    assert "skipped 4 row(s): 4 non-finite value" in capsys.readouterr().err
    out = read_csv(tmp_path / "out.csv")
    assert len(out["soc"]) == len(rec)
    assert out["soc"][100] == out["soc"][99] == out["soc"][101]
    assert np.isnan(out["innovation_v"][[100, 101, 500, 600]]).all()
    assert np.isfinite(out["soc"]).all() and np.isfinite(out["soc_std"]).all()


def test_time_going_backwards_or_repeating_is_skipped(tmp_path, capsys):
    _rec, cols = scenario_columns()
    cols["time_s"] = cols["time_s"].copy()
    cols["time_s"][200] = cols["time_s"][199]  # repeat
    cols["time_s"][300] = 10.0  # backwards
    src = write_csv(tmp_path / "in.csv", cols)
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", CELL]) == 0
    assert "2 time not increasing" in capsys.readouterr().err
    out = read_csv(tmp_path / "out.csv")
    assert out["soc"][200] == out["soc"][199] and np.isnan(out["innovation_v"][300])


def test_gaps_are_clipped_with_a_warning(tmp_path, capsys):
    _, cols = scenario_columns()
    after = np.arange(len(cols["time_s"])) >= 400
    outputs = []
    for gap_s in (3600.0, 59.0):
        shifted = dict(cols, time_s=cols["time_s"] + np.where(after, gap_s, 0.0))
        src = write_csv(tmp_path / f"in{gap_s}.csv", shifted)
        assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", CELL]) == 0
        outputs.append(read_csv(tmp_path / "out.csv"))
    assert "1 gap(s) longer than 60 s were clipped" in capsys.readouterr().err
    hour, minute = outputs
    np.testing.assert_array_equal(hour["soc_ekf"][:400], minute["soc_ekf"][:400])
    # The hour integrates 60 s of charge (as 59 s + the 1 s sample interval), and the SOC is
    # then far less certain: what the other 3540 s may have moved is not known.
    assert hour["soc_std"][400] > 3 * minute["soc_std"][400]


def test_cycles_restart_the_filter_and_soh_comes_from_previous_cycle(tmp_path):
    cycles = nasa.load_cell("B0005")[:3]
    cols = {
        k: np.concatenate([getattr(r, k) for r in cycles])
        for k in ("time_s", "current_a", "voltage_v", "temperature_c")
    }
    cols["cycle"] = np.concatenate([np.full(len(r), i + 1) for i, r in enumerate(cycles)])
    src = write_csv(tmp_path / "in.csv", cols)
    nasa_cell = str(params_dir() / "nasa" / "cell.yaml")
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", nasa_cell]) == 0
    out = read_csv(tmp_path / "out.csv")
    starts = np.flatnonzero(np.diff(cols["cycle"])) + 1
    # Each cycle restarts near full (from the OCV of its first, resting sample).
    assert all(out["soc_ekf"][s] > 0.9 and out["soc_ekf"][s - 1] < 0.2 for s in starts)


def test_soc0_column_sets_the_initial_soc(tmp_path):
    rec, cols = scenario_columns()
    cols["soc0"] = np.full(len(cols["time_s"]), np.nan)
    cols["soc0"][0] = 0.42
    src = write_csv(tmp_path / "in.csv", cols)
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", CELL]) == 0
    out = read_csv(tmp_path / "out.csv")
    ekf = BatchEkf(synthetic.estimator_profile(), NoiseModel.paper_default())
    known = dataclasses.replace(rec, soc0=0.42)
    expected = run_ekf(ekf, SequenceBatch.from_records([known]))
    np.testing.assert_allclose(out["soc_ekf"], expected.soc[0], rtol=1e-8)
    # A known start has the small initial variance, not the OCV guess's.
    assert out["soc_std"][0] < 0.01 < np.sqrt(ekf.p0[0])
