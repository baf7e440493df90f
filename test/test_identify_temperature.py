"""``dosoc identify --by-temperature``: temperature tables from records at several temperatures."""

from __future__ import annotations

import numpy as np
import pytest
from tiny_cells import write_cycles

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data import synthetic
from dosoc_ros.data.csv_table import read_table, split_records
from dosoc_ros.data.records import Record
from dosoc_ros.training.fit_quality import table_bound_warnings
from dosoc_ros.training.identify import DEFAULT_TAUS_S, resistance_bounds_ohm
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


def hppc_records(ambients_c=(25.0, 0.0)) -> list:
    """HPPC-like tests of the synthetic cell: 60 s pulses of 2C, each followed by 600 s of rest."""
    cell = synthetic.reference_profile()
    one = np.r_[np.full(60, 4.0), np.zeros(600)]
    current = np.r_[np.zeros(600), np.tile(one, 20)]
    truth = synthetic.simulate(
        cell,
        np.tile(current, (len(ambients_c), 1)),
        np.ones(len(ambients_c)),
        np.ones(len(ambients_c)),
        np.array(ambients_c),
    )
    time_s = np.arange(len(current), dtype=float)
    return [
        Record(
            f"hppc_{t:g}",
            time_s,
            current,
            truth["voltage_v"][k],
            truth["temperature_c"][k],
            soc_true=truth["soc"][k],
        )
        for k, t in enumerate(ambients_c)
    ]


def test_pulse_tests_alone_give_the_rests_tables(tmp_path):
    """A pulse test is mostly rest (9 % of it loaded here): its pulses still fit the resistances."""
    result = identify_from_rests(hppc_records(), 2.0, min_rest_s=300.0)
    truth = synthetic.reference_profile()
    for k, t in enumerate(result.profile.table_temperature_c):
        assert result.profile.r0_ohm_at_t[k] == pytest.approx(float(truth.effective(t, 1.0).r0_ohm), rel=0.25)


def test_a_table_row_at_a_bound_is_warned_about():
    profile = identify_from_rests(hppc_records(), 2.0, min_rest_s=300.0).profile
    low, _ = resistance_bounds_ohm(2.0)
    at_bound = profile.replace(r0_ohm_at_t=(low, *profile.r0_ohm_at_t[1:]))
    lines = table_bound_warnings(at_bound, DEFAULT_TAUS_S)
    t = at_bound.table_temperature_c[0]
    assert len(lines) == 1 and lines[0].startswith(f"at {t:g} degC: R0 = 1 mOhm is at a bound of its search")
    assert table_bound_warnings(profile, DEFAULT_TAUS_S) == []
