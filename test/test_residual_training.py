"""Residual training on tiny data: it runs, keeps the best epoch, is deterministic; and its CLI."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest
import torch

from dosoc_ros.cli import main
from dosoc_ros.data import synthetic
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.residual import load_residual
from dosoc_ros.paths import params_dir
from dosoc_ros.training.residual_settings import ResidualSettings
from dosoc_ros.training.train_residual import evaluate, soc_report, train_residual
from dosoc_ros.training.windows import WindowSet

CELL = str(params_dir() / "synthetic" / "cell.yaml")
TINY = ResidualSettings(window=40, hidden=8, max_epochs=2, stride=40, val_stride=40, batch_size=16)


@pytest.fixture(scope="module")
def tiny_records():
    records = [dataclasses.replace(r, **_cut(r, 300)) for r in synthetic.make_scenarios([0, 1, 2, 3])]
    return records[:3], records[3:]


def train_tiny(records, **changes):
    train, val = records
    settings = dataclasses.replace(TINY, **changes)
    return train_residual(synthetic.estimator_profile(), FilterConfig(), train, val, settings)


def test_training_is_deterministic_under_a_seed(tiny_records):
    before = (torch.are_deterministic_algorithms_enabled(), torch.get_num_threads())
    a, b = train_tiny(tiny_records), train_tiny(tiny_records)
    assert (torch.are_deterministic_algorithms_enabled(), torch.get_num_threads()) == before
    c = train_tiny(tiny_records, seed=1)
    for key, value in a.net.state_dict().items():
        assert torch.equal(value, b.net.state_dict()[key]), key
    assert [h["val_rmse"] for h in a.history] == [h["val_rmse"] for h in b.history]
    assert not torch.equal(a.net.lstm.weight_ih_l0, c.net.lstm.weight_ih_l0)


def test_voltage_offset_augmentation_is_seeded_and_changes_training(tiny_records):
    plain = train_tiny(tiny_records, max_epochs=1)
    a = train_tiny(tiny_records, max_epochs=1, voltage_offset_v=0.03)
    b = train_tiny(tiny_records, max_epochs=1, voltage_offset_v=0.03)
    assert torch.equal(a.net.lstm.weight_ih_l0, b.net.lstm.weight_ih_l0)
    assert not torch.equal(a.net.lstm.weight_ih_l0, plain.net.lstm.weight_ih_l0)
    with pytest.raises(ValueError, match="voltage_offset_v"):
        ResidualSettings(voltage_offset_v=-0.01)


def test_training_keeps_the_best_validation_epoch(tiny_records):
    result = train_tiny(tiny_records, max_epochs=3, learning_rate=3e-3)
    assert len(result.history) == result.epochs == 3
    assert result.val_rmse == min(h["val_rmse"] for h in result.history)
    assert result.val_rmse_uncorrected > 0.0
    assert result.history[result.best_epoch - 1]["val_rmse"] == result.val_rmse
    val = WindowSet.from_records(
        tiny_records[1], synthetic.estimator_profile(), FilterConfig(), 40, TINY.clip
    )
    assert evaluate(result.net, val, *val.ends(TINY.val_stride)) == pytest.approx(result.val_rmse, rel=1e-6)
    assert result.n_train_windows == 3 * (300 - 40 + 1)


def test_epochs_draw_different_windows_that_cover_the_record():
    features = np.zeros((2, 30, 14), np.float32)
    data = WindowSet(features, np.zeros((2, 30), np.float32), np.array([30, 12]), window=10)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(40):
        seq, end = data.ends(4, rng)
        assert np.all(end >= 9) and np.all(end < data.length[seq])
        seen |= set(zip(seq.tolist(), end.tolist(), strict=True))
    assert seen == {(0, e) for e in range(9, 30)} | {(1, e) for e in range(9, 12)}
    assert data.n_windows == 21 + 3


def test_windows_hold_the_samples_up_to_their_end(tiny_records):
    data = WindowSet.from_records(tiny_records[0], synthetic.estimator_profile(), FilterConfig(), 40, 0.03)
    x, y = data.gather(np.array([1, 2]), np.array([39, 250]))
    np.testing.assert_array_equal(x[0], data.features[1, :40])
    np.testing.assert_array_equal(x[1], data.features[2, 211:251])
    assert y[1] == data.target[2, 250] and np.all(np.abs(data.target) <= 0.03)


def test_short_records_or_no_truth_are_refused(tiny_records):
    train, val = tiny_records
    short = [dataclasses.replace(r, **_cut(r, 30)) for r in val]
    with pytest.raises(ValueError, match="no validation record has the 40 samples"):
        train_tiny((train, short))
    with pytest.raises(ValueError, match="without soc_true"):
        train_tiny(([dataclasses.replace(train[0], soc_true=None)], val))


def _cut(record, n):
    return {
        f: getattr(record, f)[:n] for f in ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    }


def test_soc_report_compares_do_ekf_and_corrected(tiny_records):
    result = train_tiny(tiny_records)
    report = soc_report(synthetic.estimator_profile(), FilterConfig(), result.net, tiny_records[1])
    assert report["n_records"] == 1 and report["do_ekf_rmse"] > 0.0
    assert report["do_ekfres_rmse"] != report["do_ekf_rmse"]


def qr_file(folder):
    return FilterConfig().save(folder / "qr.yaml")


def write_csv(path, record, with_truth=True):
    columns = {
        "time_s": record.time_s,
        "current_a": record.current_a,
        "voltage_v": record.voltage_v,
        "temperature_c": record.temperature_c,
        "soh": np.full(len(record), record.soh),
    }
    if with_truth:
        columns["soc_true"] = record.soc_true
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        writer.writerows(zip(*columns.values(), strict=True))
    return path


def test_cli_trains_and_writes_a_loadable_model(tmp_path, tiny_records, capsys):
    train, val = tiny_records
    (tmp_path / "train").mkdir()
    for r in train[:2]:
        write_csv(tmp_path / "train" / f"{r.name}.csv", r)
    val_csv = write_csv(tmp_path / "val.csv", val[0])
    out = tmp_path / "model.pt"
    args = ["train", "residual", "--train", str(tmp_path / "train"), "--val", str(val_csv)]
    args += ["--cell", CELL, "--qr", str(qr_file(tmp_path)), "-o", str(out)]
    args += ["--epochs", "1", "--stride", "20", "--val-stride", "20", "--max-val-p", "1", "--quiet"]
    assert main(args) == 0
    assert "val SOC RMSE DO-EKF" in capsys.readouterr().out
    model = load_residual(out)
    assert model.window == 100
    training = model.metadata["training"]
    assert training["fitted_on"]["dataset"] == "csv" and training["epochs_run"] == 1
    assert training["settings"]["stride"] == 20 and "git_revision" in training


def test_cli_trains_a_streaming_network_on_whole_records(tmp_path, tiny_records, capsys):
    train, val = tiny_records
    (tmp_path / "train").mkdir()
    for r in train[:2]:
        write_csv(tmp_path / "train" / f"{r.name}.csv", r)
    val_csv = write_csv(tmp_path / "val.csv", val[0])
    out = tmp_path / "gru.pt"
    args = ["train", "residual", "--arch", "gru", "--hidden", "8", "--train", str(tmp_path / "train")]
    args += ["--val", str(val_csv), "--cell", CELL, "--qr", str(qr_file(tmp_path)), "-o", str(out)]
    assert main([*args, "--epochs", "2", "--max-val-p", "1", "--clip", "0.06", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "gru, 2 records (402 target samples) per epoch" in captured.err
    assert "val SOC RMSE DO-EKF" in captured.out
    model = load_residual(out)
    assert model.arch == "gru" and model.window == 100 and model.state_size == 2 * 8
    assert model.clip == pytest.approx(0.06)
    training = model.metadata["training"]
    assert training["settings"]["arch"] == "gru" and training["epochs_run"] == 2
    assert training["val_windows"] == 201  # every sample from the 100th of the 300-sample record


def test_streaming_training_is_deterministic_and_keeps_its_best_epoch(tiny_records):
    a = train_tiny(tiny_records, arch="gru", learning_rate=1e-3, max_epochs=3, batch_size=2)
    b = train_tiny(tiny_records, arch="gru", learning_rate=1e-3, max_epochs=3, batch_size=2)
    assert [h["val_rmse"] for h in a.history] == [h["val_rmse"] for h in b.history]
    assert a.val_rmse == min(h["val_rmse"] for h in a.history)
    assert a.n_val_windows == 300 - 40 + 1


def test_cli_names_a_training_file_without_soc_true(tmp_path, tiny_records, capsys):
    train, val = tiny_records
    bad = write_csv(tmp_path / "no_truth.csv", train[0], with_truth=False)
    good = write_csv(tmp_path / "val.csv", val[0])
    args = ["train", "residual", "--train", str(bad), "--val", str(good), "--cell", CELL]
    args += ["--qr", str(qr_file(tmp_path)), "-o", str(tmp_path / "m.pt"), "--max-val-p", "1", "--quiet"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "no_truth.csv" in err and "soc_true" in err
    assert not (tmp_path / "m.pt").exists()


def test_cli_refuses_an_empty_folder_and_short_records(tmp_path, tiny_records, capsys):
    train, val = tiny_records
    (tmp_path / "empty").mkdir()
    good = write_csv(tmp_path / "val.csv", val[0])
    args = ["train", "residual", "--train", str(tmp_path / "empty"), "--val", str(good), "--cell", CELL]
    args += ["--qr", str(qr_file(tmp_path)), "-o", str(tmp_path / "m.pt"), "--max-val-p", "1", "--quiet"]
    assert main(args) == 2
    assert "empty: no *.csv files" in capsys.readouterr().err
    short = write_csv(tmp_path / "short.csv", dataclasses.replace(train[0], **_cut(train[0], 50)))
    args[3] = str(short)
    assert main(args) == 2
    assert "no training record has the 100 samples" in capsys.readouterr().err
