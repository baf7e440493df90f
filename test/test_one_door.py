"""One door: ``dosoc estimate`` on ``dosoc data nasa``'s export gives ``dosoc benchmark nasa``'s figures.

A few cycles of one NASA cell are exported and estimated with the LOBO fold that never saw
that cell (``params/nasa/folds/<CELL>/``), and compared with the pipeline the benchmark
builds for that fold, run on the records it evaluates. The export carries every field of
those records: samples, reference SOC, known start, the SOH (the dataset's measured capacity
of the previous cycle; empty on the first, so the profile's SOH prior applies) and, through
absolute time, the rest before each cycle that the SOH forecast uses.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data import nasa
from dosoc_ros.data.csv_table import read_table, split_records
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.paths import params_dir

CELL = "B0006"
N_CYCLES = 4
FOLD = params_dir() / "nasa" / "folds" / CELL
#: Per-cycle RMSE agreement: the export writes soc_true to nine digits.
RMSE_ATOL = 1e-8


@pytest.fixture(scope="module")
def benchmark_records() -> list[Record]:
    """The first cycles of the held-out cell, as the benchmark's fold holds them."""
    return nasa.lobo_fold(CELL).test[:N_CYCLES]


@pytest.fixture(scope="module")
def pipeline() -> Pipeline:
    """The DO-EKF of the fold, built as ``dosoc benchmark nasa`` builds it."""
    return Pipeline(CellProfile.load(FOLD / "cell.yaml"), FilterConfig.load(FOLD / "qr.yaml"))


@pytest.fixture(scope="module")
def export(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("one_door") / f"{CELL}.csv"
    assert main(["data", "nasa", "--cell", CELL, "--cycles", f"1-{N_CYCLES}", "-o", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def cli_rmse(export) -> np.ndarray:
    """Per-cycle RMSE of ``dosoc estimate``'s SOC against the export's ``soc_true``."""
    out = export.with_name("soc.csv")
    args = [
        "estimate",
        str(export),
        "-o",
        str(out),
        "--cell",
        str(FOLD / "cell.yaml"),
        "--qr",
        str(FOLD / "qr.yaml"),
    ]
    assert main(args) == 0
    truth, soc = _column(export, "soc_true"), _column(out, "soc")
    cycle = _column(export, "cycle")
    return np.array([np.sqrt(np.mean((soc - truth)[cycle == c] ** 2)) for c in range(1, N_CYCLES + 1)])


def _column(path: Path, name: str) -> np.ndarray:
    with path.open(encoding="utf-8") as handle:
        return np.array([float(row[name]) for row in csv.DictReader(handle)])


def _offline_rmse(pipeline: Pipeline, records: list[Record]) -> np.ndarray:
    batch = SequenceBatch.from_records(records)
    return metrics.per_sequence(batch, pipeline.run(batch).soc)


def test_export_reads_back_as_the_benchmark_records(export, benchmark_records, pipeline):
    """Samples, reference, known start, rest and first-record flag all come through the CSV."""
    recs = split_records(read_table(export), pipeline.profile.capacity_ah)
    assert recs.screen.n_rejected == 0 and recs.gaps_clipped == 0
    for got, want in zip(recs.records, benchmark_records, strict=True):
        assert len(got) == len(want)
        np.testing.assert_allclose(np.diff(got.time_s), np.diff(want.time_s), atol=1e-6)
        np.testing.assert_allclose(got.time_s - got.time_s[0], want.time_s, atol=1e-6)
        for key in ("current_a", "voltage_v", "temperature_c"):
            np.testing.assert_array_equal(getattr(got, key), getattr(want, key))
        np.testing.assert_allclose(got.soc_true, want.soc_true, atol=1e-9)
        assert got.soc0 == want.soc0 == nasa.FULL_SOC
        assert got.soh_measured == want.soh_measured
        if want.rest_before_s is None:
            assert got.rest_before_s is None
        else:
            assert got.rest_before_s == pytest.approx(want.rest_before_s, abs=1e-5)


def test_estimate_equals_the_benchmark_on_a_cells_first_cycle(cli_rmse, benchmark_records, pipeline):
    assert cli_rmse[0] == pytest.approx(_offline_rmse(pipeline, benchmark_records)[0], abs=RMSE_ATOL)


def test_estimate_equals_the_benchmark_on_every_cycle(cli_rmse, benchmark_records, pipeline):
    np.testing.assert_allclose(cli_rmse, _offline_rmse(pipeline, benchmark_records), rtol=0, atol=RMSE_ATOL)
