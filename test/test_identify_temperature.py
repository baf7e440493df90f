"""``dosoc identify --by-temperature``: temperature tables from records at several temperatures."""

from __future__ import annotations

import numpy as np
import pytest
from tiny_cells import write_cycles

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data import synthetic
from dosoc_ros.data.csv_table import read_table, split_records
from dosoc_ros.training.identify_rests import identify_from_rests


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("cells")
    return {
        "hot": write_cycles(root / "hot.csv", 25.0, cycles=2, seed=1),
        "cold": write_cycles(root / "cold.csv.gz", 0.0, cycles=2, seed=2),
        "val": write_cycles(root / "val.csv", 10.0, seed=3),
    }


def records(*paths):
    return [r for p in paths for r in split_records(read_table(p), 2.0).records]


def test_drive_tables_follow_the_cell_across_temperature(files, tmp_path, capsys):
    out = tmp_path / "cell.yaml"
    args = ["identify", "--train", str(files["hot"]), str(files["cold"]), "--val", str(files["val"])]
    assert main([*args, "--by-temperature", "drive", "-o", str(out)]) == 0
    profile = CellProfile.load(out)
    assert len(profile.table_temperature_c) == 2
    cold, hot = profile.r0_ohm_at_t
    truth = synthetic.reference_profile()
    true_cold = float(truth.effective(profile.table_temperature_c[0], 1.0).r0_ohm)
    assert cold > hot and cold == pytest.approx(true_cold, rel=0.25)
    temps = np.concatenate([r.temperature_c for r in records(files["hot"], files["cold"])])
    assert profile.fit_temperature_c == (round(temps.min(), 2), round(temps.max(), 2))  # the samples' span
    text = capsys.readouterr().out
    assert "degC: R0" in text and "val.csv" in text
    assert "Validation voltage RMSE" in out.read_text()


def test_one_temperature_only_is_refused_in_one_line(files, tmp_path, capsys):
    args = [
        "identify",
        "--train",
        str(files["hot"]),
        "--by-temperature",
        "drive",
        "-o",
        str(tmp_path / "c.yaml"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "two or more temperatures" in err[0] and "without tables" in err[0]
    assert not (tmp_path / "c.yaml").exists()


def test_rests_give_the_ocv_surface_and_too_few_rests_are_named(files):
    recs = records(files["hot"], files["cold"])
    result = identify_from_rests(recs, 2.0, min_rest_s=25.0)
    profile = result.profile
    assert len(profile.table_temperature_c) == 2 and all(r.n_rest_points >= 5 for r in result.rows)
    low, high = profile.fit_temperature_c
    assert low <= profile.table_temperature_c[0] and high >= profile.table_temperature_c[-1]
    truth = synthetic.reference_profile()
    soc = np.linspace(0.3, 0.9, 7)
    hot = profile.ocv_surface.value(soc, np.full(7, profile.table_temperature_c[1]))
    np.testing.assert_allclose(hot, truth.ocv.value(soc), atol=0.02)
    with pytest.raises(ValueError, match="HPPC or C/20 test per temperature"):
        identify_from_rests(recs, 2.0)
