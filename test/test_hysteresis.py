"""One-state hysteresis: the cell model, its profile fields, the EKF that carries it and its fit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile, ProfileError
from dosoc_ros.data import flat_ocv, synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.ekf import BatchEkf, iterate_ekf
from dosoc_ros.estimation.estimator import OPTIONAL_FIELDS
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.stream import EkfStream
from dosoc_ros.scalars import SCALARS
from dosoc_ros.training.identify import fit_hysteresis, identify_profile, model_voltage
from dosoc_ros.training.mid_starts import cut_record

CELL = flat_ocv.reference_profile()


@pytest.fixture(scope="module")
def drives():
    return flat_ocv.drive_records(range(3), seed=31)


def test_state_goes_to_the_branch_of_the_current_and_holds_at_rest():
    h = np.zeros(3)
    current = np.array([2.5, -2.5, 0.0])
    for _ in range(600):
        moved = ecm.charge_fraction(current, 1.0, 2.5)
        h = ecm.hysteresis_after(h, current, ecm.hysteresis_factor(moved, 50.0))
    assert h[0] == pytest.approx(-1.0, abs=1e-3) and h[1] == pytest.approx(1.0, abs=1e-3) and h[2] == 0.0
    one = ecm.hysteresis_after(0.3, 1.2, ecm.hysteresis_factor(0.01, 50.0, SCALARS), SCALARS)
    tensor = ecm.hysteresis_after(
        torch.tensor([0.3]),
        torch.tensor([1.2]),
        ecm.hysteresis_factor(torch.tensor([0.01]), 50.0, torch),
        torch,
    )
    array = ecm.hysteresis_after(
        np.array([0.3]), np.array([1.2]), ecm.hysteresis_factor(np.array([0.01]), 50.0)
    )
    assert one == pytest.approx(float(array[0]), rel=1e-12) == pytest.approx(float(tensor[0]), rel=1e-6)


def test_profile_fields_round_trip_and_old_profiles_stay_as_they_were(tmp_path):
    CELL.save(tmp_path / "lfp.yaml")
    again = CellProfile.load(tmp_path / "lfp.yaml")
    assert again.hysteresis_v == CELL.hysteresis_v and again.hysteresis_rate == CELL.hysteresis_rate
    plain = synthetic.reference_profile()
    plain.save(tmp_path / "plain.yaml")
    assert not plain.has_hysteresis and "hysteresis" not in (tmp_path / "plain.yaml").read_text()
    assert CellProfile.load(tmp_path / "plain.yaml") == plain


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"hysteresis_v": 0.01, "hysteresis_rate": 0.0}, "hysteresis_rate must be > 0"),
        ({"hysteresis_v": -0.01}, "hysteresis_v must be >= 0"),
        ({"hysteresis_v": 0.5, "hysteresis_rate": 10.0}, "at most"),
    ],
)
def test_impossible_hysteresis_is_refused_by_name(changes, message):
    with pytest.raises(ProfileError, match=message):
        synthetic.reference_profile().replace(**changes)


def test_voltage_sits_above_the_middle_branch_after_charge_and_below_after_discharge():
    rest = np.zeros((2, 50))
    charged = np.r_[np.full(600, -1.25), np.zeros(3000)]
    truth = synthetic.simulate(
        CELL, rest, np.full(2, 0.5), np.ones(2), np.full(2, 25.0), hyst0=np.array([1.0, -1.0])
    )
    middle = float(CELL.ocv.value(0.5))
    assert truth["voltage_v"][:, -1] == pytest.approx(
        [middle + CELL.hysteresis_v, middle - CELL.hysteresis_v], abs=1e-4
    )
    after = synthetic.simulate(CELL, charged[None], np.full(1, 0.5), np.ones(1), np.full(1, 25.0), hyst0=-1.0)
    soc_end = float(after["soc"][0, -1])
    assert after["voltage_v"][0, -1] == pytest.approx(
        float(CELL.ocv.value(soc_end)) + CELL.hysteresis_v, abs=5e-4
    )


def _ekf(profile: CellProfile) -> BatchEkf:
    return BatchEkf.from_config(profile, FilterConfig())


def test_one_cell_float_path_and_torch_path_equal_the_array_path(drives):
    whole = drives[1]
    part = {
        k: getattr(whole, k)[:400] for k in ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    }
    record = dataclasses.replace(whole, **part)
    batch = SequenceBatch.from_records([record, record])
    soc0 = np.full(2, 0.9)
    both = estimator.run(_ekf(CELL), batch, soc0)
    ekf = _ekf(CELL)
    ekf.start(soc0[:1], False, rested=True)
    for k in range(400):
        out = ekf.step(
            record.current_a[k : k + 1],
            record.voltage_v[k : k + 1],
            record.temperature_c[k : k + 1],
            np.array([0.0 if k == 0 else 1.0]),
            np.array([record.soh]),
        )
        assert out.soc[0] == pytest.approx(both.soc[0, k], abs=1e-12)
    assert ekf.state.hyst[0] != 0.0 and 0.0 < ekf.state.p22[0] < 1.0 / 3.0
    theta = torch.tensor(np.repeat(FilterConfig().noise.theta[None], 2, axis=0), requires_grad=True)
    steps = list(iterate_ekf(_ekf(CELL), batch, soc0, theta=theta))
    assert float(steps[300].soc[0].detach()) == pytest.approx(both.soc[0, 300], abs=1e-9)


def test_hysteresis_model_beats_the_same_filter_without_it_from_a_mid_run_start(drives):
    mid = [cut_record(r, int(0.2 * r.time_s.size), "mid") for r in drives]
    batch = SequenceBatch.from_records(mid)
    with_model = metrics.per_sequence(batch, estimator.run(_ekf(CELL), batch).soc)
    without = metrics.per_sequence(batch, estimator.run(_ekf(CELL.replace(hysteresis_v=0.0)), batch).soc)
    assert with_model.mean() < 0.75 * without.mean()


def test_an_unknown_hysteresis_state_widens_the_ocv_guess_on_the_plateau():
    ekf = _ekf(CELL)
    ekf.reset(np.array([0.6, 0.6]), known=np.array([False, True]))
    plain = _ekf(CELL.replace(hysteresis_v=0.0))
    plain.reset(np.array([0.6]))
    assert ekf.state.p00[0] > 5 * plain.state.p00[0]
    assert ekf.state.p00[1] == plain.p0_known_soc
    assert ekf.state.p22[0] == pytest.approx(1.0 / 3.0) and ekf.state.p02[0] < 0.0 == ekf.state.p02[1]


def test_a_half_gap_given_per_temperature_widens_the_guess_as_its_widest_entry():
    tabled = _ekf(
        CELL.replace(
            hysteresis_v=0.0, table_temperature_c=(0.0, 40.0), hysteresis_v_at_t=(0.006, CELL.hysteresis_v)
        )
    )
    tabled.reset(np.array([0.6]))
    scalar = _ekf(CELL)
    scalar.reset(np.array([0.6]))
    assert tabled.state.p00[0] == pytest.approx(scalar.state.p00[0])
    assert tabled.state.p02[0] == pytest.approx(scalar.state.p02[0]) and tabled.state.p02[0] < 0.0


def _stream() -> EkfStream:
    limits = ScreenLimits.around_ocv(CELL.ocv.v_min, CELL.ocv.v_max, 1.0, 10.0)
    return EkfStream(Pipeline(CELL, FilterConfig()), 1, limits, 600.0)


def test_a_saved_stream_state_keeps_the_hysteresis_state(drives):
    record = drives[2]
    stream = _stream()
    for k in range(200):
        stream.step(
            k * 1_000_000_000,
            record.current_a[k : k + 1],
            record.voltage_v[k : k + 1],
            record.temperature_c[k : k + 1],
        )
    saved = stream.state_dict()
    assert set(OPTIONAL_FIELDS) <= set(saved["filter"]) and saved["filter"]["hyst"][0] != 0.0
    other = _stream()
    other.load_state_dict(saved)
    assert other.ekf_state.hyst[0] == stream.ekf_state.hyst[0]


def test_identify_finds_the_half_gap_from_an_ocv_test_and_drive_cycles(drives):
    ocv = flat_ocv.ocv_test(dt_s=60.0)
    records = [ocv, *drives[:2]]
    taus = np.array([15.0, 30.0, 60.0])
    rates = np.array([20.0, 50.0, 120.0])
    fitted = identify_profile(records, flat_ocv.CAPACITY_AH, taus_s=taus, hysteresis_rates=rates)
    plain = identify_profile(records, flat_ocv.CAPACITY_AH, taus_s=taus)
    assert fitted.profile.hysteresis_v == pytest.approx(CELL.hysteresis_v, rel=0.25)
    assert fitted.profile.hysteresis_rate == 50.0
    assert fitted.rmse_v < 0.7 * plain.rmse_v and fitted.hysteresis_rmse_v == pytest.approx(plain.rmse_v)
    batch = SequenceBatch.from_records(records)
    residual = (batch.voltage_v - model_voltage(fitted.profile, batch))[batch.mask]
    assert np.sqrt(np.mean(residual**2)) < plain.rmse_v


def test_hysteresis_fitted_on_a_held_profile_recovers_the_half_gap(drives):
    held = CELL.replace(hysteresis_v=0.0, hysteresis_rate=0.0)
    fit = fit_hysteresis(held, list(drives), rates=np.array([20.0, 50.0, 120.0]))
    assert fit.profile.hysteresis_v == pytest.approx(CELL.hysteresis_v, rel=0.2)
    assert fit.profile.hysteresis_rate == 50.0 and fit.rmse_after_v < 0.5 * fit.rmse_before_v
    assert fit.profile.ocv_v == pytest.approx(CELL.ocv_v, abs=2e-3)


def test_a_half_gap_table_follows_temperature_and_is_checked():
    tabled = CELL.replace(table_temperature_c=(0.0, 40.0), hysteresis_v_at_t=(0.02, 0.01))
    assert tabled.has_hysteresis
    half = tabled.effective(np.array([0.0, 20.0, 60.0]), np.ones(3)).hysteresis_v
    np.testing.assert_allclose(half, [0.02, 0.015, 0.01])
    assert tabled.effective(20.0, 1.0, SCALARS).hysteresis_v == pytest.approx(0.015)
    assert CellProfile.from_dict(tabled.to_dict()) == tabled
    with pytest.raises(ProfileError, match="hysteresis_v_at_t needs 2 values"):
        tabled.replace(hysteresis_v_at_t=(0.02,))
    with pytest.raises(ProfileError, match="hysteresis_rate must be > 0"):
        tabled.replace(hysteresis_v=0.0, hysteresis_rate=0.0)


def test_a_half_gap_table_without_its_temperatures_is_refused_by_name():
    with pytest.raises(ProfileError, match="without table_temperature_c"):
        CELL.replace(hysteresis_v_at_t=(0.01, 0.02))
