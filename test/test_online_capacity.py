"""Online capacity from partial swings between rests (estimation/capacity.py)."""

from __future__ import annotations

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data import partial_cycles
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.capacity import CapacitySettings, RestCapacityEstimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.paths import params_dir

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
    bad["ratio"] = [1.0]
    with pytest.raises(ValueError, match="ratio"):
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
