"""The benchmarks' coverage and NEES columns: same SOC as before, the estimator's own std, new tables."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation import uncertainty as unc
from dosoc_ros.evaluation.benchmark_synthetic import SyntheticSettings, run_synthetic
from dosoc_ros.evaluation.report import nasa_markdown, synthetic_markdown


@pytest.fixture(scope="module")
def batch() -> SequenceBatch:
    return SequenceBatch.from_records(synthetic.make_split(n_scenarios=15).final_val[:3])


def test_methods_report_the_std_of_the_run_that_was_scored(batch):
    profile = synthetic.estimator_profile()
    config = FilterConfig(NoiseModel(np.array([-10.0, -15.0, -8.0])))
    pipeline = Pipeline(profile, config)
    method = bm.pipeline_method(bm.DO_EKF, pipeline, "test", 3)
    out = pipeline.run(batch)
    np.testing.assert_array_equal(method.run(batch), out.soc)
    np.testing.assert_array_equal(unc.spread(method, batch), out.ekf.soc_std)

    counter = bm.coulomb_method(bm.COULOMB, profile, config, "test")
    expected = estimator.run(make_estimator("coulomb", profile, config), batch).soc_std
    np.testing.assert_array_equal(unc.spread(counter, batch), expected)
    assert np.all(np.diff(expected[:, 1:], axis=1) > 0.0)  # counting only ever grows the variance
    sage = bm.sage_husa_method(profile, FilterConfig())
    assert np.isfinite(unc.spread(sage, batch)).all()


def test_methods_without_a_std_or_without_parameters_are_scored_as_such(batch, tmp_path):
    missing = bm.load_residual_method(tmp_path / "residual.pt", FilterConfig(), lambda res: None)
    assert not missing.available and unc.spread(missing, batch) is None
    profile = synthetic.estimator_profile()
    pipeline = Pipeline(profile, FilterConfig())
    methods = [
        dataclasses.replace(bm.pipeline_method(bm.EKF, pipeline, "plain", 0), soc_std=None),
        bm.pipeline_method(bm.DO_EKF, pipeline, "x", 3),
    ]
    scores = bm.evaluate(methods, batch)
    rows = unc.sequence_scores([*methods, missing], batch, scores)
    assert set(rows) == {bm.EKF, bm.DO_EKF}
    assert np.isnan(rows[bm.EKF]["coverage"]).all() and np.isnan(rows[bm.EKF]["nees"]).all()
    assert np.isfinite(rows[bm.EKF]["max_error"]).all()
    assert ((rows[bm.DO_EKF]["coverage"] >= 0.0) & (rows[bm.DO_EKF]["coverage"] <= 1.0)).all()
    table = unc.uncertainty_table(methods, batch, scores)
    assert table[bm.EKF]["coverage_2sigma_pct"] is None and table[bm.EKF]["nees_mean"] is None
    assert table[bm.DO_EKF]["per_sequence_coverage_pct"] == pytest.approx(100.0 * rows[bm.DO_EKF]["coverage"])


def _scores(coverage: list[float], max_error: list[float]) -> dict[str, np.ndarray]:
    return {
        "coverage": np.array(coverage),
        "nees": np.ones(len(coverage)),
        "max_error": np.array(max_error),
        "time_to_2pct_s": np.zeros(len(coverage)),
    }


def test_grouped_table_averages_batteries_and_keeps_the_worst_error():
    groups = {
        "B1": {"A": _scores([0.9, 1.0], [0.01, 0.03]), "B": _scores([np.nan], [0.02])},
        "B2": {"A": _scores([0.5], [0.05])},
    }
    table = unc.grouped_table(groups)
    assert table["cells"]["B1"]["A"]["coverage_2sigma_pct"] == pytest.approx(95.0)
    assert table["cells"]["B1"]["B"]["coverage_2sigma_pct"] is None
    macro = table["macro"]
    assert set(macro) == {"A"}  # B is not on every battery
    assert macro["A"]["coverage_2sigma_pct"] == pytest.approx((95.0 + 50.0) / 2)
    assert macro["A"]["max_error_pct"] == pytest.approx((2.0 + 5.0) / 2)
    assert macro["A"]["max_error_worst_pct"] == pytest.approx(5.0)
    report = {
        "provenance": {"command": "x", "dosoc_ros_version": "0", "git_revision": "r", "created_utc": "t"},
        "quick": True,
        "targets": [],
        "table3": {"cells": {}, "macro": {}},
        "cycle_statistics": {
            "friedman": {"result": None, "missing": [], "reason": "r"},
            "pairwise": {"reference": bm.DO_EKF, "comparisons": [], "reason": "r"},
        },
        "folds": {},
        "uncertainty": table,
    }
    markdown = nasa_markdown(report, [])
    assert "## Uncertainty: 2σ coverage, NEES and largest error" in markdown


def test_the_synthetic_report_gains_an_uncertainty_table_and_keeps_its_numbers(tmp_path):
    settings = SyntheticSettings(
        n_scenarios=15, qr_epochs=1, timing_repeats=1, stream_records=1, stream_samples=20
    )
    report = run_synthetic(tmp_path / "params", settings, quiet=True).report
    section = report["uncertainty"]
    assert set(section) == {bm.EKF, bm.DO_EKF, bm.SAGE_HUSA, bm.MI_ELM, bm.COULOMB}
    assert section[bm.MI_ELM]["coverage_2sigma_pct"] is None  # no covariance
    for name in (bm.EKF, bm.DO_EKF, bm.SAGE_HUSA, bm.COULOMB):
        row = section[name]
        assert 0.0 <= row["coverage_2sigma_pct"] <= 100.0 and row["nees_mean"] > 0.0
        assert (
            row["max_error_worst_pct"] >= row["max_error_pct"] >= report["methods"][name]["mae"]["mean_pct"]
        )
    markdown = synthetic_markdown({**report, "figures": []}, [])
    table4 = markdown.index("## Table 4")
    assert table4 < markdown.index("## Uncertainty") < markdown.index("## Table 5:")
    assert "| MI-ELM | — | — |" in markdown
