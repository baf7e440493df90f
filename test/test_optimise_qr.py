"""DO-EKF covariance optimisation: gradients, selection, the gain over theta0, mid-run starts,
and the Q/R file it writes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from dosoc_ros.cli import main
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import THETA0, NoiseModel
from dosoc_ros.paths import params_dir
from dosoc_ros.training.mid_starts import mid_start_records
from dosoc_ros.training.optimise_qr import (
    AdamSettings,
    FiniteDifferencePass,
    RepeatedRunProfile,
    _exact_losses,
    optimise_qr,
    sequence_rmse,
)


@pytest.fixture(scope="module")
def small():
    records = synthetic.make_scenarios(range(6))
    return records[:4], records[4:]


def test_exact_gradient_matches_finite_differences(small):
    train, _ = small
    profile = synthetic.estimator_profile()
    batch = SequenceBatch.from_records(train)
    ekf = BatchEkf(profile, NoiseModel.paper_default())
    theta = np.array(THETA0)
    loss_fd, grad_fd, _ = FiniteDifferencePass(batch, batch, 3, 1e-5)(ekf, theta)
    loss_ex, grad_ex = _exact_losses(ekf, batch, theta)
    assert loss_fd == pytest.approx(loss_ex, rel=1e-12)
    np.testing.assert_allclose(grad_ex, grad_fd, rtol=2e-3, atol=1e-9)


@pytest.mark.parametrize("kwargs", [{"grad": "fd"}, {"grad": "exact"}, {"init": "grid"}, {"adaptive": True}])
def test_optimiser_improves_validation_and_keeps_the_best(small, kwargs):
    train, val = small
    result = optimise_qr(
        synthetic.estimator_profile(), train, val, settings=AdamSettings(max_epochs=6), **kwargs
    )
    assert len(result.theta) == (6 if kwargs.get("adaptive") else 3)
    vals = [h["val_rmse"] for h in result.history]
    assert min(vals) <= result.val_rmse <= min(vals) + AdamSettings().min_delta
    assert result.val_rmse <= vals[0]


def test_missing_truth_is_refused(small):
    train, val = small
    stripped = [type(r)(r.name, r.time_s, r.current_a, r.voltage_v, r.temperature_c, r.soh) for r in val]
    with pytest.raises(ValueError, match="soc_true"):
        optimise_qr(synthetic.estimator_profile(), train, stripped)


def test_train_qr_cli_writes_a_loadable_file_with_provenance(tmp_path):
    src = tmp_path / "data"
    src.mkdir()
    for name, scenarios in (("train.csv", "0-2"), ("val.csv", "3-4")):
        assert main(["data", "synthetic", "--scenarios", scenarios, "-o", str(src / name)]) == 0
    out = tmp_path / "qr.yaml"
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    args = ["train", "qr", "--train", str(src / "train.csv"), "--val", str(src / "val.csv"), "--cell", cell]
    gate = ["--p0-known-soc", "1e-8", "--resolution-gate-v", "0.002"]
    assert main([*args, *gate, "--epochs", "3", "-o", str(out), "--quiet"]) == 0
    data = yaml.safe_load(out.read_text())
    for key in ("theta", "q_at_soh_1", "r_at_soh_1", "fitted_on", "validation_rmse", "git_revision"):
        assert key in data
    config = FilterConfig.load(out)
    assert config.noise.theta.shape == (3,)
    assert (config.p0_known_soc, config.resolution_gate_v) == (1e-8, 0.002)


def test_train_qr_cli_refuses_csv_without_soc_true(tmp_path, capsys):
    src = tmp_path / "plain.csv"
    src.write_text("time_s,current_a,voltage_v,temperature_c\n0,1,3.7,25\n1,1,3.7,25\n")
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    args = [
        "train",
        "qr",
        "--train",
        str(src),
        "--val",
        str(src),
        "--cell",
        cell,
        "-o",
        str(tmp_path / "q.yaml"),
    ]
    assert main(args) == 2
    assert "soc_true" in capsys.readouterr().err


def test_empty_folder_is_refused(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    empty = str(tmp_path / "empty")
    args = ["train", "qr", "--train", empty, "--val", empty, "--cell", cell, "-o", str(tmp_path / "q.yaml")]
    assert main(args) == 2
    assert "no *.csv" in capsys.readouterr().err


def test_the_result_knows_the_validation_rmse_of_theta0(small):
    train, val = small
    profile = synthetic.estimator_profile()
    plain = optimise_qr(profile, train, val, settings=AdamSettings(max_epochs=3))
    assert plain.theta0_val_rmse == plain.history[0]["val_rmse"]
    assert plain.gain_over_theta0 == pytest.approx(1.0 - plain.val_rmse / plain.theta0_val_rmse)
    grid = optimise_qr(profile, train, val, settings=AdamSettings(max_epochs=1), init="grid")
    assert grid.theta0_val_rmse == pytest.approx(plain.theta0_val_rmse, rel=1e-12)
    assert grid.theta_shift == 0.0 and grid.best_epoch == 1


def test_mid_start_copies_are_seeded_cuts_without_a_soc_hint(small):
    train, _ = small
    full = [dataclasses.replace(r, soc0=1.0, rest_before_s=3600.0) for r in train]
    copies = mid_start_records(full, 2, seed=5)
    assert len(copies) == 8 and [c.name for c in copies[:2]] == [
        f"{train[0].name}_mid0",
        f"{train[0].name}_mid1",
    ]
    assert [len(c) for c in copies] == [len(c) for c in mid_start_records(full, 2, seed=5)]
    assert [len(c) for c in copies] != [len(c) for c in mid_start_records(full, 2, seed=6)]
    for c in copies:
        start = c.meta["mid_start_sample"]
        assert 0.1 * 900 <= start < 0.9 * 900 and len(c) == 900 - start
        assert c.soc0 is None and c.rest_before_s == 3600.0
        np.testing.assert_array_equal(c.soc_true, full[copies.index(c) // 2].soc_true[start:])
    assert np.all(np.isnan(SequenceBatch.from_records(copies).known_soc0))


@pytest.fixture(scope="module")
def csv_data(tmp_path_factory):
    src = tmp_path_factory.mktemp("qr")
    for name, scenarios in (("train.csv", "0-2"), ("val.csv", "3-4")):
        assert main(["data", "synthetic", "--scenarios", scenarios, "-o", str(src / name)]) == 0
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    return ["train", "qr", "--train", str(src / "train.csv"), "--val", str(src / "val.csv"), "--cell", cell]


def test_a_fit_that_ends_where_it_started_is_warned_about(csv_data, tmp_path, capsys):
    assert main([*csv_data, "--epochs", "1", "-o", str(tmp_path / "qr.yaml"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "0.0 % lower, +0.0000 points" in captured.out
    assert (
        "warning: the fit lowers the validation RMSE by 0.0 % against theta0, less than 2 %" in captured.err
    )
    assert "best epoch 1 of 1, theta moved at most 0.00 in log space" in captured.err
    data = yaml.safe_load((tmp_path / "qr.yaml").read_text())
    assert data["theta0_validation_rmse"] == data["validation_rmse"] and "mid_starts" not in data


def test_mid_starts_are_added_to_training_and_validation(csv_data, tmp_path, capsys):
    out = tmp_path / "qr.yaml"
    assert main([*csv_data, "--epochs", "2", "--mid-starts", "2", "-o", str(out), "--quiet"]) == 0
    assert "6 training and 4 validation records cut mid-run" in capsys.readouterr().err
    data = yaml.safe_load(out.read_text())
    assert (data["n_train"], data["n_val"], data["mid_starts"], data["mid_start_seed"]) == (9, 6, 2, 0)


def test_the_finite_difference_pass_gives_the_plain_filter_s_figures_bit_for_bit(small):
    train, val = small
    theta = np.array(THETA0) + 0.3
    profile = synthetic.estimator_profile()
    ekf = BatchEkf(profile, NoiseModel(np.array(THETA0)))
    fd = FiniteDifferencePass(SequenceBatch.from_records(train), SequenceBatch.from_records(val), 3, 0.05)
    first, again = fd(ekf, theta), fd(ekf, theta)  # the second pass reads the remembered parameters
    rows = np.vstack([theta, theta + 0.05 * np.eye(3)])
    per_row = np.vstack([np.repeat(rows, len(train), 0), np.repeat(theta[None], len(val), 0)])
    plain = sequence_rmse(ekf, fd.batch, per_row)
    n_fd = 4 * len(train)
    losses = plain[:n_fd].reshape(4, len(train)).mean(axis=1)
    assert first[0] == again[0] == float(losses[0]) and first[2] == float(plain[n_fd:].mean())
    np.testing.assert_array_equal(first[1], (losses[1:] - losses[0]) / 0.05)
    remembered = RepeatedRunProfile(profile)
    t, soh = np.array([5.0, 30.0]), np.array([0.9, 1.0])
    assert remembered.effective(t, soh) is remembered.effective(t.copy(), soh.copy())
    np.testing.assert_array_equal(remembered.effective(t, soh).r0_ohm, profile.effective(t, soh).r0_ohm)


def test_records_too_short_to_fit_noise_on_are_refused(tmp_path, capsys):
    from test_estimate_cli import scenario_columns, write_csv

    rec, cols = scenario_columns()
    cols = {**cols, "soc_true": rec.soc_true}
    write_csv(tmp_path / "long.csv", cols)
    write_csv(tmp_path / "three.csv", {k: v[:3] for k, v in cols.items()})
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    for train, val, kind in (("three", "long", "training"), ("long", "three", "validation")):
        args = [
            "train",
            "qr",
            "--train",
            str(tmp_path / f"{train}.csv"),
            "--val",
            str(tmp_path / f"{val}.csv"),
        ]
        assert main([*args, "--cell", cell, "-o", str(tmp_path / "q.yaml")]) == 2
        assert f"the {kind} records hold 3 samples, fewer than the 100" in capsys.readouterr().err
    assert not (tmp_path / "q.yaml").exists()


def test_train_qr_scores_the_fit_against_counting_from_the_same_starts(csv_data, tmp_path, capsys):
    from dosoc_ros.data.csv_table import read_table, split_records
    from dosoc_ros.training.counting_check import compare_with_counting

    out = tmp_path / "qr.yaml"
    assert main([*csv_data, "--epochs", "2", "-o", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    profile = synthetic.estimator_profile()
    val = split_records(read_table(csv_data[csv_data.index("--val") + 1]), profile.capacity_ah).records
    versus = compare_with_counting(profile, FilterConfig.load(out), val)
    assert (
        f"validation: the DO-EKF {100 * versus.filter_rmse:.4f} %, Coulomb counting from the same starts "
        f"{100 * versus.counting_rmse:.4f} % (the DO-EKF worse on {versus.filter_worse} of 2 records)"
    ) in captured.out
    assert (
        "counting from the validation records' starts does better" in captured.err
    ) == versus.counting_wins
