"""``dosoc estimate`` with bad data: the node's plausibility screen counts what it drops, a negated
current is warned about, and every error is one line that names the problem (issue 10, item 10)."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest
from test_estimate_cli import read_csv, scenario_columns, write_csv

from dosoc_ros.cli import main
from dosoc_ros.data import nasa
from dosoc_ros.paths import params_dir

CELL = str(params_dir() / "synthetic" / "cell.yaml")
NASA_CELL = str(params_dir() / "nasa" / "cell.yaml")


def estimate(tmp_path, src, *args, out="out.csv") -> int:
    return main(["estimate", str(src), "-o", str(tmp_path / out), *args])


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dosoc estimate: error: "), err
    return lines[0]


def nasa_cycles(n: int = 3) -> dict[str, np.ndarray]:
    cycles = nasa.load_cell("B0005")[:n]
    cols = {
        k: np.concatenate([getattr(r, k) for r in cycles])
        for k in ("time_s", "current_a", "voltage_v", "temperature_c")
    }
    cols["cycle"] = np.concatenate([np.full(len(r), i + 1) for i, r in enumerate(cycles)])
    return cols


# --- the plausibility screen -----------------------------------------------------------------


def test_implausible_rows_are_dropped_counted_by_reason_and_held(tmp_path, capsys):
    rec, cols = scenario_columns()
    cols = {k: np.asarray(v, dtype=float).copy() for k, v in cols.items()}
    cols["voltage_v"][100] *= 1000.0  # millivolts
    cols["current_a"][200] = 500.0  # a glitch
    cols["temperature_c"][300] += 273.15  # kelvin
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    err = capsys.readouterr().err
    assert (
        "skipped 3 row(s): 1 current out of range, 1 temperature out of range, 1 voltage out of range "
        "(plausible: voltage 1.2 to 6.19 V, |current| up to 20 A, temperature -50 to 100 degC)" in err
    )
    out = read_csv(tmp_path / "out.csv")
    assert len(out["soc"]) == len(rec)
    for row in (100, 200, 300):
        assert out["soc"][row] == out["soc"][row - 1] and np.isnan(out["innovation_v"][row])
    assert np.isfinite(out["soc"]).all()


def test_a_clock_restart_inside_a_cycle_is_named_in_the_skip_warning(tmp_path, capsys):
    cols = nasa_cycles(1)
    half = len(cols["time_s"]) // 2
    cols["time_s"][half:] -= cols["time_s"][half]  # the logger's clock restarts mid-cycle
    assert estimate(tmp_path, write_csv(tmp_path / "in.csv", cols), "--cell", CELL) == 0
    err = capsys.readouterr().err
    assert "did the clock restart inside a record? A file with a cycle column is cut" in err
    cols.pop("cycle")  # without the column, the restart starts a record: no hint
    assert estimate(tmp_path, write_csv(tmp_path / "in2.csv", cols), "--cell", CELL) == 0
    assert "did the clock restart" not in capsys.readouterr().err


def test_the_limits_are_options(tmp_path, capsys):
    _, cols = scenario_columns()
    src = write_csv(tmp_path / "in.csv", cols)
    peak_a = float(np.max(np.abs(cols["current_a"])))
    n_over = int(np.sum(np.abs(cols["current_a"]) > peak_a / 2))
    assert estimate(tmp_path, src, "--cell", CELL, "--current-max-abs-a", str(peak_a / 2)) == 0
    assert f"skipped {n_over} row(s): {n_over} current out of range" in capsys.readouterr().err
    assert estimate(tmp_path, src, "--cell", CELL, "--temperature-range-c", "-10", "0") == 2
    assert f"{len(cols['time_s'])} temperature out of range" in one_line_error(capsys)


def test_a_file_in_millivolts_says_no_row_was_plausible(tmp_path, capsys):
    cols = nasa_cycles(1)
    cols["voltage_v"] = cols["voltage_v"] * 1000.0
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", NASA_CELL) == 2
    line = one_line_error(capsys)
    assert f"no usable rows ({len(cols['time_s'])} voltage out of range rejected; plausible: voltage" in line
    assert "look like millivolts: voltage_v must be in volts" in line
    cols["voltage_v"] = cols["voltage_v"] / 1000.0 * 14  # a 14-cell string's voltage
    assert estimate(tmp_path, write_csv(tmp_path / "in.csv", cols), "--cell", NASA_CELL) == 2
    assert "times one cell's: a series string's voltage?" in one_line_error(capsys)


# --- a negated current -----------------------------------------------------------------------


def test_a_negated_current_is_warned_about(tmp_path, capsys):
    cols = nasa_cycles()
    cols["current_a"] = -cols["current_a"]
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", NASA_CELL) == 0
    err = capsys.readouterr().err
    assert "the current sign looks inverted in 3 of 3 record(s) (in_c1, in_c2, in_c3)" in err
    assert "charge is counted against the voltage trend" in err
    assert "the voltage rises with the discharge current" in err
    assert "the SOC sat at a bound for" in err
    assert "current_a must be positive on discharge" in err
    assert "--current-positive charge reads a file that counts it the other way" in err
    # one line on the sign, then one on the model's misfit that follows from it; the others say
    # that no Q/R was given and that the negated cycles delivered no capacity for the next one
    lines = err.strip().splitlines()
    assert len(lines) == 3 and "2 record(s) (in_c2, in_c3) took the profile's SOH prior" in lines[0]
    assert "sign looks inverted" in lines[1] and "misses the measured voltage by" in lines[2]
    assert "the inverted current warned of above would do this; fix the sign first" in lines[2]
    flipped = tmp_path / "flipped"
    flipped.mkdir()
    assert estimate(flipped, src, "--cell", NASA_CELL, "--current-positive", "charge") == 0
    assert "inverted" not in capsys.readouterr().err
    plain = tmp_path / "plain"
    plain.mkdir()
    assert estimate(plain, write_csv(plain / "in.csv", nasa_cycles()), "--cell", NASA_CELL) == 0
    np.testing.assert_array_equal(read_csv(flipped / "out.csv")["soc"], read_csv(plain / "out.csv")["soc"])


@pytest.mark.parametrize("source", ["nasa", "synthetic"])
def test_a_current_of_the_right_sign_is_not(tmp_path, capsys, source):
    cols = nasa_cycles() if source == "nasa" else scenario_columns()[1]
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", NASA_CELL if source == "nasa" else CELL) == 0
    assert "inverted" not in capsys.readouterr().err


def test_a_negated_drive_cycle_is_warned_about(tmp_path, capsys):
    _, cols = scenario_columns()
    cols["current_a"] = -cols["current_a"]
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", CELL) == 0
    assert "the current sign looks inverted in 1 of 1 record(s)" in capsys.readouterr().err


# --- errors in one line ----------------------------------------------------------------------


def save_model(path: Path, net_class=None, lstm_inputs: int | None = None) -> Path:
    """A BiLSTM model file; ``lstm_inputs`` gives its recurrent layer another input width."""
    import torch.nn as nn

    from dosoc_ros.estimation.features import N_FEATURES
    from dosoc_ros.estimation.residual import ResidualNet, save_residual

    net = (net_class or ResidualNet)(np.zeros(N_FEATURES), np.ones(N_FEATURES), 100, 0.05, 8, 1, (8,))
    if lstm_inputs is not None:
        net.lstm = nn.LSTM(lstm_inputs, 8, num_layers=1, batch_first=True, bidirectional=True)
    return save_residual(path, net)


def test_a_model_of_the_wrong_input_width_is_one_line_naming_both_widths(tmp_path, capsys):
    model = save_model(tmp_path / "narrow.pt", lstm_inputs=13)
    src = write_csv(tmp_path / "in.csv", scenario_columns()[1])
    assert estimate(tmp_path, src, "--cell", CELL, "--residual", str(model)) == 2
    line = one_line_error(capsys)
    assert f"residual model {model}: its network takes 13 inputs per sample" in line
    assert "uses 14 of this dosoc_ros's 14 features" in line
    assert "retrain it" in line


def test_a_model_that_fails_on_real_windows_is_one_line_naming_it(tmp_path, capsys):
    import torch

    from dosoc_ros.estimation.residual import ResidualNet

    class Picky(ResidualNet):
        """Corrects windows of zeros (the load-time test) and raises on anything larger."""

        def forward(self, windows: torch.Tensor) -> torch.Tensor:
            if bool(torch.any(torch.abs(windows) > 10.0)):
                raise RuntimeError("this network takes only small inputs")
            x = (windows - self.feature_mean) * self.feature_scale
            h, _ = self.lstm(x.index_select(-1, self.feature_index))
            return self.clip * torch.tanh(self.head(h[:, -1]).squeeze(-1))

    model = save_model(tmp_path / "picky.pt", Picky)
    cols = scenario_columns()[1]
    cols["temperature_c"] = np.full(len(cols["time_s"]), 25.0)
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", CELL, "--residual", str(model)) == 2
    line = one_line_error(capsys)
    assert f"residual model {model}: failed on the feature windows of in: " in line
    assert line.endswith("RuntimeError: this network takes only small inputs")
    assert not (tmp_path / "out.csv").exists()


def test_a_soc0_outside_0_1_is_one_line(tmp_path, capsys):
    _, cols = scenario_columns()
    cols["soc0"] = np.full(len(cols["time_s"]), np.nan)
    cols["soc0"][0] = 75.0  # percent
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", CELL) == 2
    assert "record in: column soc0 must lie in [0, 1], got 75.0" in one_line_error(capsys)


def test_online_capacity_with_a_profile_that_cannot_follow_it_is_one_line(tmp_path, capsys):
    cell = tmp_path / "cell.yaml"
    cell.write_text(Path(CELL).read_text().replace("k_q_age: 1.15", "k_q_age: 0.0"))
    src = write_csv(tmp_path / "in.csv", scenario_columns()[1])
    assert estimate(tmp_path, src, "--cell", str(cell), "--online-capacity") == 2
    assert f"cell profile {cell}: " in one_line_error(capsys)


def test_an_output_that_cannot_be_written_is_one_line(tmp_path, capsys):
    src = write_csv(tmp_path / "in.csv", scenario_columns()[1])
    (tmp_path / "a_file").write_text("")
    assert estimate(tmp_path, src, "--cell", CELL, out="a_file/out.csv") == 2
    assert f"output {tmp_path / 'a_file' / 'out.csv'}: cannot write" in one_line_error(capsys)


def test_a_gzip_file_cut_short_midway_is_one_line(tmp_path, capsys):
    plain = write_csv(tmp_path / "in.csv", nasa_cycles(20))
    packed = gzip.compress(plain.read_bytes())
    (tmp_path / "in.csv.gz").write_bytes(packed[: len(packed) * 3 // 4])
    assert estimate(tmp_path, tmp_path / "in.csv.gz", "--cell", NASA_CELL) == 2
    assert "gzip data is corrupt or truncated" in one_line_error(capsys)


def test_a_failed_run_leaves_the_old_output_and_no_spool(tmp_path, capsys):
    (tmp_path / "out.csv").write_text("old\n")
    cols = nasa_cycles(1)
    cols["voltage_v"] = cols["voltage_v"] * 1000.0
    src = write_csv(tmp_path / "in.csv", cols)
    assert estimate(tmp_path, src, "--cell", NASA_CELL) == 2
    assert (tmp_path / "out.csv").read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv", "out.csv"]


def test_the_default_estimator_without_a_qr_file_says_it_is_the_plain_ekf(tmp_path, capsys):
    src = write_csv(tmp_path / "in.csv", nasa_cycles())
    assert estimate(tmp_path, src, "--cell", NASA_CELL) == 0
    summary = capsys.readouterr().out
    assert "no --qr, so do_ekf ran as the plain EKF" in summary
    assert f"--qr {Path(NASA_CELL).with_name('qr.yaml')}" in summary
    assert (
        estimate(tmp_path, src, "--cell", NASA_CELL, "--qr", NASA_CELL.replace("cell.yaml", "qr.yaml")) == 0
    )
    assert estimate(tmp_path, src, "--cell", NASA_CELL, "--estimator", "ekf") == 0
    assert "no --qr" not in capsys.readouterr().out
