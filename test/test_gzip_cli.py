"""Every command that reads measurement CSVs takes them gzip-compressed, and says what a file is not."""

from __future__ import annotations

import gzip
import shutil

import pytest

from dosoc_ros.cli import main
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.paths import params_dir

CELL = str(params_dir() / "synthetic" / "cell.yaml")


@pytest.fixture(scope="module")
def packed(tmp_path_factory):
    """Training (a folder of .csv.gz) and validation (.csv.gz) files of synthetic scenarios."""
    root = tmp_path_factory.mktemp("gz")
    (root / "train").mkdir()
    for name, scenarios in (("train/a.csv", "0-1"), ("train/b.csv", "2"), ("val.csv", "3")):
        assert main(["data", "synthetic", "--scenarios", scenarios, "-o", str(root / name)]) == 0
        with open(root / name, "rb") as src, gzip.open(root / f"{name}.gz", "wb") as dst:
            shutil.copyfileobj(src, dst)
        (root / name).unlink()
    return root


def test_estimate_reads_a_gzip_file(packed, tmp_path, capsys):
    out = tmp_path / "est.csv"
    assert main(["estimate", str(packed / "val.csv.gz"), "-o", str(out), "--cell", CELL]) == 0
    assert "900 rows, 1 record(s)" in capsys.readouterr().out
    assert len(out.read_text().splitlines()) == 901


def test_identify_and_train_read_gzip_files_and_folders(packed, tmp_path, capsys):
    data = ["--train", str(packed / "train"), "--val", str(packed / "val.csv.gz")]
    assert main(["identify", *data, "-o", str(tmp_path / "cell.yaml")]) == 0
    assert "over 3 records" in capsys.readouterr().out
    assert (
        main(
            [
                "train",
                "qr",
                *data,
                "--cell",
                CELL,
                "--epochs",
                "1",
                "-o",
                str(tmp_path / "qr.yaml"),
                "--quiet",
            ]
        )
        == 0
    )
    assert "val RMSE" in capsys.readouterr().out
    qr = FilterConfig().save(tmp_path / "theta0.yaml")
    args = ["train", "residual", *data, "--cell", CELL, "--qr", str(qr), "-o", str(tmp_path / "m.pt")]
    assert main([*args, "--epochs", "1", "--stride", "40", "--max-val-p", "1", "--quiet"]) == 0
    assert "val SOC RMSE DO-EKF" in capsys.readouterr().out


def test_a_binary_file_is_refused_in_one_line_that_says_what_it_is_not(tmp_path, capsys):
    bad = tmp_path / "data.csv"
    bad.write_bytes(b"PK\x03\x04" + bytes(range(128, 256)))
    assert main(["estimate", str(bad), "-o", str(tmp_path / "o.csv"), "--cell", CELL]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err
    assert "neither CSV text (UTF-8) nor gzip-compressed CSV; it looks like a zip archive" in err
