"""The published soc_std: calibrated on validation records, never moving the estimate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data import nasa, synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.estimator import OPTIONAL_FIELDS
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.std_calibration import StdCalibration
from dosoc_ros.estimation.stream import EkfStream
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import params_dir
from dosoc_ros.training.std_calibration_fit import (
    COVERAGE_TOLERANCE,
    TARGET_COVERAGE,
    WORST_RECORD,
    fit_std_calibration,
)

PROFILE = synthetic.estimator_profile()
RECORDS = synthetic.make_scenarios([1, 2, 3])


def _run(config: FilterConfig, profile=PROFILE, shift_v: float = 0.0):
    batch = SequenceBatch.from_records(RECORDS)
    batch = dataclasses.replace(batch, voltage_v=batch.voltage_v + shift_v)
    ekf = BatchEkf.from_config(profile, config)
    states = []
    outputs = []
    for out in estimator.iterate(ekf, batch):
        outputs.append(out)
        states.append(ekf.state.copy())
    return batch, outputs, states


def test_a_calibration_changes_the_published_std_and_never_the_estimate():
    plain = run_ekf(BatchEkf.from_config(PROFILE, FilterConfig()), SequenceBatch.from_records(RECORDS))
    cal = StdCalibration(
        white_scale=0.5, voltage_error_v=0.01, innovation_weight=1.0, capacity_error_rel=0.01
    )
    wide = run_ekf(
        BatchEkf.from_config(PROFILE, FilterConfig(std_calibration=cal)), SequenceBatch.from_records(RECORDS)
    )
    np.testing.assert_array_equal(plain.soc, wide.soc)
    np.testing.assert_array_equal(plain.innovation_v, wide.innovation_v)
    assert not np.allclose(plain.soc_std, wide.soc_std)


def test_the_identity_calibration_publishes_the_filter_covariance():
    _, outputs, states = _run(FilterConfig())
    np.testing.assert_array_equal(outputs[-1].soc_std, np.sqrt(states[-1].p00))


def test_the_voltage_sensitivity_predicts_what_a_constant_voltage_error_does():
    delta_v = 1e-3
    _, base, states = _run(FilterConfig())
    _, shifted, _ = _run(FilterConfig(), shift_v=delta_v)
    moved = shifted[-1].soc - base[-1].soc
    # error = truth - estimate, so the estimate moves by -gb0 * delta
    np.testing.assert_allclose(moved, -states[-1].gb0 * delta_v, rtol=0.1, atol=1e-5)
    assert np.all(np.abs(moved) > 1e-4)


def test_the_capacity_sensitivity_predicts_what_a_wrong_capacity_does():
    rel = 0.01
    _, base, states = _run(FilterConfig())
    larger = PROFILE.replace(capacity_ah=PROFILE.capacity_ah * (1.0 + rel))
    _, other, _ = _run(FilterConfig(), profile=larger)
    np.testing.assert_allclose(other[-1].soc - base[-1].soc, states[-1].gq0 * rel, rtol=0.15, atol=2e-5)


def test_the_fit_brings_an_overconfident_filter_to_the_target_coverage():
    # A filter told the voltage is nearly exact, on records whose voltage has a 20 mV bias.
    records = [dataclasses.replace(r, voltage_v=r.voltage_v + 0.02) for r in RECORDS]
    result = fit_std_calibration(PROFILE, FilterConfig(), records)
    assert result.before.coverage < TARGET_COVERAGE - COVERAGE_TOLERANCE
    assert abs(result.after.coverage - TARGET_COVERAGE) <= COVERAGE_TOLERANCE
    assert result.calibrated


def test_q_r_files_carry_the_calibration_and_refuse_a_bad_one(tmp_path):
    cal = StdCalibration(0.25, 0.01, 0.5, 0.005)
    path = FilterConfig(std_calibration=cal).save(tmp_path / "qr.yaml")
    assert FilterConfig.load(path).std_calibration == cal
    text = path.read_text().replace("white_scale", "whte_scale")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(FileFormatError, match=r"unknown keys.*whte_scale"):
        FilterConfig.load(tmp_path / "bad.yaml")
    with pytest.raises(ValueError, match="voltage_error_v"):
        StdCalibration(voltage_error_v=-1.0)


def test_train_calibrate_cli_rewrites_only_the_calibration(tmp_path, capsys):
    src = tmp_path / "val.csv"
    assert main(["data", "synthetic", "--scenarios", "3-5", "-o", str(src)]) == 0
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    qr_in = params_dir() / "synthetic" / "qr.yaml"
    out = tmp_path / "qr.yaml"
    args = ["train", "calibrate", "--train", str(src), "--val", str(src), "--cell", cell, "--qr", str(qr_in)]
    assert main([*args, "-o", str(out)]) == 0
    assert "2-sigma coverage on 3 calibration records" in capsys.readouterr().out
    before, after = FilterConfig.load(qr_in), FilterConfig.load(out)
    np.testing.assert_array_equal(before.noise.theta, after.noise.theta)
    data = yaml.safe_load(out.read_text())
    assert data["soc_std_calibration_fit"]["n_records"] == 3
    assert "validation_rmse" in data  # the Q/R fit's provenance is kept


def test_the_live_stream_publishes_the_calibrated_std_and_restores_old_states():
    profile = CellProfile.load(params_dir() / "nasa" / "cell.yaml")
    config = FilterConfig.load(params_dir() / "nasa" / "qr.yaml")
    assert not config.std_calibration.is_identity
    limits = ScreenLimits.around_ocv(profile.ocv.v_min, profile.ocv.v_max, 1.6, 10.0)
    stream = EkfStream(Pipeline(profile, config), 1, limits, 600.0)
    record = nasa.load_cell("B0005")[10]
    for k in range(len(record)):
        step = stream.step(
            round(record.time_s[k] * 1e9),
            record.current_a[k : k + 1],
            record.voltage_v[k : k + 1],
            record.temperature_c[k : k + 1],
        )
    assert stream.soc_std[0] == step.ekf.soc_std[0]
    assert stream.soc_std[0] != pytest.approx(float(np.sqrt(stream.ekf_state.p00[0])))
    saved = stream.state_dict()
    for name in OPTIONAL_FIELDS:
        del saved["filter"][name]  # a state file written before the calibration existed
    stream.load_state_dict(saved)
    assert stream.ekf_state.gb0[0] == 0.0


def test_the_worst_record_choice_covers_the_worst_record_best_within_the_tolerance():
    # One record's voltage biased: a band sharp enough for the others misses that one.
    records = [
        dataclasses.replace(r, voltage_v=r.voltage_v + (0.02 if i == 0 else 0.0))
        for i, r in enumerate(RECORDS)
    ]
    sharp = fit_std_calibration(PROFILE, FilterConfig(), records)
    worst = fit_std_calibration(PROFILE, FilterConfig(), records, choice=WORST_RECORD)
    assert sharp.calibrated and worst.calibrated and worst.choice == WORST_RECORD
    assert worst.after.worst_coverage > sharp.after.worst_coverage + 0.05  # 0.83 -> 0.89 here
    assert worst.after.mean_std > sharp.after.mean_std  # paid for with a wider band
    assert worst.to_dict()["after"]["worst_record_coverage_2sigma"] == worst.after.worst_coverage
    with pytest.raises(ValueError, match="calibration choice must be one of sharpest, worst-record"):
        fit_std_calibration(PROFILE, FilterConfig(), records, choice="widest")


def test_no_published_std_says_less_than_an_soc_anywhere_from_empty_to_full():
    """A filter that has lost the cell (a model off by volts, a variance grown without bound)
    publishes at most sqrt(1/12), the std of an SOC uniform over 0 to 1, on every path."""
    from dosoc_ros.estimation.ekf import MAX_SOC_VAR
    from dosoc_ros.estimation.estimator import STATE_FIELDS, EkfState

    profile = synthetic.estimator_profile()
    calibration = StdCalibration(white_scale=4.0, voltage_error_v=0.5, innovation_weight=50.0)
    ekf = BatchEkf.from_config(profile, dataclasses.replace(FilterConfig(), std_calibration=calibration))
    ekf.reset(np.array([0.5, 0.5]))
    state = dataclasses.replace(ekf.state, p00=np.array([4.0, 1e-4]), gb0=np.array([50.0, 0.0]))
    published = ekf.published_soc_std(state)
    assert published[0] == pytest.approx(np.sqrt(MAX_SOC_VAR)) and published[1] < 0.1
    one = EkfState(*(float(getattr(state, f)[0]) for f in STATE_FIELDS))
    assert ekf.published_soc_std(one) == pytest.approx(np.sqrt(MAX_SOC_VAR))
