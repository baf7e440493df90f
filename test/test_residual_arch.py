"""The residual-network comparison: its parameter trees, the int8 BiLSTM, and its report."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.residual import (
    ResidualModel,
    ResidualNet,
    bfloat16_lstm,
    eager_bilstm,
    fit_scaling,
    load_residual,
    save_residual,
)
from dosoc_ros.estimation.residual_streaming import StreamingResidualModel, streaming_net
from dosoc_ros.evaluation import residual_arch as arch
from dosoc_ros.evaluation.residual_int8 import int8_model, write_int8


@pytest.fixture(scope="module")
def features():
    batch = SequenceBatch.from_records(synthetic.make_scenarios([0, 1]))
    return Pipeline(synthetic.estimator_profile(), FilterConfig()).run(batch).features


@pytest.fixture(scope="module")
def params(tmp_path_factory, features):
    """A parameter tree with a BiLSTM in two folders and a GRU beside the first only."""
    root = tmp_path_factory.mktemp("params")
    torch.manual_seed(0)
    bilstm = ResidualNet(*fit_scaling(features), 50, 0.03, 8, 2, (16, 8)).eval()
    gru = streaming_net("gru", *fit_scaling(features), 50, 0.03, 8, 1, (8,)).eval()
    for folder in ("synthetic", "nasa/folds/B0005"):
        (root / folder).mkdir(parents=True)
        save_residual(root / folder / "residual.pt", bilstm)
        (root / folder / "cell.yaml").write_text("name: x\n")
    save_residual(root / "synthetic" / arch.STREAMING_FILE, gru)
    (root / "panasonic_18650pf").mkdir()  # shipped a GRU, the BiLSTM beside it
    save_residual(root / "panasonic_18650pf" / "residual.pt", gru)
    save_residual(root / "panasonic_18650pf" / arch.BILSTM_FILE, bilstm)
    return root


def test_the_int8_bilstm_keeps_the_weights_and_corrects_within_a_small_fraction(tmp_path, params, features):
    model = load_residual(params / "synthetic" / "residual.pt")
    windows = np.stack([features[0, e - 49 : e + 1] for e in range(49, 900, 17)])
    eager = ResidualModel(eager_bilstm(model), model.metadata)
    np.testing.assert_array_equal(eager.correct(windows), model.correct(windows))
    fp32 = model.correct(windows)
    for int8 in (
        int8_model(params / "synthetic" / "residual.pt"),
        load_residual(write_int8(model.path, tmp_path / "q.pt")),
    ):
        assert isinstance(int8, ResidualModel)
        np.testing.assert_allclose(int8.correct(windows), fp32, atol=1e-3)
        assert not np.array_equal(int8.correct(windows), fp32)  # really quantized
    assert "int8" in load_residual(tmp_path / "q.pt").metadata["training"]["quantization"]


def test_each_variant_tree_differs_only_in_its_residual_files(tmp_path, params):
    int8 = arch.variant_tree(params, tmp_path, arch.INT8)
    assert (int8 / "synthetic" / "cell.yaml").read_text() == "name: x\n"
    assert "quantization" in load_residual(int8 / "nasa/folds/B0005/residual.pt").metadata["training"]
    gru = arch.variant_tree(params, tmp_path, arch.GRU)
    assert isinstance(load_residual(gru / "synthetic" / "residual.pt"), StreamingResidualModel)
    assert not (gru / "nasa/folds/B0005/residual.pt").exists()  # no GRU there: DO-EKFRes missing
    same = arch.variant_tree(params, tmp_path, arch.BILSTM)
    assert (same / "synthetic" / "residual.pt").read_bytes() == (
        params / "synthetic" / "residual.pt"
    ).read_bytes()


def _synthetic_row(rmse, available=True):
    row = {"available": available, "do_ekf_rmse_pct": 0.9}
    if available:
        row |= {"rmse_pct": rmse, "rmse_std_pct": 0.2, "mae_pct": 0.3, "reduction_vs_do_ekf_pct": 50.0}
        row |= {"p_holm_vs_do_ekf": 1e-5, "batched_us_per_sample": 80.0, "streaming_us_per_sample": 900.0}
        row |= {"trainable_parameters": 100, "source": "x"}
    return row


def test_the_report_gives_each_variant_beside_the_bilstm():
    nasa = {
        "do_ekfres_rmse_pct": {"B0005": 0.2},
        "do_ekf_rmse_pct": {"B0005": 0.25},
        "macro_do_ekfres_rmse_pct": 0.2,
        "macro_do_ekf_rmse_pct": 0.25,
        "sources": {},
    }
    result = {
        "command": "python scripts/compare_residual_arch.py",
        "quick": False,
        "benchmarks": {
            "synthetic": {
                arch.BILSTM: _synthetic_row(0.41),
                arch.INT8: _synthetic_row(0.4105),
                arch.GRU: _synthetic_row(0.43),
            },
            "nasa": {v: nasa for v in arch.VARIANTS},
        },
        "models": {
            arch.GRU: {
                "synthetic": {
                    "file": "params/synthetic/residual_gru.pt",
                    "available": True,
                    "gate_kept": True,
                }
            }
        },
    }
    text = arch.markdown(result)
    assert "| +0.0200 |" in text and "| +0.0005 |" in text and "100 (int8)" in text
    assert "| DO-EKF (no residual) | 0.250 | 0.250 | |" in text and "| -0.0500 |" in text
    assert "full settings" in text and "| yes |" in text


def test_the_bfloat16_lstm_corrects_a_run_within_rounding_of_float32(params, features):
    model = load_residual(params / "synthetic" / "residual.pt")
    mask = np.ones(features.shape[:2], dtype=bool)
    fp32, bf16 = model.correct_run(features, mask), bfloat16_lstm(model).correct_run(features, mask)
    np.testing.assert_allclose(bf16, fp32, atol=5e-4)
    assert not np.array_equal(bf16, fp32) and bfloat16_lstm(model).metadata["lstm_precision"] == "bfloat16"
