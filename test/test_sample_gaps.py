"""A gap in the samples longer than MAX_DT_S: the filters integrate MAX_DT_S of it, and widen
the SOC variance by what the rest may have moved, the same offline, in ``dosoc estimate``'s
chunks and in the node's stream."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.data.records import (
    MAX_DT_S,
    Record,
    SequenceBatch,
    sample_intervals,
    split_intervals,
    uncounted_charge_ah,
    unobserved_intervals,
)
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.coulomb import CoulombCounter
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.estimator import MAX_SOC_VAR, widen_for_gaps
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.stream import EkfStream
from dosoc_ros.units import S_PER_H

PROFILE = CellProfile.load("params/nasa/cell.yaml")
CONFIG = FilterConfig.load("params/nasa/qr.yaml")
HOLE_S = 400.0


def test_an_interval_splits_into_the_part_integrated_and_the_part_unobserved():
    dt, unobserved = split_intervals(np.array([0.0, 1.0, 60.0, 61.5, 600.0, -5.0]))
    assert dt.tolist() == [0.0, 1.0, 60.0, 60.0, 60.0, 0.0]
    assert unobserved.tolist() == [0.0, 0.0, 0.0, 1.5, 540.0, 0.0]
    time_s = np.array([[0.0, 1.0, 101.0, 102.0]])
    assert sample_intervals(time_s).tolist() == [[0.0, 1.0, MAX_DT_S, 1.0]]
    assert unobserved_intervals(time_s).tolist() == [[0.0, 0.0, 100.0 - MAX_DT_S, 0.0]]


def test_the_uncounted_charge_takes_the_larger_current_at_the_gaps_ends():
    moved = uncounted_charge_ah(
        np.array([0.0, -2.0, 1.0]), np.array([3.0, 1.0, 1.0]), np.array([360.0, 36.0, 0.0])
    )
    assert moved.tolist() == pytest.approx([0.3, 0.02, 0.0])


def b0005_with_hole(at: int = 120) -> Record:
    """B0005's first discharge with ``HOLE_S`` of its samples under load taken out at ``at``."""
    rec = nasa.load_cell("B0005")[0]
    t = rec.time_s
    keep = (t < t[at]) | (t >= t[at] + HOLE_S)
    assert rec.current_a[at] > 1.0  # under load
    cut = {k: getattr(rec, k)[keep] for k in ("time_s", "current_a", "voltage_v", "temperature_c")}
    return dataclasses.replace(rec, soc_true=rec.soc_true[keep], soc0=None, **cut)


def _run(batch: SequenceBatch, widen: bool):
    ekf = BatchEkf.from_config(PROFILE, CONFIG)
    estimator.start_records(ekf, batch)
    samples = (batch.current_a, batch.voltage_v, batch.temperature_c, batch.dt_s)
    uncounted = batch.uncounted_ah if widen else None
    return estimator.stack(list(estimator.steps(ekf, samples, batch.mask, batch.soh, None, uncounted)))


def test_a_gap_under_load_widens_the_soc_variance_by_the_charge_it_may_have_moved():
    rec = b0005_with_hole()
    batch = SequenceBatch.from_records([rec])
    k = int(np.flatnonzero(np.diff(rec.time_s) > MAX_DT_S)[0]) + 1
    narrow, wide = _run(batch, widen=False), _run(batch, widen=True)
    assert np.array_equal(narrow.soc[:, :k], wide.soc[:, :k])  # the same up to the gap
    q_eff = PROFILE.effective(batch.temperature_c[:, k], batch.soh).q_eff_ah
    moved = max(abs(rec.current_a[k]), abs(rec.current_a[k - 1])) * (rec.time_s[k] - rec.time_s[k - 1] - 60.0)
    expected_var = (moved / S_PER_H / q_eff) ** 2 / 3.0
    assert wide.filter_soc_std[0, k] ** 2 > 0.5 * expected_var > 10 * narrow.filter_soc_std[0, k] ** 2
    after = slice(k, None)
    err_narrow = narrow.soc[0, after] - rec.soc_true[after]
    err_wide = wide.soc[0, after] - rec.soc_true[after]
    # The clip counts 60 s of the hole; the voltage after it pulls the widened filter back.
    assert np.sqrt(np.mean(err_wide**2)) < 0.5 * np.sqrt(np.mean(err_narrow**2))


def test_a_gap_at_rest_changes_nothing():
    rec = nasa.load_cell("B0005")[0]
    n = len(rec)
    time_s = np.concatenate([rec.time_s, rec.time_s[-1] + 1000.0 + np.arange(20.0)])
    rest = {
        "time_s": time_s,
        "current_a": np.concatenate([rec.current_a, np.zeros(20)]),
        "voltage_v": np.concatenate([rec.voltage_v, np.full(20, rec.voltage_v[-1] + 0.3)]),
        "temperature_c": np.concatenate([rec.temperature_c, np.full(20, rec.temperature_c[-1])]),
    }
    rested = dataclasses.replace(rec, soc_true=None, **rest)
    rested.current_a[n - 1] = 0.0  # the current at both ends of the gap is zero
    batch = SequenceBatch.from_records([rested])
    assert batch.uncounted_ah.max() == 0.0
    assert np.array_equal(_run(batch, widen=True).soc, _run(batch, widen=False).soc)


def test_the_widened_variance_stops_at_that_of_an_soc_nobody_knows():
    ekf = BatchEkf.from_config(PROFILE, CONFIG)
    ekf.start(np.array([0.5, 0.5]), known=True)
    widen_for_gaps(ekf, np.array([100.0, 0.0]), np.array([24.0, 24.0]), np.array([1.0, 1.0]))
    assert ekf.state.p00[0] == MAX_SOC_VAR
    assert ekf.state.p00[1] == CONFIG.p0_known_soc


def test_the_nodes_stream_widens_as_the_offline_loop_does():
    rec = b0005_with_hole()
    offline = estimator.run(BatchEkf.from_config(PROFILE, CONFIG), SequenceBatch.from_records([rec]))
    limits = ScreenLimits.around_ocv(PROFILE.ocv.v_min, PROFILE.ocv.v_max, 1.6, 10.0)
    stream = EkfStream(Pipeline(PROFILE, CONFIG), 1, limits, 600.0, fixed_soh=rec.soh)
    soc, std, clipped = [], [], 0
    for k in range(len(rec)):
        step = stream.step(
            round(rec.time_s[k] * 1e9),
            rec.current_a[k : k + 1],
            rec.voltage_v[k : k + 1],
            rec.temperature_c[k : k + 1],
        )
        soc.append(step.ekf.soc[0])
        std.append(step.ekf.soc_std[0])
        clipped += int(step.gap_clipped[0])
    assert clipped == 1
    np.testing.assert_allclose(soc, offline.soc[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(std, offline.soc_std[0], rtol=0, atol=1e-12)
    saved = stream.state_dict()
    assert saved["last_current_a"] == [float(rec.current_a[-1])]


def test_a_gap_widens_coulomb_counting_without_clipping_its_count():
    counter = CoulombCounter(PROFILE, CONFIG)
    counter.start(np.array([0.99]), known=True)
    counter.counted = dataclasses.replace(counter.counted, soc=np.array([1.3]))  # counted past full
    widen_for_gaps(counter, np.array([0.5]), np.array([24.0]), np.array([1.0]))
    assert counter.counted.soc[0] == 1.3 and counter.state.soc[0] == 1.0
    assert counter.counted.p00[0] > CONFIG.p0_known_soc
