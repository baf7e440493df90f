"""`dosoc benchmark synthetic|nasa --quick` writes every table, figure and JSON field.

The parameters come from a temporary params folder built here with the project's own tools:
a Q/R file from ``optimise_qr`` (a few epochs) and real TorchScript residual models from
``train_residual`` (a tiny network, one epoch), so the DO-EKFRes column runs through the same
loading and pipeline code as the shipped files. One NASA fold is left without a profile and Q/R
file so the benchmark's own fitting path runs too.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from dosoc_ros.cli import main
from dosoc_ros.data import nasa, synthetic
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation.benchmark_synthetic import SyntheticSettings, run_synthetic
from dosoc_ros.evaluation.report import synthetic_markdown
from dosoc_ros.paths import params_dir
from dosoc_ros.training.optimise_qr import AdamSettings, optimise_qr

residual_training = pytest.importorskip("dosoc_ros.training.train_residual")
from dosoc_ros.estimation.residual import save_residual  # noqa: E402
from dosoc_ros.training.residual_settings import ResidualSettings  # noqa: E402

TINY = ResidualSettings(
    window=10, hidden=4, layers=1, head=(8,), max_epochs=1, stride=20, val_stride=20, batch_size=256
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _tiny_residual(path: Path, profile, config, train, val) -> None:
    result = residual_training.train_residual(profile, config, train, val, TINY)
    save_residual(path, result.net, {**result.summary(TINY), "qr_theta": config.noise.theta.tolist()})


@pytest.fixture(scope="module")
def params(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("params")
    split = synthetic.make_split(n_scenarios=SyntheticSettings.quick_run().n_scenarios)
    profile = synthetic.estimator_profile()
    profile.save(root / "synthetic" / "cell.yaml")
    fit = optimise_qr(profile, split.train, split.internal_val, settings=AdamSettings(max_epochs=2))
    config = FilterConfig(NoiseModel(fit.theta))
    config.save(root / "synthetic" / "qr.yaml", provenance={"seconds": round(fit.seconds, 2)})
    _tiny_residual(root / "synthetic" / "residual.pt", profile, config, split.train, split.internal_val)
    shipped_cell = params_dir() / "nasa" / "cell.yaml"
    shipped_qr = params_dir() / "nasa" / "qr.yaml"
    nasa_profile = type(profile).load(shipped_cell)
    nasa_config = FilterConfig.load(shipped_qr)
    for cell in nasa.CELLS:
        folder = root / "nasa" / "folds" / cell
        folder.mkdir(parents=True)
        if cell != "B0018":  # B0018: the benchmark identifies a profile and optimises Q/R itself
            shutil.copy(shipped_cell, folder / "cell.yaml")
            shutil.copy(shipped_qr, folder / "qr.yaml")
        fold = nasa.lobo_fold(cell)
        _tiny_residual(folder / "residual.pt", nasa_profile, nasa_config, fold.fit[::24], fold.val[::24])
    return root


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def _check_figures(out: Path, report: dict, markdown: str, expected: set[str]) -> None:
    assert set(report["figures"]) == expected
    for name in expected:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC), name
        assert 2_000 < len(data) < 200_000, (name, len(data))
        assert f"]({name})" in markdown


def test_quick_synthetic_benchmark_writes_every_table_figure_and_field(params, tmp_path, capsys):
    out = tmp_path / "synthetic"
    assert (
        main(["benchmark", "synthetic", "--quick", "-o", str(out), "--params", str(params), "--quiet"]) == 0
    )
    assert "targets" in capsys.readouterr().out
    report = json.loads((out / "benchmark.json").read_text())
    markdown = (out / "benchmark.md").read_text()
    names = [bm.EKF, bm.DO_EKF, bm.DO_EKFRES, bm.SAGE_HUSA, bm.MI_ELM, bm.COULOMB]
    assert report["benchmark"] == "synthetic" and report["quick"] is True
    assert report["data"]["n_final_val"] == len(report["data"]["evaluated"]) == 6
    for name in names:
        entry = report["methods"][name]
        assert entry["available"], name
        assert len(entry["per_sequence_rmse_pct"]) == 6 and len(entry["per_sequence_mae_pct"]) == 6
        assert _finite(entry["rmse"]["mean_pct"]) and _finite(entry["mae"]["std_pct"])
        assert entry["rmse"]["mean_pct"] >= entry["mae"]["mean_pct"] - 1e-12
    assert report["methods"][bm.DO_EKFRES]["trainable_parameters"] > 3
    assert report["methods"][bm.MI_ELM]["trainable_parameters"] == 200
    assert report["methods"][bm.DO_EKFRES]["source"].endswith("synthetic/residual.pt")  # no warning

    for key, k in (("table1", 3), ("table4", 5)):
        result = report[key]["friedman"]["result"]
        assert len(result["methods"]) == len(result["mean_ranks"]) == k
        assert _finite(result["chi2"]) and 0.0 <= result["p_value"] <= 1.0
        assert 0.0 <= result["kendall_w"] <= 1.0
        assert sum(result["mean_ranks"]) == pytest.approx(k * (k + 1) / 2)
        assert _finite(report[key]["reductions_pct"][bm.DO_EKFRES][bm.EKF])
    for key, ref in (("table5", bm.DO_EKFRES), ("table5_do_ekf", bm.DO_EKF)):
        comparisons = report[key]["comparisons"]
        assert {c["other"] for c in comparisons} == set(names) - {ref, bm.DO_EKFRES}
        for c in comparisons:
            assert c["method"] == ref and c["n_pairs"] == 6
            assert -1.0 <= c["rank_biserial"] <= 1.0 and c["p_value"] <= c["p_holm"] <= 1.0
    for name in names:
        row = report["table6"][name]
        assert row["batched_us_per_sample"] > 0.0
        assert row["trainable_parameters"] is not None
        if name != bm.COULOMB:
            assert row["streaming_us_per_sample"] > 0.0 and row["streaming_ms_per_scenario"] > 0.0
    assert report["methods"][bm.DO_EKF]["offline_seconds"] > 0.0
    assert report["methods"][bm.DO_EKFRES]["offline_seconds"] > 0.0
    assert len(report["targets"]) == 5
    assert {t["status"] for t in report["targets"]} <= {"pass", "fail"}
    assert report["paper"]["methods"][bm.DO_EKFRES]["rmse_pct"] == 0.803
    assert report["provenance"]["git_revision"]

    for heading in ("## Targets", "## Table 1", "## Table 4", "## Table 5:", "## Table 5b", "## Table 6"):
        assert heading in markdown
    for number in (
        "1.569 ± 0.591",
        "0.803 ± 0.394",
        "80.7733",
        "93.515",
        "0.000607",
        "144,578",
        "2461.557",
        "6.52e-08",
    ):
        assert number in markdown, number
    assert "Quick mode" in markdown and "missing" not in markdown
    expected = {"fig8_per_scenario_rmse.png", "fig9_rmse_distribution.png", "fig10_friedman_ranks.png"}
    _check_figures(out, report, markdown, expected | {"soc_traces.png"})


def test_quick_nasa_benchmark_writes_table3_per_fold_sources_and_figures(params, tmp_path):
    out = tmp_path / "nasa"
    assert main(["benchmark", "nasa", "--quick", "-o", str(out), "--params", str(params), "--quiet"]) == 0
    report = json.loads((out / "benchmark.json").read_text())
    markdown = (out / "benchmark.md").read_text()
    methods = [
        bm.EKF,
        bm.DO_EKF,
        bm.DO_EKFRES,
        "Coulomb (previous-cycle capacity)",
        "Coulomb (forecast capacity)",
        "Coulomb (nominal capacity)",
    ]
    methods += [bm.SAGE_HUSA, bm.MI_ELM]
    assert list(report["table3"]["cells"]) == list(nasa.CELLS)
    for cell, rows in report["table3"]["cells"].items():
        assert set(rows) == set(methods), cell
        for row in rows.values():
            assert len(row["per_cycle_rmse_pct"]) == report["folds"][cell]["n_test"]
            assert (
                _finite(row["rmse_mean_pct"])
                and _finite(row["rmse_std_pct"])
                and _finite(row["mae_mean_pct"])
            )
    macro = report["table3"]["macro"]
    assert set(macro) == set(methods)
    for name in methods:
        per_cell = [report["table3"]["cells"][c][name]["rmse_mean_pct"] for c in nasa.CELLS]
        assert macro[name]["rmse_mean_pct"] == pytest.approx(np.mean(per_cell))
    nominal = macro["Coulomb (nominal capacity)"]["rmse_mean_pct"]
    assert nominal > 5.0 * macro["Coulomb (previous-cycle capacity)"]["rmse_mean_pct"]
    for cell, fold in report["folds"].items():
        assert cell not in fold["train_cells"] and len(fold["train_cells"]) == 3
        assert len(fold["test_cycles"]) == fold["n_test"]
        assert all(name.startswith(cell) for name in fold["test_cycles"])  # only the held-out cell is tested
        source = fold["methods"][bm.DO_EKFRES]["source"]
        assert f"folds/{cell}/residual.pt" in source
        # B0018's model learnt the shipped DO-EKF, not the one the benchmark fits there: flagged.
        assert ("WARNING: trained on the DO-EKF" in source) == (cell == "B0018")
    assert "identified by the benchmark" in report["folds"]["B0018"]["cell_profile"]
    assert "optimised by the benchmark" in report["folds"]["B0018"]["qr"]
    assert report["folds"]["B0005"]["qr"].endswith("folds/B0005/qr.yaml")
    stats = report["cycle_statistics"]
    assert stats["friedman"]["result"]["n_blocks"] == stats["n_cycles"]
    assert (
        stats["pairwise"]["reference"] == bm.DO_EKFRES
        and len(stats["pairwise"]["comparisons"]) == len(methods) - 1
    )
    assert {t["status"] for t in report["targets"]} <= {"pass", "fail"} and len(report["targets"]) == 3
    for number in ("21.645 ± 2.386", "22.727 ± 2.854", "11.534 ± 2.326", "0.399", "13.24"):
        assert number in markdown, number
    assert "## Table 3" in markdown and "## Per-fold parameters" in markdown
    expected = {"nasa_per_battery_rmse.png", "nasa_per_cycle_rmse.png", "nasa_traces.png"}
    _check_figures(out, report, markdown, expected)


def test_a_missing_residual_model_is_reported_missing_not_invented(params, tmp_path):
    bare = tmp_path / "params"
    shutil.copytree(params / "synthetic", bare / "synthetic")
    (bare / "synthetic" / "residual.pt").unlink()
    settings = SyntheticSettings(
        n_scenarios=15, qr_epochs=1, timing_repeats=1, stream_records=1, stream_samples=20
    )
    run = run_synthetic(bare, settings, quiet=True)
    report = run.report
    entry = report["methods"][bm.DO_EKFRES]
    assert entry["available"] is False and "not trained yet" in entry["source"]
    assert "rmse" not in entry and bm.DO_EKFRES not in run.evaluations[0][2].rmse
    assert report["table5"]["comparisons"] == [] and "missing" in report["table5"]["reason"]
    assert report["table1"]["friedman"]["result"] is None
    assert report["table4"]["friedman"]["missing"] == [bm.DO_EKFRES]
    assert list(report["table4"]["friedman"]["result"]["methods"]) == [
        bm.EKF,
        bm.DO_EKF,
        bm.MI_ELM,
        bm.SAGE_HUSA,
    ]
    assert {t["status"] for t in report["targets"]} == {"missing"}
    assert report["table6"][bm.DO_EKFRES] == {"available": False, "trainable_parameters": None}
    markdown = synthetic_markdown({**report, "figures": []}, [])
    assert "| DO-EKFRes | missing (no residual model at" in markdown
    assert "Not computed: DO-EKFRes is missing." in markdown


def test_a_broken_parameter_file_stops_the_benchmark_with_a_clear_error(params, tmp_path, capsys):
    bad = tmp_path / "params"
    shutil.copytree(params / "synthetic", bad / "synthetic")
    model = bad / "synthetic" / "residual.pt"
    model.write_bytes(model.read_bytes()[:1000])
    out = tmp_path / "out"
    assert main(["benchmark", "synthetic", "--quick", "-o", str(out), "--params", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "dosoc benchmark: error:" in err and "residual.pt" in err
    assert not (out / "benchmark.json").exists()
    (bad / "synthetic" / "residual.pt").unlink()
    (bad / "synthetic" / "qr.yaml").write_text("theta: [1, 2]\n")
    assert main(["benchmark", "synthetic", "--quick", "-o", str(out), "--params", str(bad), "--quiet"]) == 2
    assert "qr.yaml" in capsys.readouterr().err


def test_a_residual_model_of_another_filter_is_flagged(params):
    config = FilterConfig.load(params / "synthetic" / "qr.yaml")
    pipeline_of = lambda res: None  # noqa: E731  (only the method's source is checked)
    same = bm.load_residual_method(params / "synthetic" / "residual.pt", config, pipeline_of)
    assert "WARNING" not in same.source and same.trainable_parameters > 3
    other = FilterConfig(NoiseModel(config.noise.theta + 1.0))
    flagged = bm.load_residual_method(params / "synthetic" / "residual.pt", other, pipeline_of)
    assert "WARNING: trained on the DO-EKF with theta" in flagged.source
