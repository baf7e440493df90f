"""Online capacity from partial swings between rests (estimation/capacity.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data import partial_cycles
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.capacity import OCV_ERROR_KNOTS, CapacitySettings, RestCapacityEstimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.paths import params_dir
from dosoc_ros.units import S_PER_H

PROFILE = CellProfile.load(params_dir() / "synthetic" / "cell.yaml")
CONFIG = FilterConfig.load(params_dir() / "synthetic" / "qr.yaml")


@pytest.fixture(scope="module")
def records():
    return partial_cycles.make_records(n_records=2)


def _run(records, online: bool):
    batch = SequenceBatch.from_records(records)
    tracker = RestCapacityEstimator(PROFILE, batch.soh) if online else None
    out = estimator.run(make_estimator("do_ekf", PROFILE, CONFIG), batch, capacity=tracker)
    return metrics.per_sequence(batch, out.soc), tracker


def test_partial_swings_find_the_faded_capacity_and_the_soc_follows(records):
    plain, _ = _run(records, online=False)
    online, tracker = _run(records, online=True)
    truth = np.array([r.meta["true_soh"] for r in records])
    assert np.all(tracker.readings >= 3)
    np.testing.assert_allclose(tracker.soh, truth, atol=0.03)
    assert np.all(np.abs(tracker.soh - truth) < np.abs(1.0 - truth))  # closer than the nominal SOH
    assert np.all(online < plain)


def test_a_swing_too_small_or_a_rest_too_short_gives_no_reading():
    tracker = RestCapacityEstimator(PROFILE, np.ones(1), CapacitySettings(rest_s=100.0, min_swing=0.2))
    one = np.ones(1)

    def hold(current_a: float, seconds: int, voltage_v: float) -> None:
        for _ in range(seconds):
            tracker.step(np.full(1, current_a), np.full(1, voltage_v), np.full(1, 25.0), one)

    hold(0.0, 150, 3.9)  # first anchor
    hold(2.0, 360, 3.7)  # 0.2 Ah: a 10 % swing
    hold(0.0, 150, 3.85)
    assert tracker.readings[0] == 0
    hold(2.0, 1800, 3.6)
    hold(0.0, 50, 3.6)  # rest too short for an anchor
    assert tracker.readings[0] == 0


def test_the_state_round_trips_and_a_bad_one_is_refused(records):
    _, tracker = _run(records, online=True)
    fresh = RestCapacityEstimator(PROFILE, np.ones(2))
    fresh.load_state_dict(tracker.state_dict())
    np.testing.assert_array_equal(fresh.soh, tracker.soh)
    bad = tracker.state_dict()
    bad["theta"] = [1.0]
    with pytest.raises(ValueError, match="theta"):
        fresh.load_state_dict(bad)


def test_a_profile_whose_capacity_ignores_soh_is_refused():
    with pytest.raises(ValueError, match="k_q_age"):
        RestCapacityEstimator(PROFILE.replace(k_q_age=0.0), np.ones(1))


def test_dosoc_estimate_follows_the_capacity_when_asked(tmp_path, records):
    rec = records[0]
    src = tmp_path / "partial.csv"
    columns = np.column_stack([rec.time_s, rec.current_a, rec.voltage_v, rec.temperature_c])
    np.savetxt(src, columns, delimiter=",", header="time_s,current_a,voltage_v,temperature_c", comments="")
    cell, qr = params_dir() / "synthetic" / "cell.yaml", params_dir() / "synthetic" / "qr.yaml"
    errors = []
    for extra in ([], ["--online-capacity"]):
        out = tmp_path / f"out{len(extra)}.csv"
        assert main(["estimate", str(src), "-o", str(out), "--cell", str(cell), "--qr", str(qr), *extra]) == 0
        soc = np.genfromtxt(out, delimiter=",", names=True)["soc"]
        errors.append(np.sqrt(np.mean((soc - rec.soc_true) ** 2)))
    assert errors[1] < 0.8 * errors[0]


def _fading_swings(
    n_swings: int,
    ratio0: float,
    fade_per_swing: float,
    dt_s: float = 10.0,
    ranges: tuple[tuple[float, float], ...] = ((0.45, 0.85),),
    ocv_bias_v=None,
):
    """Swings between the SOCs of ``ranges`` (one range after another, a discharge and a charge
    each) of a cell with the profile's own OCV plus ``ocv_bias_v(soc)``, its capacity falling each swing.

    Samples every ``dt_s``; each swing is a constant 1 A (dis)charge then a 700 s rest, the voltage
    at rest the cell's OCV of the true SOC (the tracker reads only rested voltages). Returns the
    current, voltage and the true capacity ratio after each swing."""
    q_nominal = float(PROFILE.effective(np.asarray(25.0), 1.0).q_eff_ah)

    def ocv(soc: float) -> float:
        return float(PROFILE.ocv_surface.value(soc, 25.0)) + (0.0 if ocv_bias_v is None else ocv_bias_v(soc))

    soc = ranges[0][1]
    current, voltage, ratios = [np.zeros(70)], [np.full(70, ocv(soc))], []
    for k in range(n_swings):
        ratio = ratio0 - fade_per_swing * k
        low, high = ranges[(k // 2) % len(ranges)]
        target = low if k % 2 == 0 else high
        amps = 1.0 if target < soc else -1.0
        n = round(abs(soc - target) * ratio * q_nominal * 3600.0 / (abs(amps) * dt_s))
        soc -= amps * n * dt_s / 3600.0 / (ratio * q_nominal)
        current += [np.full(n, amps), np.zeros(70)]
        rest_v = ocv(soc)
        voltage += [np.full(n, rest_v - 0.05 * amps), np.full(70, rest_v)]
        ratios.append(ratio)
    return np.concatenate(current), np.concatenate(voltage), np.array(ratios), dt_s


def _track(settings: CapacitySettings, current, voltage, dt_s):
    tracker = RestCapacityEstimator(PROFILE, np.ones(1), settings)
    ratios = []
    for i, v in zip(current, voltage, strict=True):
        if tracker.step(np.full(1, i), np.full(1, v), np.full(1, 25.0), np.full(1, dt_s))[0] and i == 0.0:
            ratios.append(float(tracker.ratio[0]))
    return tracker, np.array(ratios[1:])  # one anchor after each swing


#: Settings for a cell read with the profile's own OCV: the curve taken as exact, 3 mV per reading,
#: a slow random walk (what the filter was before it learned the curve's error).
EXACT_CURVE = CapacitySettings(ocv_error_v=0.003, ocv_curve_error_v=0.0, drift_rel_per_sqrt_efc=0.003)


def test_a_cell_that_keeps_fading_is_followed_without_lag():
    # 0.08 % of capacity lost per swing of 0.19 EFC (0.45 %/EFC); exact OCVs, so a small OCV error.
    current, voltage, truth, dt = _fading_swings(60, 0.98, 0.0008)
    efc_per_swing = np.sum(np.abs(current)) * dt / S_PER_H / (2 * PROFILE.capacity_ah) / 60
    exact = EXACT_CURVE
    tracker, found = _track(exact, current, voltage, dt)
    assert tracker.readings[0] == 60
    late = slice(30, None)
    np.testing.assert_allclose(found[late], truth[late], rtol=0.001)
    assert tracker.fade_per_efc[0] == pytest.approx(0.0008 / efc_per_swing / truth[-1], rel=0.1)
    # A random walk alone (no fade rate) trails the same fade by over 0.5 %.
    _, walk = _track(dataclasses.replace(exact, fade_rate_prior_per_efc=0.0), current, voltage, dt)
    assert np.mean(walk[late] / truth[late] - 1.0) > 0.005
    # The default settings (a 5 mV curve error besides 5 mV per reading) follow it too, a little later.
    _, default = _track(CapacitySettings(), current, voltage, dt)
    assert np.max(np.abs(default[late] / truth[late] - 1.0)) < 0.005


def test_a_steady_capacity_stays_put_and_its_uncertainty_shrinks():
    current, voltage, _, dt = _fading_swings(12, 0.9, 0.0)
    tracker, found = _track(EXACT_CURVE, current, voltage, dt)
    np.testing.assert_allclose(found[-1], 0.9, rtol=0.005)
    assert abs(tracker.fade_per_efc[0]) < 0.005
    assert np.sqrt(tracker.ratio_var[0]) < 0.01


def test_a_short_swing_moves_the_soc_but_not_the_capacity():
    tracker = RestCapacityEstimator(PROFILE, np.ones(1), CapacitySettings(rest_s=100.0))
    one = np.ones(1)
    for current, seconds, soc in ((0.0, 150, 0.8), (2.0, 360, None), (0.0, 150, 0.7)):
        voltage = 3.7 if soc is None else float(PROFILE.ocv_surface.value(soc, 25.0))
        for _ in range(seconds):
            tracker.step(np.full(1, current), np.full(1, voltage), np.full(1, 25.0), one)
    assert tracker.readings[0] == 0
    assert tracker.ratio[0] == pytest.approx(1.0)
    assert 0.69 < tracker.anchor_soc[0] < 0.71


def test_a_state_of_the_capacity_only_filter_still_loads():
    fresh = RestCapacityEstimator(PROFILE, np.ones(2))
    legacy = {
        "ratio": [0.9, 0.8],
        "ratio_var": [1e-4, 4e-4],
        "anchor_soc": [0.5, float("nan")],
        "anchor_var": [1e-4, float("nan")],
        "ah_since_anchor": [0.2, 0.0],
        "rest_s": [0.0, 0.0],
        "vrc_v": [0.0, 0.0],
        "readings": [3, 1],
    }
    fresh.load_state_dict(legacy)
    np.testing.assert_allclose(fresh.ratio, [0.9, 0.8])
    np.testing.assert_allclose(np.sqrt(fresh.ratio_var), [0.01, 0.02], rtol=1e-9)
    np.testing.assert_array_equal(fresh.readings, [3, 1])
    again = RestCapacityEstimator(PROFILE, np.ones(2))
    again.load_state_dict(fresh.state_dict())
    np.testing.assert_array_equal(again.ratio, fresh.ratio)


def test_a_biased_ocv_curve_is_learned_instead_of_taken_for_a_capacity_change():
    # The cell's OCV is the profile's plus a smooth 6 mV bump around SOC 0.3 (a fitted curve's kind
    # of error), and it cycles in three SOC ranges in turn while fading: read as exact, the bump
    # makes each range's swings disagree and moves the capacity with them.
    def bump(soc: float) -> float:
        return 0.006 * math.exp(-0.5 * ((soc - 0.3) / 0.2) ** 2)

    ranges = ((0.45, 0.85), (0.2, 0.6), (0.3, 0.9))
    current, voltage, truth, dt = _fading_swings(60, 0.95, 0.001, ranges=ranges, ocv_bias_v=bump)
    _, as_exact = _track(dataclasses.replace(CapacitySettings(), ocv_curve_error_v=0.0), current, voltage, dt)
    tracker, learned = _track(CapacitySettings(), current, voltage, dt)
    error_exact = np.abs(as_exact[30:] / truth[30:] - 1.0).max()  # measured 1.48 %
    error_learned = np.abs(learned[30:] / truth[30:] - 1.0).max()  # measured 0.65 %
    assert error_learned < 0.6 * error_exact
    # the curve error it found is the bump, as an SOC error: anchors there read high
    at = int(np.argmin(np.abs(OCV_ERROR_KNOTS - 0.3)))
    assert tracker.ocv_soc_error[0, at] > 0.0


def test_the_curve_error_survives_the_state_file(records):
    _, tracker = _run(records, online=True)
    fresh = RestCapacityEstimator(PROFILE, np.ones(2))
    fresh.load_state_dict(tracker.state_dict())
    np.testing.assert_array_equal(fresh.ocv_soc_error, tracker.ocv_soc_error)
    np.testing.assert_array_equal(fresh.cov, tracker.cov)


def test_a_state_of_the_filter_before_the_curve_error_still_loads(records):
    _, tracker = _run(records, online=True)
    old = {k: v for k, v in tracker.state_dict().items() if k not in ("ocv_soc_error", "cov")}
    fresh = RestCapacityEstimator(PROFILE, np.ones(2))
    fresh.load_state_dict(old)
    np.testing.assert_array_equal(fresh.ratio, tracker.ratio)
    np.testing.assert_array_equal(fresh.ocv_soc_error, 0.0)  # the curve's error starts at its prior
    np.testing.assert_array_equal(
        fresh.cov[:, 3:, 3:], RestCapacityEstimator(PROFILE, np.ones(2)).cov[:, 3:, 3:]
    )


@pytest.mark.parametrize("field", ["cov", "ocv_soc_error"])
def test_a_state_whose_curve_error_or_covariance_is_not_finite_is_refused(records, field):
    _, tracker = _run(records, online=True)
    bad = tracker.state_dict()
    bad[field] = (np.asarray(bad[field]) * np.nan).tolist()
    with pytest.raises(ValueError, match="must be finite"):
        RestCapacityEstimator(PROFILE, np.ones(2)).load_state_dict(bad)
