"""The flat-OCV family through the commands a user types: identify --hysteresis, data, estimate."""

from __future__ import annotations

import numpy as np
import pytest
from export_rmse import per_cycle_rmse
from tiny_cells import write_cycles

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.commands.data import write_records
from dosoc_ros.data import flat_ocv
from dosoc_ros.evaluation.benchmark_flat_ocv import evaluate
from dosoc_ros.paths import params_dir

FOLDER = params_dir() / "flat_ocv"


def test_identify_hysteresis_fits_the_half_gap_from_csv_files(tmp_path, capsys):
    train = tmp_path / "train.csv"
    write_records(
        str(train), [flat_ocv.ocv_test(dt_s=60.0), *flat_ocv.drive_records(range(2), seed=5)], [1, 2, 3]
    )
    out = tmp_path / "lfp.yaml"
    assert (
        main(["identify", "--train", str(train), "--hysteresis", "--capacity-ah", "2.5", "-o", str(out)]) == 0
    )
    profile = CellProfile.load(out)
    assert profile.hysteresis_v == pytest.approx(flat_ocv.reference_profile().hysteresis_v, rel=0.25)
    assert "hysteresis half-gap" in capsys.readouterr().out


def test_hysteresis_on_records_that_never_charge_is_warned_about(tmp_path, capsys):
    train = write_cycles(tmp_path / "train.csv", 25.0)
    out = tmp_path / "cell.yaml"
    assert main(["identify", "--train", str(train), "--hysteresis", "-o", str(out)]) == 0
    assert "no training record charges" in capsys.readouterr().err


def test_hysteresis_with_temperature_tables_is_fitted_per_temperature(tmp_path, capsys):
    records = [flat_ocv.ocv_test(dt_s=60.0), *flat_ocv.drive_records([10, 6, 7], seed=5)]
    train = tmp_path / "train.csv"
    write_records(str(train), records, list(range(1, len(records) + 1)))
    out = tmp_path / "lfp.yaml"
    args = [
        "identify",
        "--train",
        str(train),
        "--hysteresis",
        "--capacity-ah",
        "2.5",
        "--by-temperature",
        "drive",
    ]
    assert main([*args, "-o", str(out)]) == 0
    profile = CellProfile.load(out)
    assert profile.has_temperature_tables and len(profile.hysteresis_v_at_t) == len(
        profile.table_temperature_c
    )
    assert np.median(profile.hysteresis_v_at_t) == pytest.approx(
        flat_ocv.reference_profile().hysteresis_v, rel=0.3
    )
    assert "half-gap per temperature" in capsys.readouterr().out
    again = CellProfile.load(out)
    assert again.hysteresis_v_at_t == profile.hysteresis_v_at_t


def test_estimate_on_the_export_equals_the_benchmark_script(tmp_path):
    export, out = tmp_path / "test.csv", tmp_path / "soc.csv"
    assert main(["data", "flat-ocv", "--set", "test", "--start", "mid", "-o", str(export)]) == 0
    cell, qr = FOLDER / "cell.yaml", FOLDER / "qr.yaml"
    assert main(["estimate", str(export), "-o", str(out), "--cell", str(cell), "--qr", str(qr)]) == 0
    cli = per_cycle_rmse(export, out)
    rows = evaluate("mid")["DO-EKF, hysteresis model"]["rmse_pct"]
    np.testing.assert_allclose(100 * np.array(cli), rows, rtol=1e-6, atol=1e-6)
