"""`dosoc benchmark panasonic --quick`: every table, target, figure and JSON field, from shipped-style
parameter files and from a params folder without them (the benchmark then fits on the fit set)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data import panasonic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation import benchmark_panasonic as pan
from dosoc_ros.evaluation.targets import COULOMB_EKF_START, COULOMB_ORACLE, panasonic_targets

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
QUICK = pan.PanasonicSettings.quick_run()
FIGURES = {
    "panasonic_traces_full.png",
    "panasonic_traces_mid.png",
    "panasonic_rmse_per_temperature.png",
    "panasonic_coverage_nees.png",
}
RUN_METHODS = {bm.DO_EKF, bm.EKF, bm.SAGE_HUSA, COULOMB_ORACLE, COULOMB_EKF_START}


#: A plain 2.9 Ah NCA profile (no temperature dependence), so ``Q_eff`` is the reference's 2.9 Ah.
CELL = CellProfile(
    capacity_ah=panasonic.NOMINAL_CAPACITY_AH,
    r0_ohm=0.04,
    r1_ohm=0.02,
    c1_farad=2000.0,
    temp_coeff_v_per_c=0.0,
    t_ref_c=25.0,
    ocv_soc=tuple(np.linspace(0.0, 1.0, 11)),
    ocv_v=(3.0, 3.35, 3.48, 3.56, 3.62, 3.70, 3.80, 3.90, 3.98, 4.07, 4.18),
    name="test-nca",
)


@pytest.fixture(scope="module")
def params(tmp_path_factory) -> Path:
    """A params folder with a cell profile and Q/R file, as the shipped ones are laid out."""
    root = tmp_path_factory.mktemp("params")
    CELL.save(root / pan.PARAMS_FOLDER / "cell.yaml")
    config = FilterConfig(NoiseModel(np.array([-14.0, -16.0, -7.0])), pan.PANASONIC_SOC_BOUNDS)
    config.save(root / pan.PARAMS_FOLDER / "qr.yaml", provenance={"seconds": 1.5})
    return root


def _run(params: Path, out: Path) -> tuple[dict, str]:
    assert (
        main(["benchmark", "panasonic", "--quick", "-o", str(out), "--params", str(params), "--quiet"]) == 0
    )
    return json.loads((out / "benchmark.json").read_text()), (out / "benchmark.md").read_text()


def test_quick_benchmark_from_parameter_files_writes_every_table_target_and_figure(params, tmp_path, capsys):
    report, markdown = _run(params, tmp_path / "out")
    assert "targets" in capsys.readouterr().out
    assert report["benchmark"] == "panasonic" and report["quick"] is True
    assert report["parameters"]["cell_profile"].endswith("panasonic_18650pf/cell.yaml")
    assert report["parameters"]["qr"].endswith("panasonic_18650pf/qr.yaml")
    assert report["parameters"]["fitted_here"] is False and report["parameters"]["qr_seconds"] == 1.5
    assert report["methods"][bm.DO_EKFRES]["available"] is False
    assert {n for n, m in report["methods"].items() if m["available"]} == RUN_METHODS

    records = report["records"]
    assert len(records) == report["data"]["n_records"] == 2 * len(QUICK.temperatures_c)
    for name, record in records.items():
        assert record["n_samples"] == QUICK.max_samples
        assert record["start"] == ("mid" if name.endswith("_mid") else "full")
        assert set(record["methods"]) == RUN_METHODS
        for scores in record["methods"].values():
            assert set(scores) == set(pan.RECORD_METRICS)
            assert scores["rmse_pct"] >= scores["mae_pct"] > 0.0
            assert scores["max_error_pct"] >= scores["rmse_pct"]
            assert 0.0 <= scores["coverage_2sigma_pct"] <= 100.0 and scores["nees"] >= 0.0
        # The oracle counts the tester's own charge from the reference's start: nearly the reference.
        assert record["methods"][COULOMB_ORACLE]["rmse_pct"] < 0.1
        if record["start"] == "full":
            assert record["soc_true_first"] == pytest.approx(1.0, abs=1e-3)
        else:
            assert record["first_row"] > 0 and record["soc_true_first"] < 0.99

    for start in ("full", "mid"):
        assert set(report["tables"][start]) == {"25", "-20", pan.ALL}
        rows = [r for r in records.values() if r["start"] == start]
        mean = report["tables"][start][pan.ALL][bm.DO_EKF]
        assert mean["n_records"] == len(rows)
        assert mean["rmse_pct"] == pytest.approx(np.mean([r["methods"][bm.DO_EKF]["rmse_pct"] for r in rows]))

    assert report["subject"] == bm.DO_EKF
    assert len(report["targets"]) == 8
    assert {t["status"] for t in report["targets"]} <= {"pass", "fail"}
    assert [p["mae_pct"] for p in report["published"]] == [0.573, 1.10, 2.17]
    for heading in (
        "## Targets",
        "## Summary: DO-EKF per temperature",
        "## Published results on this set",
        "## FULL start",
        "## MID start",
        "## RMSE (%) of every test record",
        "## Parameters",
    ):
        assert heading in markdown, heading
    for number in ("0.573", "1.100", "2.170", "Quick mode", "| DO-EKFRes | no residual model at"):
        assert number in markdown, number
    assert set(report["figures"]) == FIGURES
    for name in FIGURES:
        data = (tmp_path / "out" / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and 2_000 < len(data) < 250_000, name
        assert f"]({name})" in markdown


def test_without_parameter_files_the_benchmark_fits_them_on_the_fit_set_and_says_so(tmp_path, capsys):
    report, markdown = _run(tmp_path / "empty", tmp_path / "out")
    p = report["parameters"]
    assert "identified by the benchmark" in p["cell_profile"] and "not shipped" in p["cell_profile"]
    assert "optimised by the benchmark" in p["qr"] and p["fitted_here"] is True
    assert p["identify_seconds"] > 0.0 and p["qr_seconds"] > 0.0 and p["soc_bounds"] == [0.0, 1.0]
    assert "fitted by this run on the fit set" in markdown
    # The fit used only fit-set files; the test files were only evaluated.
    test_files = set(report["data"]["test_files"])
    assert not test_files & set(report["data"]["fit_files"])
    assert test_files == {f.file for f in panasonic.evaluation_files() if f.is_profile("US06")} & {
        f.file for f in panasonic.evaluation_files() if f.ambient_c in QUICK.temperatures_c
    }


def test_the_oracle_start_is_the_reference_at_the_first_sample():
    record = pan.evaluation_records(QUICK)[-1]  # a mid start: no SOC hint
    batch = SequenceBatch.from_records([record])
    assert np.isnan(batch.known_soc0).all()
    assert pan.oracle_start(batch).known_soc0 == pytest.approx([record.soc_true[0]])


def test_the_q_r_fit_runs_both_starts_and_validates_on_nn_only():
    train, val = pan.qr_split(pan.fit_records(QUICK))
    assert {r.meta["profile"] for r in val} == {pan.VALIDATION_PROFILE}
    assert pan.VALIDATION_PROFILE not in {r.meta["profile"] for r in train}
    for records in (train, val):
        starts = [r.meta["start"] for r in records]
        assert starts.count("full") == starts.count("mid") > 0
        assert all((r.soc0 is None) == (r.meta["start"] == "mid") for r in records)


def _record(start: str, ambient_c: float, rmse: dict[str, float], settle_s: float | None = 10.0) -> dict:
    methods = {
        name: {
            "rmse_pct": value,
            "mae_pct": value / 2,
            "max_error_pct": 2 * value,
            "time_to_2pct_s": settle_s if name == bm.DO_EKF else 0.0,
            "coverage_2sigma_pct": 95.0,
            "nees": 1.0,
        }
        for name, value in rmse.items()
    }
    return {"start": start, "ambient_c": ambient_c, "methods": methods}


def test_targets_judge_means_margins_settling_and_coverage():
    good = {bm.DO_EKF: 0.5, COULOMB_ORACLE: 0.6, COULOMB_EKF_START: 0.9}
    records = {
        "a": _record("full", 25.0, good),
        "b": _record("full", -20.0, good),
        "c": _record("mid", 25.0, {**good, COULOMB_ORACLE: 0.01}),
        "d": _record("mid", -20.0, good),
    }
    report = {"subject": bm.DO_EKF, "records": records}
    assert [t["status"] for t in panasonic_targets(report)] == ["pass"] * 8
    # A MID record that never settles fails the settling target; the oracle beats us on one FULL file.
    records["d"] = _record("mid", -20.0, good, settle_s=None)
    records["b"] = _record("full", -20.0, {**good, COULOMB_ORACLE: 0.4})
    targets = {t["target"]: t for t in panasonic_targets(report)}
    settle = next(t for name, t in targets.items() if "time to within 2 %" in name)
    assert settle["status"] == "fail" and settle["value"] == "never within 2 % on 1 of 2 records"
    oracle = next(t for name, t in targets.items() if "Coulomb (oracle start)" in name)
    assert oracle["status"] == "fail" and oracle["value"].startswith("-0.1")
    # No covariance: the coverage target is missing, not passed.
    for r in records.values():
        r["methods"][bm.DO_EKF]["coverage_2sigma_pct"] = None
    assert panasonic_targets(report)[-1]["status"] == "missing"


def test_mean_rows_leave_undefined_values_undefined():
    rows = [
        {"rmse_pct": 1.0, "mae_pct": 0.5, "max_error_pct": 2.0, "time_to_2pct_s": 5.0},
        {"rmse_pct": 3.0, "mae_pct": 1.5, "max_error_pct": 4.0, "time_to_2pct_s": None},
    ]
    for row in rows:
        row.update(coverage_2sigma_pct=None, nees=None)
    mean = pan.mean_row(rows)
    assert mean["rmse_pct"] == 2.0 and mean["max_error_worst_pct"] == 4.0
    assert mean["time_to_2pct_s"] is None and mean["never_settled"] == 1
    assert mean["coverage_2sigma_pct"] is None and mean["nees"] is None
    assert not math.isnan(mean["mae_pct"])
