"""The SOH forecast: its formula in the profile, its fit in identify, and its use by the filters."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile, ProfileError
from dosoc_ros.data import nasa
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.paths import params_dir
from dosoc_ros.training.soh_forecast import fit_soh_forecast, fit_soh_prior, reference_capacity_ah

HOUR_S = 3600.0
FADE, RECOVERY = -0.005, 0.015


@pytest.fixture(scope="module")
def base() -> CellProfile:
    return CellProfile.load(params_dir() / "nasa" / "cell.yaml").replace(
        soh_fade_per_record=0.0, soh_recovery_per_log_rest=0.0
    )


def test_forecast_moves_soh_by_fade_and_by_recovery_after_long_rests(base):
    profile = base.replace(soh_fade_per_record=FADE, soh_recovery_per_log_rest=RECOVERY)
    rest = np.array([np.nan, 0.5 * HOUR_S, 4 * HOUR_S, 40 * HOUR_S])
    got = profile.forecast_soh(np.full(4, 0.9), rest)
    expected = 0.9 * np.exp([0.0, FADE, FADE, FADE + RECOVERY * np.log(10.0)])
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    np.testing.assert_array_equal(base.forecast_soh(np.full(4, 0.9), rest), np.full(4, 0.9))


@pytest.mark.parametrize(
    "change",
    [{"soh_recovery_per_log_rest": -0.01}, {"soh_fade_per_record": 0.5}, {"soh_rest_ref_s": 0.0}],
)
def test_implausible_forecast_coefficients_are_refused(base, change):
    with pytest.raises(ProfileError, match="soh_"):
        base.replace(**change)


def discharge(name: str, capacity_ah: float, soh: float, rest_s: float | None) -> Record:
    """A 2 A constant-current discharge of a cell holding ``capacity_ah``, to empty."""
    time_s = np.arange(0.0, 3600.0 * capacity_ah / 2.0 + 60.0, 30.0)
    charge_ah = 2.0 * time_s / 3600.0
    return Record(
        name=name,
        time_s=time_s,
        current_a=np.full(len(time_s), 2.0),
        voltage_v=np.full(len(time_s), 3.6),
        temperature_c=np.full(len(time_s), 24.0),
        soh=soh,
        soc_true=np.clip(1.0 - charge_ah / capacity_ah, 0.0, 1.0),
        rest_before_s=rest_s,
    )


def aging_cell(n: int, seed: int) -> list[Record]:
    """Records whose capacity follows the forecast's law exactly, with long rests now and then."""
    rng = np.random.default_rng(seed)
    records, capacity = [dataclasses.replace(discharge("r0", 1.9, 1.0, None), soh_measured=False)], 1.9
    for k in range(1, n):
        rest_s = float(rng.choice([3 * HOUR_S, 5 * HOUR_S, 72 * HOUR_S], p=[0.6, 0.3, 0.1]))
        step = FADE + RECOVERY * max(np.log(rest_s / (4 * HOUR_S)), 0.0)
        soh = capacity / 2.0
        capacity *= np.exp(step)
        records.append(discharge(f"r{k}", capacity, soh, rest_s))
    return records


def test_identify_recovers_fade_and_recovery_from_the_records():
    records = aging_cell(60, seed=1)
    assert reference_capacity_ah(records[5]) == pytest.approx(2.0 * records[6].soh, rel=1e-3)
    fit = fit_soh_forecast(records, capacity_ah=2.0)
    assert fit is not None and fit.n_records == 59
    assert fit.fade_per_record == pytest.approx(FADE, abs=3e-4)
    assert fit.recovery_per_log_rest == pytest.approx(RECOVERY, abs=3e-4)
    assert fit.rms_error_after < 0.1 * fit.rms_error_before


def test_no_forecast_without_enough_records_with_a_known_rest():
    records = aging_cell(8, seed=2)
    assert fit_soh_forecast(records, capacity_ah=2.0) is None
    no_rest = [dataclasses.replace(r, rest_before_s=None) for r in aging_cell(40, seed=3)]
    assert fit_soh_forecast(no_rest, capacity_ah=2.0) is None


def test_nasa_records_carry_their_rests_and_the_forecast_explains_capacity_changes():
    records = nasa.load_cell("B0006")
    assert records[0].rest_before_s is None
    rests_h = np.array([r.rest_before_s for r in records[1:]]) / HOUR_S
    assert np.all(rests_h > 0.5) and np.median(rests_h) == pytest.approx(4.1, abs=0.5)
    assert np.sum(rests_h > 24.0) >= 3
    fit = fit_soh_forecast(nasa.lobo_fold("B0006").fit, capacity_ah=nasa.NOMINAL_CAPACITY_AH)
    assert fit.recovery_per_log_rest > 0.005 and fit.fade_per_record < 0.0
    assert fit.rms_error_after < 0.8 * fit.rms_error_before


def test_the_pipeline_filters_with_the_forecast_soh(base):
    profile = base.replace(soh_fade_per_record=FADE, soh_recovery_per_log_rest=RECOVERY)
    config = FilterConfig.load(params_dir() / "nasa" / "qr.yaml")
    records = nasa.load_cell("B0005")[88:91]
    batch = SequenceBatch.from_records(records)
    forecast = profile.forecast_soh(batch.soh, batch.rest_before_s)
    assert not np.allclose(forecast, batch.soh)
    by_hand = Pipeline(base, config).run(dataclasses.replace(batch, soh=forecast))
    np.testing.assert_array_equal(Pipeline(profile, config).run(batch).soc, by_hand.soc)
    without_rest = dataclasses.replace(batch, rest_before_s=None)
    np.testing.assert_array_equal(
        Pipeline(profile, config).run(without_rest).soc, Pipeline(base, config).run(batch).soc
    )


def test_csv_cycles_whose_time_runs_on_carry_the_rest_between_them(tmp_path):
    from dosoc_ros.data.csv_table import read_table, split_records

    rows = ["time_s,current_a,voltage_v,temperature_c,cycle"]
    rows += [f"{t},2.0,3.7,24,1" for t in range(0, 100, 10)]
    rows += [f"{t},2.0,3.7,24,2" for t in range(7290, 7400, 10)]
    rows += [f"{t},2.0,3.7,24,3" for t in range(0, 50, 10)]
    path = tmp_path / "cycles.csv"
    path.write_text("\n".join(rows) + "\n")
    records = split_records(read_table(path), capacity_ah=2.0).records
    assert [r.rest_before_s for r in records] == [None, 7200.0, None]
    with_soh = tmp_path / "with_soh.csv"
    with_soh.write_text("\n".join([rows[0] + ",soh", *(r + ",0.9" for r in rows[1:])]) + "\n")
    # A given SOH keeps the rests too (the reader's rule since NASA exports carry their SOH).
    assert [r.rest_before_s for r in split_records(read_table(with_soh), capacity_ah=2.0).records] == [
        None,
        7200.0,
        None,
    ]


def test_a_placeholder_soh_is_replaced_by_the_prior_of_new_cells(base):
    records = aging_cell(12, seed=4)
    assert fit_soh_prior(records, capacity_ah=2.0) == pytest.approx(0.95, rel=1e-3)
    assert fit_soh_prior(records[1:], capacity_ah=2.0) is None
    profile = base.replace(soh_prior=0.95)
    got = profile.forecast_soh(np.array([1.0, 0.9]), np.array([np.nan, np.nan]), np.array([False, True]))
    np.testing.assert_array_equal(got, [0.95, 0.9])
    first = nasa.load_cell("B0005")[:2]
    assert [r.soh_measured for r in first] == [False, True]


def test_coefficients_no_cell_has_give_no_forecast():
    """A record whose SOH is half its capacity (another cell's, or a wrong rating) is not fade."""
    records = [dataclasses.replace(r, soh=r.soh / 2.0) for r in aging_cell(30, seed=5)]
    assert fit_soh_forecast(records, capacity_ah=2.0) is None


def test_what_is_not_fitted_comes_with_its_reason():
    from dosoc_ros.training.soh_forecast import soh_forecast_fit, soh_prior_fit

    records = aging_cell(12, seed=6)
    assert soh_prior_fit(records, 2.0)[1] == "" and soh_forecast_fit(records, 2.0)[1] == ""
    assert "no first records" in soh_prior_fit(records[1:], 2.0)[1]
    value, reason = soh_prior_fit(records, capacity_ah=0.9)
    assert value is None and "2.11 times capacity_ah 0.9 Ah, beyond the 2 a profile accepts" in reason
    partial = [dataclasses.replace(records[0], soc_true=0.5 + 0.5 * records[0].soc_true)]
    assert "none of the 1 first record(s) discharges over 80 %" in soh_prior_fit(partial, 2.0)[1]
    assert "7 record(s) with a known rest" in soh_forecast_fit(records[:8], 2.0)[1]
    halved = [dataclasses.replace(r, soh=r.soh / 2.0) for r in aging_cell(30, seed=5)]
    assert "beyond the 10 % a cell has" in soh_forecast_fit(halved, 2.0)[1]
