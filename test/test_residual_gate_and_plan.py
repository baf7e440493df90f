"""The residual network's validation gate with few validation records, and the run-time plan
and automatic strides of ``dosoc train residual``."""

from __future__ import annotations

import argparse
import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from tiny_cells import write_cycles

from dosoc_ros.cli import main
from dosoc_ros.commands.train import residual_settings
from dosoc_ros.data import synthetic
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.residual import load_residual
from dosoc_ros.paths import params_dir
from dosoc_ros.training.residual_settings import (
    MAX_WINDOWS_PER_EPOCH,
    ResidualSettings,
    automatic_stride,
    windows_at_stride_1,
)
from dosoc_ros.training.train_residual import apply_validation_gate, soc_report, train_residual
from dosoc_ros.training.validation_gate import (
    BLOCK_BOOTSTRAP,
    WILCOXON,
    BlockErrors,
    consistency_test_for,
    gate_problem,
)

CELL = str(params_dir() / "synthetic" / "cell.yaml")
TINY = ResidualSettings(window=40, hidden=8, max_epochs=2, stride=40, val_stride=40, batch_size=16)


class Silenceable:
    """Stands for a network in :func:`apply_validation_gate`: records whether it was silenced."""

    silenced = False

    def silence(self) -> None:
        self.silenced = True


def test_few_records_that_can_never_pass_the_wilcoxon_test_are_tested_by_blocks():
    assert gate_problem([900] * 24, 1000, 0.05) is None and consistency_test_for(24) == WILCOXON
    problem = gate_problem([1800, 1800], 1000, 0.05)
    assert "2 record(s) of 3,600 samples hold 2 block(s)" in problem
    assert "needs 10 records (Wilcoxon over records) or 10 blocks" in problem
    assert gate_problem([1800, 1800], 300, 0.05) is None and consistency_test_for(2) == BLOCK_BOOTSTRAP
    assert gate_problem([500], 1000, 1.0) is None  # the consistency test is off


def test_the_block_bootstrap_tells_a_consistent_gain_from_noise():
    rng = np.random.default_rng(0)
    base = [rng.normal(0.0, 0.01, 3000) for _ in range(2)]
    better = BlockErrors.from_errors([0.7 * e for e in base], base, 300)
    assert better.n_blocks == 20 and better.improved() == 20
    assert better.bootstrap_p(np.random.default_rng(1)) < 0.001
    same = BlockErrors.from_errors(base, base, 300)
    assert same.bootstrap_p(np.random.default_rng(1)) == 1.0
    noise = BlockErrors.from_errors([e + rng.normal(0.0, 0.01, 3000) * 0.1 for e in base], base, 300)
    assert noise.bootstrap_p(np.random.default_rng(1)) > 0.05


def test_the_shipped_models_gate_decisions_are_unchanged():
    """Synthetic (24 validation scenarios, docs/training.md) and NASA (94-128 cycles) keep Wilcoxon."""
    recorded = [{"validation_gain": 1 - 0.452 / 1.091, "wilcoxon_p": 1.8e-07, "n_records": 24, "kept": True}]
    for path in [
        params_dir() / "nasa" / "residual.pt",
        *sorted((params_dir() / "nasa" / "folds").glob("*/residual.pt")),
    ]:
        recorded.append(load_residual(path).metadata["training"]["validation_gate"])
    for gate in recorded:
        assert consistency_test_for(gate["n_records"]) == WILCOXON
        report = {
            "do_ekf_rmse": 1.0,
            "do_ekfres_rmse": 1.0 - gate["validation_gain"],
            "wilcoxon_p": gate["wilcoxon_p"],
            "records_improved": 0,
            "n_records": gate["n_records"],
            "consistency_test": consistency_test_for(gate["n_records"]),
        }
        assert apply_validation_gate(Silenceable(), report, 0.01, 0.05)["kept"] == gate["kept"]


@pytest.fixture(scope="module")
def records():
    scenarios = synthetic.make_scenarios([0, 1, 2])
    return scenarios[:2], scenarios[2:]


def test_soc_report_with_one_record_tests_blocks_and_the_gate_uses_them(records):
    train, val = records
    result = train_residual(synthetic.estimator_profile(), FilterConfig(), train, val, TINY)
    report = soc_report(
        synthetic.estimator_profile(),
        FilterConfig(),
        result.net,
        val,
        dataclasses.replace(TINY, val_block=90),
    )
    assert report["consistency_test"] == BLOCK_BOOTSTRAP and report["n_blocks"] == 10
    assert 0.0 < report["consistency_p"] <= 1.0
    gate = apply_validation_gate(Silenceable(), {**report, "consistency_p": 0.001}, 0.0, 0.05)
    assert gate["kept"] == (report["do_ekfres_rmse"] <= report["do_ekf_rmse"])
    assert gate["consistency_test"] == BLOCK_BOOTSTRAP and gate["n_blocks"] == 10


def test_the_plan_is_announced_before_training_and_changes_nothing(records):
    train, val = records
    plans = []
    timed = train_residual(
        synthetic.estimator_profile(), FilterConfig(), train, val, TINY, on_start=plans.append
    )
    plain = train_residual(synthetic.estimator_profile(), FilterConfig(), train, val, TINY)
    (plan,) = plans
    assert plan["windows_per_epoch"] == 2 * len(range(39, 900, 40)) and plan["batches_per_epoch"] == 3
    assert plan["batch_s"] > 0.0 and plan["max_s"] == pytest.approx(2 * plan["epoch_s"])
    for key, value in plain.net.state_dict().items():
        assert torch.equal(value, timed.net.state_dict()[key]), key
    assert [h["val_rmse"] for h in plain.history] == [h["val_rmse"] for h in timed.history]


def test_the_stride_grows_with_the_data_only_where_the_user_chose_neither_stride_nor_batch():
    # The shipped recipes' sizes (stride-1 windows): synthetic, NASA B0018 fold, NASA deployment.
    for n in (76_896, 80_277, 99_219):
        assert automatic_stride(n, 10, MAX_WINDOWS_PER_EPOCH) == 10
    assert automatic_stride(250_000, 10, MAX_WINDOWS_PER_EPOCH) == 25
    assert windows_at_stride_1([900, 50], 100) == 801

    def settings(**given):
        args = {"stride": None, "val_stride": None, "batch_size": None, "epochs": 60, "lr": 1e-4, "seed": 0}
        args |= {"threads": 1, "voltage_offset": 0.0, "clip": 0.03, "features": [], "min_val_gain": 0.01}
        args |= {"max_val_p": 0.05}
        args |= {"arch": "bilstm", "hidden": None}
        data = SimpleNamespace(train=[range(25_099)] * 10, val=[range(20_099)] * 2)
        return residual_settings(
            argparse.Namespace(**(args | given | {"val_block": 1000, "min_filter_soc_std": 0.0})), data
        )

    chosen, notes = settings()
    assert (chosen.stride, chosen.val_stride, chosen.batch_size) == (25, 10, 64)
    assert notes == ["stride 25 (automatic: 250,000 training windows; --stride chooses)"]
    assert settings(batch_size=64)[0].stride == 10 and settings(stride=7)[0].stride == 7
    streaming = settings(arch="gru", epochs=None, lr=None)[0]
    assert (streaming.arch, streaming.hidden, streaming.batch_size, streaming.stride) == ("gru", 64, 4, 10)
    assert streaming.learning_rate == 1e-3 and settings(arch="lstm", hidden=24)[0].hidden == 24


@pytest.fixture(scope="module")
def drive_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("drive")
    train = [write_cycles(root / f"t{i}.csv", 25.0, seed=i, current_a=8.0) for i in range(2)]
    return train, write_cycles(root / "v.csv.gz", 25.0, seed=9, current_a=8.0)


def residual_args(tmp_path, train, val, *extra):
    qr = FilterConfig().save(tmp_path / "qr.yaml")
    args = ["train", "residual", "--train", *map(str, train), "--val", str(val), "--cell", CELL]
    return [*args, "--qr", str(qr), "-o", str(tmp_path / "m.pt"), "--epochs", "1", "--quiet", *extra]


def test_the_command_refuses_a_gate_that_cannot_pass_before_training(tmp_path, drive_files, capsys):
    train, val = drive_files
    assert main(residual_args(tmp_path, train, val)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "validation data: 1 record(s) of 1," in err
    assert "needs 10 records (Wilcoxon over records) or 10 blocks" in err
    assert not (tmp_path / "m.pt").exists()


def test_the_command_tests_blocks_and_announces_its_run_time(tmp_path, drive_files, capsys):
    train, val = drive_files
    assert main(residual_args(tmp_path, train, val, "--val-block", "100")) == 0
    err = capsys.readouterr().err
    assert "the validation gate tests 11 blocks of about 100 samples by a paired bootstrap" in err
    assert "windows per epoch (stride 10," in err and "per epoch and at most" in err
    gate = load_residual(tmp_path / "m.pt").metadata["training"]["validation_gate"]
    assert gate["consistency_test"] == BLOCK_BOOTSTRAP and gate["n_blocks"] == 11
    if not gate["kept"]:
        assert "bootstrap p" in err and "over 11 blocks" in err


def test_settings_refuse_a_zero_block():
    with pytest.raises(ValueError, match="val_block"):
        dataclasses.replace(ResidualSettings(), val_block=0)
